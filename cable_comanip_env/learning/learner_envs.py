"""The environments a learner trains on: the reward-wrapped parallel env, its learner view, the SB3 vector env.

Learners (:data:`~cable_comanip_env.learning.hyperparams.ENV_KINDS`):

* ``slave-only`` / ``master-only``: the Gymnasium :class:`~cable_comanip_env.envs.views.SingleAgentView`
  of that robot (the other robot runs the admittance baseline);
* ``centralized``: the :class:`~cable_comanip_env.envs.views.CentralizedView` (the oracle);
* ``shared``: the parallel env itself, each robot a slot of a
  :class:`~cable_comanip_env.learning.shared.SharedPolicyVecEnv`;
* ``mappo``: the same slots, each observation followed by the copy's ``state()`` for the
  centralized critic (:mod:`cable_comanip_env.learning.centralized_critic`; the actor reads only the
  local part);
* ``residual-shared``, ``residual-mappo``, ``residual-slave-only``, ``residual-master-only``: those learners on
  residual actions (:mod:`cable_comanip_env.envs.residual`): the learned action is a bounded
  correction to the robot's own admittance command.

:func:`make_vec_env` builds the SB3 vector env of a learner. By default (``vec_env="batched"``) its
copies are one :class:`~cable_comanip_env.envs.batched.BatchedCableEnv` (the ``mujoco.batch``
backend where the scenario allows it, a loop of single envs otherwise, same results) under the
adapters of :mod:`cable_comanip_env.learning.batched_vec_env`; ``vec_env="dummy"`` keeps the
original path (a ``DummyVecEnv`` of single views, or the ``SharedPolicyVecEnv``), slot for slot
the same episodes.

:func:`learner_spaces` gives the observation and action spaces a learner's policy has, which is
what rebuilding a saved policy from a run's ``config.yaml`` needs.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack, VecMonitor, VecNormalize

from baselines import AdmittancePolicy
from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.validation import quote, strict_number
from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.envs import reward_wrappers
from cable_comanip_env.envs.batched import BatchedCableEnv
from cable_comanip_env.envs.batched_rewards import parse_spec, wrap_rewards
from cable_comanip_env.envs.batched_views import BatchedCentralizedView, BatchedSingleAgentView
from cable_comanip_env.envs.communication import ObservationSharing
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.residual import BatchedResidualActions, ResidualActions
from cable_comanip_env.envs.views import CentralizedView, SingleAgentView
from cable_comanip_env.learning.batched_vec_env import BatchedSharedVecEnv, BatchedViewVecEnv
from cable_comanip_env.learning.hyperparams import (
    DEFAULT_RESIDUAL_SCALE,
    ENV_KINDS,
    SLOT_KINDS,
    CRITIC_STATE_KINDS,
    Hyperparams,
    base_kind,
    residual_agents,
)
from cable_comanip_env.envs.shared_observations import with_state_space
from cable_comanip_env.learning.normalization import (STD_FLOOR_ABSOLUTE, STD_FLOOR_RELATIVE,
                                                     check_force_error_scale, check_hidden_inputs, hidden_columns,
                                                     normalize_observations, unnormalize_observations)
from cable_comanip_env.learning.shared import SharedPolicyVecEnv, shared_observation_space


def make_parallel_env(scenario: Any = DEFAULT_SCENARIO, overrides: Optional[Mapping[str, Any]] = None,
                      reward: Optional[Mapping[str, Mapping[str, Any]]] = None, gamma: float = 0.99,
                      residual: Optional[Tuple[float, Optional[Tuple[str, ...]]]] = None,
                      communication_delay: Optional[int] = None) -> Any:
    """The parallel env with the reward wrappers of a hyperparameter entry.

    Args:
        scenario: scenario name, YAML path or :class:`~cable_comanip_env.core.params.EnvConfig`.
        overrides: config overrides (env keyword form).
        reward: ``{wrapper: kwargs}`` (keys of :data:`~.hyperparams.REWARD_KEYS`), applied in
            that order; ``potential_shaping`` gets ``gamma``.
        gamma: the learner's discount [-].
        residual: ``(scale, agents)`` of a residual learner: the outermost wrapper is
            :class:`~cable_comanip_env.envs.residual.ResidualActions` (the reward sees the
            composed commands); None for the other learners.
        communication_delay: the opt-in communication channel's latency [control steps]
            (:class:`~cable_comanip_env.envs.communication.ObservationSharing`, inside the
            residual actions, which take the robot's own blocks); None: communication-less.
    """
    env: Any = CableComanipEnv(scenario, **dict(overrides or {}))
    rules = [rule for _, rule in parse_spec(env.config, reward, gamma)]
    if rules:  # one wrapper applying them in order: the rewards of the chained wrappers, one conversion a step
        env = reward_wrappers.wrap(env, rules)
    if communication_delay is not None:
        env = ObservationSharing(env, communication_delay)
    if residual is not None:
        env = ResidualActions(env, *residual)
    return env


def _residual(env_kind: str, scale: float) -> Optional[Tuple[float, Optional[Tuple[str, ...]]]]:
    """``(scale, agents)`` of a residual learner's wrapper (agents None: every robot of the env's
    team, the slot learners'), or None for a base learner."""
    agents = residual_agents(env_kind)
    if not agents:
        return None
    return scale or DEFAULT_RESIDUAL_SCALE, None if base_kind(env_kind) in SLOT_KINDS else agents


def make_learner_env(env_kind: str, scenario: Any = DEFAULT_SCENARIO, overrides: Optional[Mapping[str, Any]] = None,
                     reward: Optional[Mapping[str, Mapping[str, Any]]] = None, gamma: float = 0.99,
                     residual_scale: float = 0.0, communication_delay: Optional[int] = None,
                     partner: Any = None) -> Any:
    """One learner env: a Gymnasium view (``slave-only``, ``master-only``, ``centralized``) or,
    for ``shared`` and ``mappo``, the (reward-wrapped) parallel env itself; a residual learner's is its base
    learner's on residual actions (``residual_scale``, default 0.3). A per-robot learner's other
    robot runs the admittance baseline, or `partner` (a trained
    :class:`~cable_comanip_env.learning.policies.LearnedPolicy` of that robot's per-robot learner).

    Raises:
        ConfigError: unknown learner.
    """
    if env_kind not in ENV_KINDS:
        raise ConfigError(f"unknown learner {quote(env_kind)}; expected one of {list(ENV_KINDS)}")
    parallel = make_parallel_env(scenario, overrides, reward, gamma, _residual(env_kind, residual_scale),
                                 communication_delay)
    kind = base_kind(env_kind)
    if kind in SLOT_KINDS:
        return parallel
    if kind == "centralized":
        return CentralizedView(parallel_env=parallel)
    learner = kind.split("-")[0]
    if partner is None:
        return SingleAgentView(learner, parallel_env=parallel)
    other = next(a for a in AGENTS if a != learner)
    return SingleAgentView(learner, parallel_env=parallel, partner_policy=partner.robot_actor(parallel, other))


def learner_spaces(env_kind: str, scenario: Any = DEFAULT_SCENARIO, frame_stack: int = 1,
                   communication_delay: Optional[int] = None) -> Tuple[spaces.Box, spaces.Box]:
    """``(observation_space, action_space)`` of the `env_kind` learner's policy on `scenario`
    (with the communication channel's received observations when `communication_delay` is set, and
    `frame_stack` observations stacked along the last axis, as ``VecFrameStack`` stacks them).

    Reward wrappers and residual actions change neither space, so none are applied. A ``mappo``
    learner's observation is its training input, the shared learner's followed by ``state()``.
    """
    env_kind = base_kind(env_kind)
    env = make_learner_env(env_kind, scenario, communication_delay=communication_delay)
    try:
        if env_kind in SLOT_KINDS:
            observation_space, action_space = shared_observation_space(env), env.action_space(AGENTS[0])
            if env_kind in CRITIC_STATE_KINDS:
                observation_space = with_state_space(observation_space, env.unwrapped.state_space)
        else:
            observation_space, action_space = env.observation_space, env.action_space
    finally:
        env.close()
    if frame_stack > 1:
        observation_space = spaces.Box(np.repeat(observation_space.low, frame_stack, axis=-1),
                                       np.repeat(observation_space.high, frame_stack, axis=-1),
                                       dtype=observation_space.dtype)
    return observation_space, action_space


def learner_policy(hyperparams: Hyperparams, scenario: Any = DEFAULT_SCENARIO) -> Tuple[Any, Dict[str, Any]]:
    """``(policy, policy_kwargs)`` to build the learner's SB3 policy with: the entry's policy name and
    ``policy_kwargs`` (activation resolved), or for ``mappo`` the
    :class:`~cable_comanip_env.learning.centralized_critic.CentralizedCriticPolicy` with its
    ``actor_dim`` (the shared learner's observation size on `scenario`).
    """
    kwargs = hyperparams.sb3_policy_kwargs()
    if base_kind(hyperparams.env_kind) not in CRITIC_STATE_KINDS:
        return hyperparams.policy, kwargs
    from cable_comanip_env.learning.centralized_critic import CentralizedCriticPolicy  # torch: the train extra

    actor_space, _ = learner_spaces("shared", scenario)
    return CentralizedCriticPolicy, {**kwargs, "actor_dim": int(actor_space.shape[0])}


#: The values of ``make_vec_env(vec_env=...)``.
VEC_ENV_KINDS = ("auto", "batched", "dummy")
#: ``vec_env="auto"`` batches from this many copies on: there the batched env, its vectorised reward
#: rules and SB3 adapter cost less per env-step than a loop of single envs (each paying its reward
#: rules on one copy, and SB3's ``DummyVecEnv`` deep-copying every step's infos); below, the batched
#: path's fixed cost per step does not pay. Measured in ``learn`` (PPO, one torch thread,
#: ``python -m cable_comanip_env.learning.benchmark``, 2026-12-24, two trainings on the machine, two
#: alternated repeats, medians): slave-only 2 copies 353 env-steps/s on the loop against 267 batched,
#: 4 copies 337 against 455, 8 copies 516 against 786 (and 430 against 674 on a randomised plant,
#: where the batched env loops its copies itself); shared, 4 copies, 396 against 473. Both give the
#: same policy to the bit. See docs/benchmarks.md.
AUTO_BATCHED_MIN_COPIES = 4


def resolve_vec_env(vec_env: str, copies: int) -> str:
    """``"batched"`` or ``"dummy"``: `vec_env` itself, or for ``"auto"`` batched from
    :data:`AUTO_BATCHED_MIN_COPIES` copies on.

    Raises:
        ConfigError: an unknown `vec_env`.
    """
    if vec_env not in VEC_ENV_KINDS:
        raise ConfigError(f"vec_env={quote(vec_env)}; expected one of {list(VEC_ENV_KINDS)}")
    if vec_env == "auto":
        return "batched" if copies >= AUTO_BATCHED_MIN_COPIES else "dummy"
    return vec_env


def resolve_learner_vec_env(hyperparams: Hyperparams, vec_env: str, copies: int) -> str:
    """The vector env a learner's copies run on: :func:`resolve_vec_env`, except that the
    communication channel and a curriculum over the internal force need single envs (``"dummy"``)
    and ``stagger_starts`` needs the batched env (``"batched"``).

    Raises:
        ConfigError: an unknown `vec_env`, ``"batched"`` for an entry that needs single envs, or
            ``"dummy"`` for one that needs the batched env (or an entry that needs both).
    """
    resolved = resolve_vec_env(vec_env, copies)
    if hyperparams.stagger_starts:
        if vec_env == "dummy":
            raise ConfigError("stagger_starts runs on the batched env: use vec_env='batched' or 'auto'")
        resolved = "batched"
    needs = []
    if hyperparams.communication_delay is not None:  # the channel wraps single envs only
        needs.append("the communication channel (communication_delay)")
    if hyperparams.curriculum is not None and hyperparams.curriculum.internal_force is not None:
        # the batched env's copies step one task: t_L cannot differ between its copies' episodes
        needs.append("a curriculum over the internal force (curriculum.internal_force)")
    if needs:
        if hyperparams.stagger_starts:
            raise ConfigError(f"stagger_starts needs the batched env, but {' and '.join(needs)} runs on single envs")
        if vec_env == "batched":
            raise ConfigError(f"{' and '.join(needs)} runs on single envs: use vec_env='dummy' or 'auto'")
        resolved = "dummy"
    return resolved


def make_batched_env(n_envs: int, scenario: Any = DEFAULT_SCENARIO, overrides: Optional[Mapping[str, Any]] = None,
                     reward: Optional[Mapping[str, Mapping[str, Any]]] = None, gamma: float = 0.99,
                     num_threads: Optional[int] = None,
                     residual: Optional[Tuple[float, Optional[Tuple[str, ...]]]] = None,
                     stagger_starts: bool = False) -> Any:
    """The batched env of `n_envs` copies paying the reward of a hyperparameter entry's spec.

    Copy ``i`` pays what :func:`make_parallel_env` (same scenario, overrides, reward, gamma,
    residual) pays reset with seed ``s + i`` (:func:`~cable_comanip_env.envs.batched_rewards.wrap_rewards`,
    :class:`~cable_comanip_env.envs.residual.BatchedResidualActions`).

    Args: as :func:`make_parallel_env`, plus the copies, MuJoCo's threads (default: the
    batched env's) and the batched env's ``stagger_starts``.
    """
    env: Any = BatchedCableEnv(n_envs, scenario, num_threads=num_threads, stagger_starts=stagger_starts,
                               **dict(overrides or {}))
    if reward:
        env = wrap_rewards(env, dict(reward), gamma)
    if residual is not None:
        env = BatchedResidualActions(env, *residual)
    return env


class FlooredVecNormalize(VecNormalize):
    """SB3's ``VecNormalize`` with the standard-deviation floor and the optional force-error input
    of :func:`~cable_comanip_env.learning.normalization.normalize_observations` (the formula a loaded
    run's :class:`~cable_comanip_env.learning.normalization.NormalizationStats` applies).

    Args: as ``VecNormalize``'s, plus ``std_floor_relative`` [-] and ``std_floor_absolute`` (the
    entries' own units), both >= 0 (defaults: the module's ``STD_FLOOR_*``), and
    ``force_error_scale`` [N], >= 0 (0, the default: off), and ``hidden_inputs``, observation
    blocks the policy does not see (default none). A hyperparameter file's ``normalize`` mapping
    may set them.

    Raises:
        ConfigError: a floor or scale that is not a finite number >= 0, or bad ``hidden_inputs``
            (:func:`~cable_comanip_env.learning.normalization.check_hidden_inputs`).
    """

    def __init__(self, venv: VecEnv, *args: Any, std_floor_relative: float = STD_FLOOR_RELATIVE,
                 std_floor_absolute: float = STD_FLOOR_ABSOLUTE, force_error_scale: float = 0.0,
                 hidden_inputs: Sequence[str] = (), **kwargs: Any) -> None:
        floors = {name: strict_number(f"normalize.{name}", value)
                  for name, value in (("std_floor_relative", std_floor_relative),
                                      ("std_floor_absolute", std_floor_absolute))}
        for name, value in floors.items():
            if value < 0:
                raise ConfigError(f"normalize.{name}={value!r} must be >= 0")
        scale = check_force_error_scale(force_error_scale)
        hidden = check_hidden_inputs(hidden_inputs, scale)
        super().__init__(venv, *args, **kwargs)
        self.std_floor_relative = floors["std_floor_relative"]
        self.std_floor_absolute = floors["std_floor_absolute"]
        self.force_error_scale = scale
        self.hidden_inputs = hidden
        self._hidden_columns = hidden_columns(hidden)

    def _normalize_obs(self, obs: np.ndarray, obs_rms: RunningMeanStd) -> np.ndarray:
        return normalize_observations(obs, obs_rms.mean, obs_rms.var, self.epsilon, self.clip_obs,
                                      self.std_floor_relative, self.std_floor_absolute, self.force_error_scale,
                                      self._hidden_columns)

    def _unnormalize_obs(self, obs: np.ndarray, obs_rms: RunningMeanStd) -> np.ndarray:
        return unnormalize_observations(obs, obs_rms.mean, obs_rms.var, self.epsilon, self.std_floor_relative,
                                        self.std_floor_absolute, self.force_error_scale)


def make_vec_env(hyperparams: Hyperparams, scenario: Any = DEFAULT_SCENARIO,
                 overrides: Optional[Mapping[str, Any]] = None, seed: int = 0,
                 n_envs: Optional[int] = None, vec_env: str = "auto",
                 num_threads: Optional[int] = None, partner: Any = None) -> Tuple[VecEnv, Optional[VecNormalize]]:
    """The SB3 vector env of a learner, monitored, normalised as the entry says, seeded.

    Args:
        hyperparams: the learner's entry (env kind, ``env_kwargs``, reward, normalisation).
        scenario: scenario name, YAML path or :class:`~cable_comanip_env.core.params.EnvConfig`
            (a config is not re-read for every copy).
        overrides: config overrides on top of the entry's ``env_kwargs``.
        seed: env copy ``i`` is reset first with ``seed + i`` (``shared``: slot ``2 i``'s seed).
        n_envs: env copies (default: the entry's).
        vec_env: ``"batched"`` (one batched env under an SB3 adapter), ``"dummy"`` (the
            original loop over single envs; the same episodes and rewards slot for slot) or
            ``"auto"`` (:func:`resolve_vec_env`: batched from :data:`AUTO_BATCHED_MIN_COPIES` copies
            on, where it is faster).
        num_threads: MuJoCo's threads of the batched env (default: one per 4 copies, at most the CPUs;
            :func:`~cable_comanip_env.sim.batched_physics.default_threads`).
        partner: a per-robot learner's trained partner (:func:`make_learner_env`); None: the baseline.

    Returns:
        ``(vec_env, vec_normalize or None)``.

    Raises:
        ConfigError: an unknown `vec_env`.
    """
    merged = {**hyperparams.env_kwargs, **dict(overrides or {})}
    count = n_envs or hyperparams.n_envs
    kind = base_kind(hyperparams.env_kind)
    if kind == "slave-only":
        probe = make_parallel_env(scenario, merged, hyperparams.reward, hyperparams.gamma)
        try:
            if len(probe.possible_agents) > 2:
                return _every_slave_vec_env(hyperparams, probe, scenario, merged, count, vec_env, seed, num_threads)
        finally:
            probe.close()
    resolved = resolve_learner_vec_env(hyperparams, vec_env, count)
    if resolved == "batched":
        batched = make_batched_env(count, scenario, merged, hyperparams.reward, hyperparams.gamma, num_threads,
                                   _residual(hyperparams.env_kind, hyperparams.residual_scale),
                                   hyperparams.stagger_starts)
        adapter: VecEnv
        if kind in SLOT_KINDS:
            adapter = BatchedSharedVecEnv(batched, with_state=kind in CRITIC_STATE_KINDS)
        elif kind == "centralized":
            adapter = BatchedViewVecEnv(BatchedCentralizedView(batched_env=batched, autoreset_mode="same_step"))
        else:
            learner = kind.split("-")[0]
            other = next(a for a in AGENTS if a != learner)
            partner_policy = None if partner is None else partner.robot_actor_batch(batched, other)
            adapter = BatchedViewVecEnv(BatchedSingleAgentView(learner, batched_env=batched,
                                                               partner_policy=partner_policy,
                                                               autoreset_mode="same_step"))
        return _seeded_and_normalized(VecMonitor(adapter), hyperparams, seed)

    def build() -> Any:
        return make_learner_env(hyperparams.env_kind, scenario, merged, hyperparams.reward, hyperparams.gamma,
                                hyperparams.residual_scale, hyperparams.communication_delay, partner)

    dummy: VecEnv
    if kind in SLOT_KINDS:
        dummy = VecMonitor(SharedPolicyVecEnv([build] * count, with_state=kind in CRITIC_STATE_KINDS))
    else:
        monitored: List[Callable[[], Any]] = [lambda: Monitor(build())] * count
        dummy = DummyVecEnv(monitored)
    return _seeded_and_normalized(dummy, hyperparams, seed)


def _every_slave_vec_env(hyperparams: Hyperparams, probe: Any, scenario: Any, merged: Mapping[str, Any], count: int,
                         vec_env: str, seed: int, num_threads: Optional[int]) -> Tuple[VecEnv, Optional[VecNormalize]]:
    """A ``slave-only`` learner on a team of more than two: one slot per slave (each from its own
    observation, one policy), the baseline master from its own; `count` copies of the team, so
    ``count (R - 1)`` slots. On the batched env (:class:`BatchedSingleAgentView`) or single env
    copies (``SharedPolicyVecEnv(scripted=...)``), the same episodes slot for slot. `probe`: one
    env of the team (the baseline master's gains and layout are read from it)."""
    if hyperparams.env_kind != "slave-only" or hyperparams.communication_delay is not None:
        raise ConfigError(f"{hyperparams.env_kind} with more than two robots: only the plain slave-only learner "
                          "learns beside a team of slaves")
    if resolve_learner_vec_env(hyperparams, vec_env, count) == "batched":
        batched = make_batched_env(count, scenario, merged, hyperparams.reward, hyperparams.gamma, num_threads,
                                   None, hyperparams.stagger_starts)
        view = BatchedSingleAgentView("slave", batched_env=batched, autoreset_mode="same_step")
        return _seeded_and_normalized(VecMonitor(BatchedViewVecEnv(view)), hyperparams, seed)

    def build() -> Any:
        return make_parallel_env(scenario, merged, hyperparams.reward, hyperparams.gamma)

    master = probe.possible_agents[0]
    scripted = {master: AdmittancePolicy(probe.unwrapped).agents[master]}  # eq. (3) on the config: one for all copies
    dummy = VecMonitor(SharedPolicyVecEnv([build] * count, scripted=scripted))
    return _seeded_and_normalized(dummy, hyperparams, seed)


def _seeded_and_normalized(vec_env: VecEnv, hyperparams: Hyperparams,
                           seed: int) -> Tuple[VecEnv, Optional[VecNormalize]]:
    """Seeded, normalised (``VecNormalize``: statistics of single observations), then stacked
    (``VecFrameStack`` of normalised observations), as RL Zoo orders them."""
    vec_env.seed(seed)
    normalizer = None
    if hyperparams.normalize is not None:
        normalizer = FlooredVecNormalize(vec_env, gamma=hyperparams.gamma, **hyperparams.normalize)
        vec_env = normalizer
    if hyperparams.frame_stack > 1:
        vec_env = VecFrameStack(vec_env, hyperparams.frame_stack)
    return vec_env, normalizer
