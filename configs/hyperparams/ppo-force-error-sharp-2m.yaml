# issue 24's shipped slave recipe: ppo-force-error-sharp.yaml with a 2M budget (the learning rate
# decays linearly to 0 over 2M steps instead of 1M). Seeds 0-4 from c04a2d0, shipped as
# ppo-slave-only-fe-s0..s4: held out 20/20 on every seed, 1.8x the baseline's position and attitude
# errors on average (the 1M file: 2.3x and 1.4x), quality in a median 231 s; four of five best/
# checkpoints at 500k-1M (the runs decline after them, so best/ is the policy to use).
# Results: docs/learning.md#two-variants-of-the-sharp-recipe.
slave-only:
  n_envs: 8
  n_timesteps: 2.0e+6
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
  eval: {freq: 100000, episodes: 20}
