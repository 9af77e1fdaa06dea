# Issue 9 goal 5 candidate H for the `shared` PPO entry (not shipped; trained from a committed tree to
# compare its quality with the shipped ppo-shared run). The shipped entry of ppo.yaml, but 32 copies
# (batched env: vec_env auto batches from 16) x n_steps 64 = 4,096 agent-steps per update (2x the
# shipped 2,048), minibatch 512 and learning rate 1e-4 as shipped, 4 epochs (shipped: 10). (Candidates
# A-G, 64 copies, left the early crashing phase only after 1.6-2M agent-steps in probes.)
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
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 200000, episodes: 5}
