# PPO hyperparameters, RL-Zoo style: one entry per learner (`cable-comanip train --env ...`).
# Keys: n_envs, n_timesteps, normalize (VecNormalize arguments or false), policy, policy_kwargs
# (activation_fn by name: tanh | relu | elu), env_kwargs (config overrides of the scenario, used
# for training and the periodic evaluation), reward (reward wrappers, applied in this order:
# weighted_terms, potential_shaping, alive_bonus, success_bonus, termination_penalty; shaping's gamma is the
# algorithm's gamma), eval (periodic evaluation on held-out seeds); every other key goes to
# stable_baselines3.PPO. Floats carry a decimal point (PyYAML reads 1e-3 as a string).
# Budgets are sized for 2 CPU cores and one torch thread (SB3 PPO ~2,000 steps/s).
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
    alive_bonus: {bonus: 10.0}       # above the per-step costs: failing never pays (see reward_wrappers)
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 5}

slave-only:
  <<: *default

master-only:
  <<: *default

centralized:
  <<: *default

# SB3 counts agent-steps here: two per env step (both robots act). Trials on this learner
# oscillated and, at the default learning rate, collapsed late (see docs/learning.md), hence the lower
# learning rate. Faster layouts on the batched env (issue 9: 32-64 copies, fewer epochs or larger
# minibatches; 3.1-4.0x the env-steps/s in `learn` of this entry before issue 9, measured side by side)
# trained worse at this budget: 11 seeds of three 32-copy layouts, validation-best on the held-out
# starts, succeeded on 0.32-0.40 on average (this entry's five seeds: 0.46), seven of them settling into
# a steady offset (this entry's: all five within 2 cm). X with staggered starts (stagger_starts), with a
# decaying learning rate (lin_3.0e-4), 256-step windows on 32 copies and a shorter horizon (gamma 0.99,
# gae_lambda 0.95) did no better. So the 4 copies x 256 steps stay: docs/benchmarks.md.
shared:
  <<: *default
  n_envs: 4
  n_timesteps: 6.0e+6
  learning_rate: 1.0e-4
  eval: {freq: 200000, episodes: 5}

# Residual learners (cable_comanip_env.envs.residual): each robot adds residual_scale x the policy's
# action (a fraction of its acceleration limit) to its own admittance command. With a zero action they
# fly the baseline, so they start from the baseline's success; log_std_init -3 keeps the first
# corrections small. residual-shared: 32 copies (the batched env); a trial of 2M agent-steps (seed 0)
# had its validation-best policy at 200k (held-out convergence 14.1 s against the baseline's 20.4 s)
# and drifted later (16.1 s at 2M; residual_scale 0.5: 24.3 s), hence 500k with validation every 100k.
residual-shared:
  <<: *default
  n_envs: 32
  n_timesteps: 5.0e+5
  learning_rate: 1.0e-4
  residual_scale: 0.3
  eval: {freq: 100000, episodes: 5}

residual-slave-only:
  <<: *default
  n_timesteps: 1.0e+6
  residual_scale: 0.3

residual-master-only:
  <<: *default
  n_timesteps: 1.0e+6
  residual_scale: 0.3

# Centralized training, decentralized execution (cable_comanip_env.learning.centralized_critic): the
# shared learner's actor (each robot's own padded observation + id) with a critic that also sees
# state() (39 numbers). Every number but the budget is the shared entry's, so that a comparison with the
# shared learner's runs isolates what the centralized critic does: 4 copies x 256 steps, 10 epochs, lr 1e-4
# (the faster 32-64-copy layouts trained the shared learner worse, see there). The budget is cut from
# 6M to 4.5M agent-steps to fit a 25-minute run on the shared 2-core machine (the shared entry's 6M then
# took 29.5 min; 19 min with the step kernel); the shared runs' validation histories at 4.5M are the
# like-for-like reference.
mappo:
  <<: *default
  n_envs: 4
  n_timesteps: 4.5e+6
  learning_rate: 1.0e-4
  eval: {freq: 200000, episodes: 5}

# The residual variant of mappo (residual-shared's settings, the centralized critic). Not trained.
residual-mappo:
  <<: *default
  n_envs: 32
  n_timesteps: 5.0e+5
  learning_rate: 1.0e-4
  residual_scale: 0.3
  eval: {freq: 100000, episodes: 5}
