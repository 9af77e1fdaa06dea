# issue 24's robust-policy trial (2026-12-25): ppo-force-error-sharp-tl.yaml (the sharp slave
# recipe with the internal force t_L drawn anew every episode, uniformly in [0.5, 3] N, nothing else
# randomised) with the shipped 2M budget (ppo-force-error-sharp-2m.yaml's), since at 1M the two
# seeds run had stopped crashing only at 500-600k and were still improving (validation 15 % and
# 60 %). Validation draws t_L the same way. Seeds 0-4 from 288b28b, held out: 19-20/20 at the nominal
# t_L, at 0.5 N 0, 20, 0, 13, 8 of 20 and at 3 N 20, 0, 14, 19, 13 of 20, none ending early (the
# shipped slaves: 0/20 at both); the goal (>= 19/20 at both on every seed) is not met. Results:
# docs/learning.md#the-internal-force-drawn-per-episode.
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
