# A trial recipe for issue 24 ("learners that work on every seed"): ppo.yaml's slave-only entry with
# the two changes its measured failure causes point to, and half its budget:
# - the reward: a bounded positive precision_bonus, 10 exp(-e_p / 2 cm - e_R / 5 deg), steepest
#   at the success tolerance, where ppo.yaml pays the same alive bonus for every pose; the alive
#   bonus drops from 10 to 3, still above the per-step costs at the farthest starts (~3), so that
#   failing never pays;
# - exploration: an entropy bonus (ent_coef 0.005) against the collapse of the action std.
# Validation on 20 starts (`--eval-episodes 20` is the entry's own), so best/ and the time to
# quality are measured on 20. Results: docs/learning.md#a-recipe-trial.
slave-only:
  n_envs: 8
  n_timesteps: 1.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: 3.0e-4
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
