# ppo-force-error-lowstd.yaml on a plant randomised per episode (issue 24's robust policies, a
# trial): the load mass within +-25 % (its inertia with it), each anchor within +-2 cm per axis, the
# stiffnesses within +-20 %, t_L drawn in [0.5, 3] N, and the measurement noise of the tech report;
# a 1M budget. Results: docs/learning.md#a-randomised-plant-with-the-force-error-input.
slave-only:
  n_envs: 8
  n_timesteps: 1.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, force_error_scale: 0.2}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -4.0}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.005
  max_grad_norm: 0.5
  env_kwargs:
    randomization: {load_mass: 0.25, anchors: 0.02, stiffness: 0.2, internal_force_range: [0.5, 3.0]}
    task: {observation_noise: {position: 0.005, velocity: 0.01, force: 0.01}}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 3.0}
    precision_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 20}
