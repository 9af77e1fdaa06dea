# A team of per-robot learners (docs/learning.md#teams-of-per-robot-learners): the slave learns next to a
# trained master (`cable-comanip train --env slave-only --partner MASTER_RUN/best`), so at execution
# neither robot runs the admittance baseline. The master comes from the shipped ppo.yaml entry
# (`cable-comanip train --env master-only --n-envs 32`). This slave entry is ppo.yaml's with 32 batched
# copies and a tighter success tolerance in training (6 mm and 2 deg instead of 20 mm and 5 deg): the
# success bonus then pays for precision beyond the task's tolerance, and the validation-best policy is
# chosen by it. A trial next to the baseline master (seed 0) reached 4.5-5.0 mm and 1.1-1.2 deg on
# validation by 800-900k steps; ppo.yaml's entry took 1.8M steps to reach 5.7 mm once.
# Evaluation (`compare`) always uses the scenario's own tolerances.
slave-only:
  n_envs: 32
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
  env_kwargs: {task__success_position_tolerance: 0.006, task__success_attitude_tolerance: 0.0175}
  reward:
    weighted_terms: {position: 5.0, attitude: 3.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 5}

# The master: the same, with the position weighed 10 (ppo.yaml's master-only entry ended 4.5 cm off in
# one of three seeds, 0.5 and 1.1 cm in the others; next to the baseline slave).
master-only:
  n_envs: 32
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
  env_kwargs: {task__success_position_tolerance: 0.006, task__success_attitude_tolerance: 0.0175}
  reward:
    weighted_terms: {position: 10.0, attitude: 3.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 5}
