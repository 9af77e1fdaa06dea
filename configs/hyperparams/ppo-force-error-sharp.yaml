# issue 24's slave recipe of 2026-12-24: ppo-force-error-lowstd.yaml with its precision reward sharpened
# to the scales that made the team slaves precise (ppo-team.yaml: 6 mm and 1 deg),
# 10 exp(-e_p / 6 mm - e_R / 1 deg) instead of 10 exp(-e_p / 2 cm - e_R / 5 deg). Validation, best/
# and the time to quality keep the task's tolerances (2 cm, 5 deg): only the reward changes. Far off,
# the weighted terms and the potential shaping still give the gradient. Seeds 0-4 from 5c28c73 were
# shipped as ppo-slave-only-fe-s0..s4 (held out 20/20 on every seed, 2.3x the baseline's position
# error and 1.4x its attitude error on average, quality in a median 173 s) until the 2M budget's
# runs (ppo-force-error-sharp-2m.yaml) replaced them.
# Results: docs/learning.md#a-sharper-precision-reward-five-seeds.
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
  eval: {freq: 100000, episodes: 20}
