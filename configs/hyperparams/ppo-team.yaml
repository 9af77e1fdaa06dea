# Teams of per-robot learners (docs/learning.md#teams-of-per-robot-learners): the shipped ppo-team-s<k>
# fly the master with a master-only run of ppo.yaml (`train --env master-only --n-envs 32 --seed k`) and
# the slave with this file's slave-only entry (`train --env slave-only --hyperparams
# configs/hyperparams/ppo-team.yaml --seed k`), both trained next to the baseline, then
# `cable-comanip team --master M/best --slave S/best`. The slave entry is ppo.yaml's with 32 batched
# copies, a tighter success tolerance in training (6 mm and 1 deg instead of 20 mm and 5 deg) and the
# attitude weighed 3: the success bonus then pays for precision beyond the task's tolerance, and the
# validation-best policy is chosen by it. Held out, next to the baseline master, its best/ policies end
# at 3.4 and 3.0 mm (seeds 0 and 1; seed 2 4.4 cm), ppo.yaml's 11 mm; a trial at 2 deg: 2.4 mm, 2.2 deg.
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

# A master entry tried for the teams: the slave's, with the position weighed 10 (ppo.yaml's master-only
# entry ended 4.5 cm off in one of three seeds, 0.5 and 1.1 cm in the others). Not better (validation-best
# 4.4, 3.6 and 0.6 cm in seeds 0-2, stopped at 1.4M steps), so the shipped teams use ppo.yaml's master.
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
