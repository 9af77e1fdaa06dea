# PPO with a training curriculum (cable_comanip_env.learning.curriculum, docs/learning.md): the shipped
# entries of ppo.yaml, with episodes that start closer to the target early in training. `start_spread`
# scales every half-width of the start distribution (task.initial_state) from its first value to 1 (the
# scenario's own) at `until`, a fraction of the budget; afterwards, and in every validation and
# comparison, the task is the scenario itself. Select it with
#   cable-comanip train --env slave-only --hyperparams configs/hyperparams/ppo-curriculum.yaml ...
# A schedule may also move the internal force, `internal_force: [3.0, 1.5]` (ending at the scenario's
# t_L); that one runs on single envs (the batched env's copies step one task).
# Measured (docs/learning.md#a-training-curriculum, one to three seeds): the slave-only learner does not
# need it (it stops crashing at 200k steps either way) and ends slightly worse with it; the shared learner
# on 32 batched copies does not stop crashing earlier but trained steadier (no collapsed seed).
default: &default
  n_envs: 8
  n_timesteps: 2.0e+6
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
  curriculum: {start_spread: [0.25, 1.0], until: 0.5}

slave-only:
  <<: *default

master-only:
  <<: *default

shared:
  <<: *default
  n_envs: 4
  n_timesteps: 6.0e+6
  learning_rate: 1.0e-4
  eval: {freq: 200000, episodes: 5}
