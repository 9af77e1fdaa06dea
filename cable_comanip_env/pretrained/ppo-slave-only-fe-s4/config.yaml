num_robots: 2
load:
  mass: 0.9
  inertia:
  - 0.112
  - 5.681
  - 5.681
  anchor_offset: 0.433
  angular_damping: 0.01
  radius: 0.02
  anchors: null
  shape: beam
cables:
  master:
    stiffness: 20.0
    rest_length: 1.0
    breaking_tension: 40.0
  slave:
    stiffness: 20.0
    rest_length: 1.0
    breaking_tension: 40.0
robots:
  master:
    mass: 1.02
    inertia:
    - 0.015
    - 0.015
    - 0.015
    max_acceleration: 10.0
    radius: 0.05
    airframe: paper
    thrust_to_weight: null
    layout: null
    arm_length: null
    torque_coefficient: null
    motor_time_constant_up: null
    motor_time_constant_down: null
    body_drag: null
    rotor_saturation: true
    cable_feedforward: true
  slave:
    mass: 0.993
    inertia:
    - 0.015
    - 0.015
    - 0.015
    max_acceleration: 10.0
    radius: 0.05
    airframe: paper
    thrust_to_weight: null
    layout: null
    arm_length: null
    torque_coefficient: null
    motor_time_constant_up: null
    motor_time_constant_down: null
    body_drag: null
    rotor_saturation: true
    cable_feedforward: true
gains:
  master:
    inertia:
    - - 3.0
      - 0.0
      - 0.0
    - - 0.0
      - 3.0
      - 0.0
    - - 0.0
      - 0.0
      - 3.0
    damping:
    - - 18.0
      - 0.0
      - 0.0
    - - 0.0
      - 18.0
      - 0.0
    - - 0.0
      - 0.0
      - 18.0
    stiffness:
    - - 15.0
      - 0.0
      - 0.0
    - - 0.0
      - 15.0
      - 0.0
    - - 0.0
      - 0.0
      - 15.0
  slave:
    inertia:
    - - 0.5
      - 0.0
      - 0.0
    - - 0.0
      - 0.5
      - 0.0
    - - 0.0
      - 0.0
      - 0.5
    damping:
    - - 1.3
      - 0.0
      - 0.0
    - - 0.0
      - 1.3
      - 0.0
    - - 0.0
      - 0.0
      - 1.3
    stiffness:
    - - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
task:
  target_position:
  - 0.3
  - 0.3
  - 0.2
  target_rpy:
  - 0.0
  - 0.39269908169872414
  - 0.4487989505128276
  internal_force: 1.5
  initial_state:
    position_range:
    - 0.3
    - 0.3
    - 0.3
    roll_range: 0.0
    pitch_range: 0.3
    yaw_range: 0.5
  time_limit: 40.0
  physics_step: 0.002
  control_period: 0.02
  workspace_low:
  - -5.0
  - -5.0
  - -5.0
  workspace_high:
  - 5.0
  - 5.0
  - 5.0
  max_speed: 10.0
  max_angular_speed: 20.0
  robot_clearance: 0.0
  beam_clearance: 0.05
  success_position_tolerance: 0.02
  success_attitude_tolerance: 0.08726646259971647
  slave_knows_target_position: false
  observation_noise:
    position: 0.0
    velocity: 0.0
    force: 0.0
  start_position: null
  start_rpy: null
  transport_duration: 0.0
  reference_feedforward: none
reward:
  position: 1.0
  attitude: 1.0
  effort: 0.01
  action_rate: 0.0
  tension_band: 0.0
  storage: 0.0
  mode: team
  tension_band_limits:
  - 0.5
  - null
robot_model: double_integrator
controller:
  load:
    mass: null
    anchors: null
  cables:
    master:
      stiffness: null
      rest_length: null
    slave:
      stiffness: null
      rest_length: null
  robots:
    master:
      mass: null
    slave:
      mass: null
disturbances:
  load_force:
  - 0.0
  - 0.0
  - 0.0
  load_torque:
  - 0.0
  - 0.0
  - 0.0
  gust_rate: 0.0
  gust_force: 0.0
  gust_duration: 0.5
  force_bias:
  - 0.0
  - 0.0
  - 0.0
  force_bias_std: 0.0
  force_delay: 0.0
  observation_delay: 0.0
  actuation_lag: 0.0
randomization:
  load_mass: 0.0
  anchors: 0.0
  stiffness: 0.0
  internal_force_range: null
