# Issue 24's scaling trial: the shipped shared learner's entry (configs/hyperparams/ppo.yaml's
# `shared`, unchanged: 4 copies x 256 steps, 6M agent-steps, learning rate 1e-4, the alive-bonus
# reward, validation on 5 starts every 200k) trained on a team of three robots under the default
# plate (`num_robots: 3`, `load: {shape: plate}`). One policy flies the master and both slaves,
# each from its own role-tagged local observation, so it can be evaluated on larger teams
# (`cable-comanip compare RUN/best --set num_robots=4`). SB3 counts agent-steps (three per env
# step here). Results: docs/learning.md#the-shared-learner-on-a-team-of-three.
shared:
  n_envs: 4
  n_timesteps: 6.0e+6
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
  env_kwargs: {num_robots: 3, load: {shape: plate}}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 200000, episodes: 5}
