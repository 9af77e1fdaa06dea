# The tech report's noise experiment (VI-A): the paper's regulation scenario with zero-mean
# Gaussian noise on each robot's measured position, velocity and cable force. The admittance
# baseline still reaches the pose, with small oscillations. Keys left out keep the defaults
# (Table I, see paper_regulation.yaml). Units: SI.
task:
  internal_force: 1.5
  observation_noise:
    position: 0.005    # m, standard deviation
    velocity: 0.01     # m/s
    force: 0.01        # N
