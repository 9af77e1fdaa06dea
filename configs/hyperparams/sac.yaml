# SAC hyperparameters, RL-Zoo style (see ppo.yaml for the keys). SAC updates every few steps,
# so it runs ~10x slower than PPO per env step on CPU; budgets are sized for that.
default: &default
  n_envs: 1
  n_timesteps: 2.0e+5
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128], activation_fn: relu}
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_rate: 3.0e-4
  train_freq: 8
  gradient_steps: 8
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}       # above the per-step costs: failing never pays (see reward_wrappers)
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 20000, episodes: 5}

slave-only:
  <<: *default

master-only:
  <<: *default

centralized:
  <<: *default

shared:
  <<: *default
  n_envs: 1

# Residual learners (see ppo.yaml): residual_scale bounds each robot's correction to its own
# admittance command.
residual-shared:
  <<: *default
  n_envs: 1
  residual_scale: 0.3

residual-slave-only:
  <<: *default
  residual_scale: 0.3

residual-master-only:
  <<: *default
  residual_scale: 0.3
