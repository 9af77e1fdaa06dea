# Issue 9 goal 5 candidate N for the `shared` PPO entry (not shipped; trained from a committed tree to compare
# its quality with the shipped ppo-shared runs): 32 batched copies x n_steps 256 (16,384 agent-steps per
# update), minibatch 2,048, 10 epochs, lr 2e-4 (J's update), staggered starts. The shipped entry's 256-step
# windows of every episode (the GAE horizon at gamma 0.995, lambda 0.98 is about 40 steps) at the batched
# env's throughput.
shared:
  n_envs: 32
  n_timesteps: 6.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: 2.0e-4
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
