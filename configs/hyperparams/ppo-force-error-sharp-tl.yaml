# issue 24's robust-policy trial (2026-12-25): the sharp slave recipe at 1M steps
# (ppo-force-error-sharp.yaml) with the internal force t_L drawn anew every episode, uniformly in
# [0.5, 3] N (the randomization section's internal_force_range), and nothing else randomised. The
# shipped slaves are precise at the nominal t_L = 1.5 N and succeed on 0/20 at 0.5 and at 3 N (73
# of those 200 episodes end early); the baseline succeeds at both. This
# asks whether seeing f̄ move in training is enough for issue 24's goal ">= 19/20 at t_L = 0.5 and
# 3 N on every seed". Validation draws t_L the same way. Seeds 0 and 1 from ced6288: every
# validation episode crashed until 500-600k, at best 15 % and 60 % at 1M, still improving; the 2M file
# (ppo-force-error-sharp-2m-tl.yaml) followed. Results:
# docs/learning.md#the-internal-force-drawn-per-episode.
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
    randomization: {internal_force_range: [0.5, 3.0]}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 3.0}
    precision_bonus: {bonus: 10.0, position_scale: 0.006, attitude_scale: 0.0175}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 20}
