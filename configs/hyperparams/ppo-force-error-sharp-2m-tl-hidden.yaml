# Issue 24's robust-policy trial with hidden commands (2026-12-25): ppo-force-error-sharp-2m-tl.yaml
# (the sharp slave recipe, t_L drawn anew every episode uniformly in [0.5, 3] N, 2M steps) with the
# slave's command blocks hidden from its policy (normalize.hidden_inputs: their normalised inputs
# are 0 at every step). The slave then sees its own position, velocity and the force-error input
# asinh((f - f̄) / 0.2 N) only; a command it was not trained on reaches it through that error
# alone. Why: the shipped slaves crash at t_L = 0.5 and 3 N, and shown their nominal command inputs
# there (the force error kept true) they do not (docs/learning.md#the-internal-force-drawn-per-episode).
# Results: docs/learning.md#the-slave-with-its-commands-hidden.
slave-only:
  n_envs: 8
  n_timesteps: 2.0e+6
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, force_error_scale: 0.2,
              hidden_inputs: [forcing_input, expected_cable_force]}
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
  env_kwargs:
    randomization: {internal_force_range: [0.5, 3.0]}
  reward:
    weighted_terms: {position: 5.0, attitude: 1.0, effort: 0.01}
    potential_shaping: {scale: 1.0}
    alive_bonus: {bonus: 3.0}
    precision_bonus: {bonus: 10.0, position_scale: 0.006, attitude_scale: 0.0175}
    success_bonus: {bonus: 5.0}
    termination_penalty: {penalty: 100.0}
  eval: {freq: 100000, episodes: 20}
