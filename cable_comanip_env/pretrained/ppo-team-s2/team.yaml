format: 1
members:
  master: master
  slave: slave
sources:
  master:
    run: /work/runs/pair/master-s2/best
    checkpoint: best
    learner: master-only
    seed: 2
  slave:
    run: /work/runs/pair/slave-t2-s2/best
    checkpoint: best
    learner: slave-only
    seed: 2
