env: centralized
algo: ppo
seed: 1
timesteps: 2000000
scenario: paper_regulation
overrides: {}
n_envs: 8
hyperparams_file: /work/old/src-7d6eb90/configs/hyperparams/ppo.yaml
hyperparams:
  n_envs: 8
  n_timesteps: 2000000
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
    activation_fn: tanh
    log_std_init: -3.0
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  env_kwargs: {}
  reward:
    weighted_terms:
      position: 5.0
      attitude: 1.0
      effort: 0.01
    potential_shaping:
      scale: 1.0
    alive_bonus:
      bonus: 10.0
    success_bonus:
      bonus: 5.0
    termination_penalty:
      penalty: 100.0
  eval:
    freq: 100000
    episodes: 5
