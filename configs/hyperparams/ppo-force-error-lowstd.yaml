# ppo-force-error.yaml with a smaller start std of the actions (log_std_init -4.0: 0.018 instead
# of 0.050 of the normalised range) and a 1M budget. Its 700k seeds 0-4 were shipped as
# ppo-slave-only-fe-s0..s4 until ppo-force-error-sharp.yaml's replaced them: held out 20, 20, 20, 20
# and 1 of 20. At 1M: 20, 20, 20, 20 and 19 on one host, 20, 20, 13, 20 and 18 on another (the
# same commit and versions; the machine type changes the course of a run). Results:
# docs/learning.md#the-low-std-force-error-recipe-five-seeds.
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
    precision_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 20}
