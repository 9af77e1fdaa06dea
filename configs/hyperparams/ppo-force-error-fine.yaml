# A trial recipe for issue 24's error goal: ppo-force-error-lowstd.yaml with a finer force-error
# input, asinh((f - f̄) / 0.05 N) instead of / 0.2 N (4x the slope within 0.05 N of the command,
# logarithmic beyond). The reason: the learned slave rests where its action is zero, so a bias b of
# its network's output moves that rest point by b / (the output's slope in the force error); a 4x
# steeper input moves it 4x less for the same bias. Everything else is the low-std 1M recipe's.
# Seeds 0 and 2: held out 3/20 and 9/20 (the low-std file: 20/20 and 13/20), so the trial stopped there.
# Results: docs/learning.md#a-finer-force-error-input.
slave-only:
  n_envs: 8
  n_timesteps: 1.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, force_error_scale: 0.05}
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
