# The paper's transport scenario (Tognon et al., tech report, Sec. VI): the load is carried 4 m
# along each axis to p̄_L = [4.5, 4.5, 5.0] m with yaw pi/9, pitch pi/8, roll 0 and t_L = 1.5 N.
# The reference load pose follows a 5th-order rest-to-rest polynomial from the start pose to the
# target in task.transport_duration (30 s here; the paper also runs 4 s: transport_duration=4.0);
# the master's commands follow it, the slave keeps its final command (see docs/references.md).
# The paper's master start [1.18, 0.72, 2.2] m is not consistent with Table I (it is not the
# equilibrium of any start pose of this attitude with these cables), so the episode starts at rest
# at the plant's Theorem-1 equilibrium of the start pose instead.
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
  target_position: [4.5, 4.5, 5.0]             # m, the final pose
  target_rpy: [0.0, 0.39269908169872414, 0.3490658503988659]   # rad: roll 0, pitch pi/8, yaw pi/9
  internal_force: 1.5                          # N (t_L, constant during the transport)
  start_position: [0.5, 0.5, 1.0]              # m, 4 m back along each axis
  start_rpy: [0.0, 0.39269908169872414, 0.3490658503988659]    # rad, the final attitude
  transport_duration: 30.0                     # s (T of the quintic; 0 would be regulation)
  reference_feedforward: none                  # the paper's pi_A1(t) = K_A1 p̄_R1(t) + f̄_1(t)
  time_limit: 60.0                             # s: the motion, then 30 s to settle
  physics_step: 0.002                          # s
  control_period: 0.02                         # s
  # The box the load's CoM must stay in, with room for the robots (up to ~1.5 m above and
  # ~0.8 m beside the load) and for the master's commanded position p̄_R1 (observed).
  workspace_low: [-2.0, -2.0, -1.0]            # m
  workspace_high: [7.0, 7.0, 8.0]              # m
