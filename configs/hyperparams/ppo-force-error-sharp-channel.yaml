# issue 24's oracle on equal terms (2026-12-25): the sharp slave recipe at 1M steps
# (ppo-force-error-sharp.yaml) with the opt-in communication channel open and no delay: the slave
# also receives the baseline master's whole observation of the same step (its position, velocity,
# cable force and commands). With both robots' positions and cable forces, the cable law gives
# both anchors, so the load's position and axis: the slave has what the centralized oracle
# knows of the load's pose, beside the same partner, on the same recipe and budget as the
# communication-less slave. The channel runs on single envs. Seeds 0-4 from c4719bd, held out: 0, 4,
# 8, 9 and 19 of 20, where the same file without the channel gives 20 each. Results:
# docs/learning.md#the-slave-with-the-channel-open.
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
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 3.0}
    precision_bonus: {bonus: 10.0, position_scale: 0.006, attitude_scale: 0.0175}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  communication_delay: 0
  eval: {freq: 100000, episodes: 20}
