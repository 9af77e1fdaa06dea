# The shared learner on the batched env, for throughput (issue 9's goal 5): `cable-comanip train --env
# shared --hyperparams configs/hyperparams/ppo-fast.yaml`. Layout H of docs/benchmarks.md: 32 batched
# copies x 64 steps (4,096 agent-steps per update; the shipped entry: 4 x 256 = 2,048), 4 epochs (shipped:
# 10), minibatch 512, learning rate 1e-4 and everything else as the shipped `shared` entry of ppo.yaml.
# Measured side by side in `cable-comanip train` (2026-12-14, idle 2-core machine): 8,869 env-steps/s
# against 2,683 for the shipped entry before issue 9 (3.31x) and 2,987 with it now (2.97x). At the
# shipped 6M agent-steps it trained worse (docs/benchmarks.md), so its budget is 12M agent-steps, which
# still take less wall time than the shipped entry's 6M.
shared:
  n_envs: 32
  n_timesteps: 1.2e+7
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
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 200000, episodes: 5}
