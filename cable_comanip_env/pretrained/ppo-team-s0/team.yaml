format: 1
members:
  master: master
  slave: slave
sources:
  master:
    run: /work/runs/ppo-master-only-s0/best
    checkpoint: best
    learner: master-only
    seed: 0
  slave:
    run: /work/runs/pair/slave-t2-s0/best
    checkpoint: best
    learner: slave-only
    seed: 0
