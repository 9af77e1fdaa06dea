# Issue 9 goal 5 diagnostic candidate S for the `shared` PPO entry (not shipped; trained from a committed
# tree to compare its quality with the shipped ppo-shared runs): the shipped entry's update (minibatch 512,
# 10 epochs, lr 1e-4, 2,048 agent-steps per update) from 32 batched copies x n_steps 32 with staggered
# starts. At most 2.6x the pre-issue entry's env-steps/s (its update alone costs 92 us per env step), so
# not a goal-5 layout: it separates the rollout's shape (many copies, short windows) from the optimiser's.
shared:
  n_envs: 32
  n_timesteps: 6.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 32
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: 1.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 200000, episodes: 5}
  stagger_starts: true
