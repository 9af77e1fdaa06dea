# A trial recipe for issue 24's first goal with no baseline in the team: the low-std slave-only
# recipe (ppo-force-error-lowstd.yaml: the force-error input, start std 0.018, entropy bonus 0.005,
# a decaying learning rate, the bounded precision reward, validation on 20 starts) on the shared
# learner, one policy that flies the master and the slave, each from its own observation. SB3 counts
# agent-steps here (two per env step). At 2M (the slave-only recipe's 1M env steps) seed 0 crashed
# every validation episode to 1.6M and ended 0.10 m / 24 deg off, so the budget is the shipped shared
# entry's 6M (3M env steps), over which the learning rate decays. At 6M seed 0 held a steady wrong
# attitude (8.5-19 deg) from 1.8M on: held out 0/20. Not shipped.
# Results: docs/learning.md#the-low-std-recipe-on-the-shared-learner.
shared:
  n_envs: 8
  n_timesteps: 6.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, force_error_scale: 0.2}
  policy: MlpPolicy
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -4.0}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.98
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.005
  max_grad_norm: 0.5
  env_kwargs: {}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 3.0}
    precision_bonus: {bonus: 10.0}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 20}
