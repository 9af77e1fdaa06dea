# Issue 9 goal 5 candidate G for the `shared` PPO entry (not shipped; trained from a committed tree to compare
# its quality with the shipped ppo-shared runs): candidate H with staggered starts (32 batched copies x 64
# steps, minibatch 512, 4 epochs, lr 1e-4; 3.95x the pre-issue entry's env-steps/s) and the massively
# parallel PPO discounting, gamma 0.99 and gae_lambda 0.95 (legged_gym's): a GAE horizon of about 17 steps,
# a quarter of the 64-step window, where the shipped 0.995 / 0.98 (about 40 steps) is a sixth of its 256.
shared:
  n_envs: 32
  n_timesteps: 6.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 64
  batch_size: 512
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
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
