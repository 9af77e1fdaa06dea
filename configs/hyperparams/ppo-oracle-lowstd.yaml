# A trial recipe for issue 24's oracle goal (the centralized oracle at least as good as the best
# communication-less learner): the low-std slave-only recipe's settings (ppo-force-error-lowstd.yaml:
# the bounded precision reward, alive bonus 3, start std 0.018, entropy bonus 0.005, a decaying
# learning rate, validation on 20 starts) on the centralized learner, which reads the whole
# state() and flies both robots. The force-error input is a per-robot observation's and the state
# has none, so it is left out. At 1M steps seed 0 still crashed every validation episode at 900k,
# so the budget is 3M (the shipped oracle's 2M and more). Seeds 0 and 1 at 3M: held out 20/20 and
# 13/20 (the shipped oracle: 6, 0, 4), validation at most 90 % and 65 %. Not shipped. Results:
# docs/learning.md#the-oracle-on-the-low-std-recipe.
centralized:
  n_envs: 8
  n_timesteps: 3.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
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
