# The paper's regulation scenario (Tognon et al., RA-L 2018, Table I and Figs 5-6).
# Keys left out keep the Table I defaults of cable_comanip_env.params. Units: SI (m, kg, s, N, rad).
# Floats are written with a decimal point (PyYAML reads 1e-3 as a string).
load:
  mass: 0.900                      # kg
  inertia: [0.112, 5.681, 5.681]   # kg m^2, diagonal in the load frame
  anchor_offset: 0.433             # m, Lb_1 = [d, 0, 0], Lb_2 = -Lb_1
  angular_damping: 0.01            # N m s/rad, not in the paper (see params.LoadParams)
cables:
  master: {stiffness: 20.0, rest_length: 1.0}   # N/m, m
  slave: {stiffness: 20.0, rest_length: 1.0}
robots:
  master: {mass: 1.02, inertia: [0.015, 0.015, 0.015]}    # kg, kg m^2
  slave: {mass: 0.993, inertia: [0.015, 0.015, 0.015]}
gains:                             # eq. (3); scalars mean times I3
  master: {inertia: 3.0, damping: 18.0, stiffness: 15.0}
  slave: {inertia: 0.5, damping: 1.3, stiffness: 0.0}
task:
  target_position: [0.3, 0.3, 0.2]             # m
  target_rpy: [0.0, 0.39269908169872414, 0.4487989505128276]   # rad: roll 0, pitch pi/8, yaw pi/7
  internal_force: 1.5                          # N (t_L; the paper also runs 0 and -1)
  initial_state:
    position_range: [0.3, 0.3, 0.3]            # m, +- per axis around the target
    roll_range: 0.0                            # rad
    pitch_range: 0.3                           # rad
    yaw_range: 0.5                             # rad
  time_limit: 40.0                             # s
  physics_step: 0.002                          # s
  control_period: 0.02                         # s
