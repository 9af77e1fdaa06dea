# Issue 9 goal 5 candidate Q for the `shared` PPO entry (not shipped; trained from a committed tree to
# compare its quality with the shipped ppo-shared runs): 32 batched copies x n_steps 64 = 4,096
# agent-steps per update, minibatch 512, 4 epochs, learning rate 1.0e-4, and ppo-team.yaml's training for
# precision: a 6 mm / 1 deg success tolerance in training and validation (compare keeps the task's
# 2 cm / 5 deg) and the attitude weighed 3.
shared:
  n_envs: 32
  n_timesteps: 6.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 64
  batch_size: 512
  n_epochs: 4
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: 1.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  env_kwargs: {task__success_position_tolerance: 0.006, task__success_attitude_tolerance: 0.0175}
  reward:
    weighted_terms: {position: 5.0, attitude: 3.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 200000, episodes: 5}
