# The value of communication (docs/results.md): the shipped residual-shared entry of ppo.yaml with the
# opt-in communication channel open (cable_comanip_env.envs.communication): each robot also receives
# the other's whole observation, with no delay. Trained the same way as the communication-less runs:
#   cable-comanip train --env residual-shared --hyperparams configs/hyperparams/ppo-channel.yaml --seed S --out DIR
# The channel runs on single envs (vec_env auto stays on the loop of 32 copies).
residual-shared:
  n_envs: 32
  n_timesteps: 5.0e+5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -3.0}
  n_steps: 256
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
  eval: {freq: 100000, episodes: 5}
  residual_scale: 0.3
  communication_delay: 0
