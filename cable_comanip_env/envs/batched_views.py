"""Gymnasium vector views on the batched env: the gym ids' ``gym.make_vec(..., "vector_entry_point")``.

Each class is a :class:`gymnasium.vector.VectorEnv` over one
:class:`~cable_comanip_env.envs.batched.BatchedCableEnv` (or anything with its interface, e.g. a
reward-wrapped one from :mod:`cable_comanip_env.envs.batched_rewards`). Copy ``i`` behaves exactly as
the single view of :mod:`cable_comanip_env.envs.views` of the same id with numeric infos
(``info_format="numeric"``), reset with seed ``s + i`` and then without a seed after each episode:

* :class:`BatchedSlaveOnlyView` / :class:`BatchedMasterOnlyView`: the learner commands its robot,
  (N, 3), and sees its own local observation; the partner runs the admittance baseline on its own
  observations, one batched call per step (``AdmittanceAgent.act_batch``, row for row the
  single view's partner);
* :class:`BatchedCentralizedView`: the learner sees the clipped ``state()`` (N, 39) and commands
  both robots, (N, 6) (master's 3 then slave's 3); the reward is the mean of both agents' rewards.

Autoreset (``autoreset_mode=``, Gymnasium's modes, in ``metadata["autoreset_mode"]``):

* ``"next_step"`` (the default, as Gymnasium's own vector envs; its vector wrappers such as
  ``NormalizeObservation`` need it): the step where copy ``i`` ends returns its last observation,
  reward, flags and infos; the next step returns the new episode's reset observation and infos,
  reward 0, terminated and truncated False, and ignores that copy's action (the batched env holds
  the copy: ``BatchedCableEnv.step(..., hold=...)``). Exactly ``SyncVectorEnv``'s ``NEXT_STEP``.
  Needs a batched env whose ``step`` takes ``hold=``: a plain or a reward-wrapped one
  (``BatchedRewardEnv``: its rules do not step on held copies), not the residual-action one.
* ``"same_step"`` (the batched env's own; the SB3 adapters of
  :mod:`cable_comanip_env.learning.batched_vec_env` use it): on the step where copy ``i`` ends,
  row ``i`` of the observation and of the infos are the new episode's reset ones, and
  ``infos["final_obs"]`` (an object array, as ``SyncVectorEnv`` gives it) and ``infos["final_info"]``
  (a dict of (N,) arrays) hold the old episode's last ones where ``infos["_final_obs"]`` is True.

Infos are Gymnasium vector infos: one array per key with a ``_key`` mask (every copy reports every
key). ``cable_tensions`` is (N, 1) for a single robot, (N, 2) for the centralized learner.

    >>> import gymnasium as gym
    >>> envs = gym.make_vec("CableComanip/SlaveOnly-v0", num_envs=8)   # NEXT_STEP autoreset
    >>> observations, infos = envs.reset(seed=0)   # copy i seeded 0 + i
    >>> sb3_style = gym.make_vec("CableComanip/SlaveOnly-v0", num_envs=8, autoreset_mode="same_step")
"""

from __future__ import annotations

import inspect
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.batched import FINAL_INFO, FINAL_OBS, FINAL_STATE, BatchedCableEnv
from cable_comanip_env.envs.client_options import load_env_config
from cable_comanip_env.envs.views import ScriptedPartners, learners_and_partners
from cable_comanip_env.task.batched_task import NON_FINITE_CODE

#: ``(n, obs_dim) observations -> (n, 3) actions``: the scripted robot of a single-learner view.
BatchPartnerPolicy = Callable[[np.ndarray], np.ndarray]
#: Prefix of the per-term reward contributions a reward-wrapped batched env reports.
COMPONENT_PREFIX = "reward_component_"
#: Keywords of the batched env that are not config overrides.
_ENV_OPTIONS = ("max_cycles", "stagger_starts")
#: Per-agent info keys the centralized view leaves out (it reports both tensions as ``cable_tensions``).
_CENTRAL_DROPPED = ("cable_tension",)


def base_env(env: Any) -> BatchedCableEnv:
    """The :class:`BatchedCableEnv` under `env` (itself, or the innermost of its ``env`` chain).

    Raises:
        ValueError: `env` is neither a batched env nor a wrapper of one.
    """
    seen = 0
    while not isinstance(env, BatchedCableEnv):
        inner = getattr(env, "env", None)
        if inner is None or seen > 16:
            raise ValueError(f"expected a BatchedCableEnv or a wrapper of one, got {type(env).__name__}")
        env, seen = inner, seen + 1
    return env


def _takes_hold(env: Any) -> bool:
    """Whether `env`'s ``step`` takes ``hold=`` (``NEXT_STEP`` needs it): the batched env and the
    reward-wrapped one do."""
    try:
        return "hold" in inspect.signature(env.step).parameters
    except (TypeError, ValueError):  # no signature to read
        return False


class _BatchedView(VectorEnv):
    """What every batched view shares: owning the batched env, seeding, spaces, infos, closing.

    Args:
        num_envs: copies (when building the batched env; must match `batched_env`'s otherwise).
        scenario: a shipped scenario name, a YAML path or an ``EnvConfig``.
        num_threads: MuJoCo's threads for the batch (default: the batched env's).
        batched_env: use this (possibly reward-wrapped) batched env; then leave scenario and
            overrides out.
        **overrides: config overrides, as for ``parallel_env`` (``internal_force=1.5``), and
            ``autoreset_mode``: ``"next_step"`` (default) or ``"same_step"`` (or Gymnasium's
            ``AutoresetMode``), see the module docstring.
    """

    metadata: Dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: Optional[int], scenario: Any, num_threads: Optional[int], batched_env: Any,
                 overrides: Dict[str, Any], slots_per_copy: Callable[[Tuple[str, ...]], int] = lambda team: 1):
        render_mode = overrides.pop("render_mode", None)
        if render_mode is not None:
            raise ValueError(f"render_mode={quote(render_mode)}: the batched views do not render; use "
                             "vectorization_mode='sync' for rendering")
        info_format = overrides.pop("info_format", "numeric")
        if info_format != "numeric":
            raise ValueError(f"info_format={quote(info_format)}: the batched views' infos are numeric arrays "
                             "(info_format='numeric')")
        autoreset_mode = autoreset_mode_of(overrides.pop("autoreset_mode", AutoresetMode.NEXT_STEP))
        if "observation_format" in overrides:
            raise ValueError("observation_format is not an option of the views (they observe local observations "
                             "or the state)")
        if batched_env is None:
            # The scenario is read once: its team sets the copies, and the batched env is built from it.
            options = {key: overrides.pop(key) for key in _ENV_OPTIONS if key in overrides}
            config = load_env_config(scenario, options.pop("max_cycles", None), overrides)
            slots = slots_per_copy(tuple(config.agents))
            batched_env = BatchedCableEnv(_copies(num_envs, slots), config, num_threads=num_threads, **options)
        elif overrides or scenario is not DEFAULT_SCENARIO or num_threads is not None:
            raise ValueError("pass either batched_env or scenario/num_threads/overrides, not both")
        else:
            slots = slots_per_copy(tuple(batched_env.possible_agents))
            if num_envs is not None and num_envs != slots * batched_env.num_envs:
                raise ValueError(f"num_envs={quote(num_envs)} differs from the batched env's {batched_env.num_envs} "
                                 f"copies x {slots} sub-environments each")
        base = base_env(batched_env)
        if base.observation_format != "local":
            raise ValueError("the views need a batched env with observation_format='local'")
        if autoreset_mode is AutoresetMode.NEXT_STEP and not _takes_hold(batched_env):
            raise ValueError(f"autoreset_mode='next_step' holds copies for a step, which {type(batched_env).__name__} "
                             "cannot (its step() has no hold=): pass autoreset_mode='same_step' with it")
        #: ``AutoresetMode.NEXT_STEP`` or ``AutoresetMode.SAME_STEP`` (also ``metadata["autoreset_mode"]``).
        self.autoreset_mode = autoreset_mode
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        # NEXT_STEP: the copies whose episode ended on the last step (the batched env has reset
        # them; this step they report that reset and do not advance).
        self._pending = np.zeros(batched_env.num_envs, bool)
        self.batched_env = batched_env
        #: The batched env's copies; each holds :attr:`slots_per_copy` consecutive sub-environments.
        self.copies: int = batched_env.num_envs
        #: Sub-environments per copy: one per learning robot (the slaves of a slave-only view).
        self.slots_per_copy: int = slots
        self.num_envs = self.copies * slots
        #: The scenario (:class:`~cable_comanip_env.core.params.EnvConfig`).
        self.config = base.config
        self.render_mode = None
        self._base = base
        self._started = False

    @property
    def max_episode_steps(self) -> int:
        """Control steps until the scenario's time limit truncates an episode."""
        return self._base.max_episode_steps

    def _set_spaces(self, observation_space: spaces.Box, action_space: spaces.Box) -> None:
        self.single_observation_space = observation_space
        self.single_action_space = action_space
        self.observation_space = batch_space(observation_space, self.num_envs)
        self.action_space = batch_space(action_space, self.num_envs)
        self._action_width = int(np.prod(action_space.shape))

    def _reset_batched(self, seed: Any, options: Optional[dict]):
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            super().reset(seed=int(seed))  # Gymnasium's own generator; the draws happen in the copies
            if self.slots_per_copy > 1:  # copy i: the seed of its first sub-environment, s + slots * i
                seed = [int(seed) + self.slots_per_copy * i for i in range(self.copies)]
        observations, infos = self.batched_env.reset(seed=seed, options=options)
        self._started = True
        self._pending[:] = False
        return observations, infos

    def _step_batched(self, actions: Dict[str, np.ndarray]):
        """The batched env's step; under ``NEXT_STEP`` the copies reset on the last step hold still."""
        if self._pending.any():
            return self.batched_env.step(actions, hold=self._pending)
        return self.batched_env.step(actions)

    def _held(self) -> Optional[np.ndarray]:
        """The copies this step holds (``NEXT_STEP``, just reset), or None."""
        return self._pending if self._pending.any() else None

    def _outputs(self, observation: np.ndarray, info: Dict[str, np.ndarray], done: np.ndarray,
                 final_obs: Optional[np.ndarray], final_info: Optional[Dict[str, np.ndarray]]):
        """``(observation, vector infos)`` of a step in the view's autoreset mode, from the batched
        env's ``SAME_STEP`` outputs (`final_obs`, `final_info`: the ended copies' last ones)."""
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            return observation, self._vector_infos(info, done, final_obs, final_info)
        # a copy's sub-environments end together: the copy is pending when they do
        self._pending = np.asarray(done.reshape(self.copies, self.slots_per_copy).any(axis=1))
        if done.any():
            assert final_obs is not None and final_info is not None
            observation = observation.copy()
            observation[done] = final_obs[done]  # NEXT_STEP: the episode's last observation and infos now
            info = dict(info)
            for key, value in info.items():
                value = np.array(value, copy=True)
                value[done] = np.asarray(final_info[key])[done]
                info[key] = value
        return observation, self._vector_infos(info, done, None, None)

    def _actions(self, actions: Any, width: int) -> np.ndarray:
        if not self._started:
            raise RuntimeError("step() before reset(); call reset() first")
        try:
            array = np.asarray(actions)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"actions are not numeric: {quote(actions)}") from None
        if array.shape != (self.num_envs, width):
            raise ValueError(f"actions have shape {array.shape}; expected ({self.num_envs}, {width})")
        return array

    def _vector_infos(self, info: Dict[str, np.ndarray], done: np.ndarray, final_obs: Optional[np.ndarray],
                      final_info: Optional[Dict[str, np.ndarray]]) -> Dict[str, Any]:
        """Gymnasium vector infos: arrays with all-True masks, plus final_obs/final_info where `done`."""
        everyone = np.ones(self.num_envs, bool)
        out: Dict[str, Any] = {}
        for key, value in info.items():
            out[key] = value
            out["_" + key] = everyone.copy()
        if final_obs is not None and final_info is not None and done.any():
            rows = np.flatnonzero(done)
            objects = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                objects[i] = final_obs[i].copy()
            nested: Dict[str, Any] = {}
            for key, value in final_info.items():
                nested[key] = value
                nested["_" + key] = done.copy()
            out[FINAL_OBS], out["_" + FINAL_OBS] = objects, done.copy()
            out[FINAL_INFO], out["_" + FINAL_INFO] = nested, done.copy()
        return out

    def close_extras(self, **kwargs: Any) -> None:
        env = getattr(self, "batched_env", None)  # None when the constructor refused its arguments
        if env is not None:
            env.close()


class BatchedSingleAgentView(ScriptedPartners, _BatchedView):
    """One role learns in every copy from its robots' own local observations; the others run the baseline.

    Args:
        learner: ``"slave"`` or ``"master"``.
        num_envs: sub-environments: one per learning robot and copy (``"master"``: one per copy;
            ``"slave"``: one per slave and copy, so a multiple of N - 1 for a team of N).
        scenario, num_threads, batched_env, **overrides: as :class:`_BatchedView`.
        partner_policy: ``(n, obs_dim) -> (n, 3)`` for every other robot, fed that robot's own
            observations (or a mapping agent -> policy); default the paper's admittance controller
            (``AdmittanceAgent.act_batch``, row for row the single view's partner).

    Sub-environment ``s`` is learner ``s % L`` of copy ``s // L`` for ``L`` learners per copy (the
    slaves in robot order): one policy flies every slave, each from its own observation. For the
    paper's team ``L = 1`` and sub-environment ``i`` is copy ``i``. Reward: that robot's reward,
    float64. Infos: its numeric infos plus ``cable_tensions`` (num_envs, 1). ``reset(seed=s)`` seeds
    copy ``i`` with ``s + L i`` (the seed of its first sub-environment); a list seeds copy by copy.
    A copy's sub-environments end and autoreset together.
    """

    def __init__(self, learner: str = "slave", num_envs: Optional[int] = None, scenario: Any = DEFAULT_SCENARIO,
                 num_threads: Optional[int] = None, partner_policy: Any = None,
                 batched_env: Any = None, **overrides: Any):
        if learner not in ("master", "slave"):
            raise ValueError(f"learner={quote(learner)}; expected 'master' or 'slave'")
        owned = batched_env is None
        super().__init__(num_envs, scenario, num_threads, batched_env, overrides,
                         slots_per_copy=lambda team: len(learners_and_partners(learner, team)[0]))
        #: The learning role; :attr:`learners` its robots (one sub-environment each per copy).
        self.learner = learner
        self.learners, partners = learners_and_partners(learner, self._base.possible_agents)
        #: The agents whose actions the learner chooses.
        self.controlled_agents: Tuple[str, ...] = self.learners
        try:
            self._script_partners(partners, partner_policy, self._base, batched=True)
        except Exception:
            if owned:  # the batched env this view built; a caller's stays the caller's
                self.batched_env.close()
            raise
        shapes = {self.batched_env.observation_space(a).shape for a in self.learners}
        if len(shapes) != 1:  # pragma: no cover - every slave has the slave layout
            raise ValueError(f"the learners {list(self.learners)} observe different layouts {sorted(shapes)}")
        self._set_spaces(self.batched_env.observation_space(self.learners[0]),
                         self.batched_env.action_space(self.learners[0]))
        self._partner_observations: Optional[Dict[str, np.ndarray]] = None

    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        observations, infos = self._reset_batched(seed, options)
        self._partner_observations = {a: observations[a] for a in self.partners}
        observation = self._slots([observations[a] for a in self.learners])
        return observation, self._vector_infos(self._info(infos), _none(self), None, None)

    def step(self, actions: Any):
        learner_actions = self._actions(actions, self._action_width).reshape(self.copies, self.slots_per_copy, -1)
        commands = {agent: learner_actions[:, k] for k, agent in enumerate(self.learners)}
        assert self._partner_observations is not None
        held = self._held()
        for agent, observation in self._partner_observations.items():
            policy = self.partner_policies[agent]
            if held is None:
                commands[agent] = policy(observation)
            else:  # a held copy's partner does not act (as a single view's reset)
                commands[agent] = np.zeros((self.copies, 3), np.float32)
                moving = ~held
                if moving.any():
                    commands[agent][moving] = policy(observation[moving])
        observations, rewards, terminations, truncations, infos = self._step_batched(commands)
        self._partner_observations = {a: observations[a] for a in self.partners}
        first = infos[self.learners[0]]
        terminated = self._slots([terminations[a] for a in self.learners])
        truncated = self._slots([truncations[a] for a in self.learners])
        done = terminated | truncated
        final_obs = final_info = None
        if FINAL_INFO in first:
            final_obs = self._slots([np.asarray(infos[a][FINAL_OBS]) for a in self.learners])
            final_info = self._info({a: infos[a][FINAL_INFO] for a in self.learners})
        observation, vector_infos = self._outputs(self._slots([observations[a] for a in self.learners]),
                                                  self._info(infos), done, final_obs, final_info)
        return observation, self._slots([rewards[a] for a in self.learners]), terminated, truncated, vector_infos

    def _slots(self, rows: List[np.ndarray]) -> np.ndarray:
        """Per-learner (copies, ...) arrays as one (copies L, ...) array, sub-environment ``L i + k``
        being learner ``k`` of copy ``i``."""
        if len(rows) == 1:
            return rows[0]
        stacked = np.stack([np.asarray(row) for row in rows], axis=1)
        return stacked.reshape((self.num_envs,) + stacked.shape[2:])

    def _info(self, infos: Dict[str, Dict[str, np.ndarray]]) -> Dict[str, np.ndarray]:
        first = infos[self.learners[0]]
        out = {key: self._slots([infos[a][key] for a in self.learners]) for key in first if not _is_final(key)}
        out["cable_tensions"] = np.asarray(out["cable_tension"], np.float64)[:, None].copy()
        return out


class BatchedSlaveOnlyView(BatchedSingleAgentView):
    """``CableComanip/SlaveOnly-v0``, batched: the slaves learn; the masters run the admittance baseline."""

    def __init__(self, num_envs: Optional[int] = None, scenario: Any = DEFAULT_SCENARIO, **kwargs: Any):
        super().__init__("slave", num_envs, scenario, **kwargs)


class BatchedMasterOnlyView(BatchedSingleAgentView):
    """``CableComanip/MasterOnly-v0``, batched: the masters learn; the slaves run the admittance baseline."""

    def __init__(self, num_envs: Optional[int] = None, scenario: Any = DEFAULT_SCENARIO, **kwargs: Any):
        super().__init__("master", num_envs, scenario, **kwargs)


class BatchedCentralizedView(_BatchedView):
    """``CableComanip/Centralized-v0``, batched: one learner per copy sees the state and commands both robots.

    Observation: the batched env's ``state()`` clipped to its space, (N, 39) float32 (a copy whose
    MuJoCo state diverged keeps its last finite observation, as the single view). Action: (N, 6),
    master's then slave's normalised acceleration. Reward: the mean of both agents' rewards (and of
    their ``reward_component_<name>`` infos, when the batched env is reward-wrapped). Infos: the
    first agent's numeric infos, ``cable_tensions`` (N, 2) of both cables.

    Args: as :class:`_BatchedView`.
    """

    def __init__(self, num_envs: Optional[int] = None, scenario: Any = DEFAULT_SCENARIO,
                 num_threads: Optional[int] = None, batched_env: Any = None, **overrides: Any):
        super().__init__(num_envs, scenario, num_threads, batched_env, overrides)
        self.controlled_agents: Tuple[str, ...] = tuple(self._base.possible_agents)
        self._state_space: spaces.Box = self._base.state_space
        self._set_spaces(self._state_space,
                         spaces.Box(-1.0, 1.0, (3 * len(self.controlled_agents),), np.float32))
        self._last_observation: Optional[np.ndarray] = None

    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        _, infos = self._reset_batched(seed, options)
        self._last_observation = self._observation(self._base.state())
        return self._last_observation.copy(), self._vector_infos(self._info(infos, False), _none(self), None, None)

    def step(self, actions: Any):
        array = self._actions(actions, self._action_width)
        agents = self.controlled_agents
        _, rewards, terminations, truncations, infos = self._step_batched(
            {agent: array[:, 3 * k:3 * k + 3] for k, agent in enumerate(agents)})
        reward = sum(rewards[a] for a in agents) / len(agents)
        terminated = np.logical_or.reduce([terminations[a] for a in agents])
        truncated = np.logical_or.reduce([truncations[a] for a in agents])
        done = terminated | truncated
        assert self._last_observation is not None
        previous = self._last_observation
        observation = self._observation(self._base.state())
        first = infos[agents[0]]
        final_obs = final_info = None
        if done.any():
            final_info = self._info({a: infos[a][FINAL_INFO] for a in agents}, True)
            final_obs = self._observation(first[FINAL_STATE])  # the old episodes' last states
            diverged = done & (np.asarray(first[FINAL_INFO]["termination_code"]) == NON_FINITE_CODE)
            final_obs[diverged] = previous[diverged]  # MuJoCo diverged: the last finite observation
        self._last_observation = observation
        observation, vector_infos = self._outputs(observation.copy(), self._info(infos, False), done, final_obs,
                                                  final_info)
        return observation, reward, terminated, truncated, vector_infos

    def _observation(self, state: np.ndarray) -> np.ndarray:
        # The state at a termination may lie beyond the bounds (e.g. a cable over its breaking
        # tension); the learner gets it clipped, as the single view and the parallel env do.
        return np.clip(state, self._state_space.low, self._state_space.high)

    def _info(self, infos: Dict[str, Dict[str, np.ndarray]], final: bool) -> Dict[str, np.ndarray]:
        agents = self.controlled_agents
        first = infos[agents[0]]
        out = {key: value for key, value in first.items() if not _is_final(key) and key not in _CENTRAL_DROPPED}
        for key in out:
            if key.startswith(COMPONENT_PREFIX):  # the view's reward is the agents' mean: so are its components
                out[key] = np.sum([infos[a][key] for a in agents], axis=0) / len(agents)
        out["cable_tensions"] = np.stack([np.asarray(infos[a]["cable_tension"], np.float64) for a in agents], axis=1)
        return out


#: ``autoreset_mode=`` names -> Gymnasium's modes (the enums and their values are accepted too).
AUTORESET_MODES: Dict[str, AutoresetMode] = {"next_step": AutoresetMode.NEXT_STEP,
                                             "same_step": AutoresetMode.SAME_STEP}


def autoreset_mode_of(value: Any) -> AutoresetMode:
    """``"next_step"``/``"same_step"`` (or ``AutoresetMode.NEXT_STEP``/``SAME_STEP``, or their values
    ``"NextStep"``/``"SameStep"``) as the enum, or ValueError."""
    for name, mode in AUTORESET_MODES.items():
        if isinstance(value, str) and value in (name, mode.value) or value is mode:
            return mode
    raise ValueError(f"autoreset_mode={quote(value)}; expected one of {list(AUTORESET_MODES)} (Gymnasium's "
                     "AutoresetMode.NEXT_STEP or SAME_STEP)")


def _copies(num_envs: Optional[int], slots: int) -> int:
    """The batched env's copies for `num_envs` sub-environments of `slots` per copy, or ValueError."""
    if num_envs is None:
        return 1
    if slots > 1 and (isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer))
                      or num_envs < slots or num_envs % slots):
        raise ValueError(f"num_envs={quote(num_envs)}: the view has one sub-environment per slave, {slots} per copy of "
                         f"the team; pass a positive multiple of {slots}")
    return num_envs // slots if slots > 1 else num_envs


def _is_final(key: str) -> bool:
    return key in (FINAL_OBS, FINAL_INFO, FINAL_STATE, "_" + FINAL_OBS, "_" + FINAL_INFO)


def _none(view: _BatchedView) -> np.ndarray:
    return np.zeros(view.num_envs, bool)


#: Gymnasium id -> batched view class (the ids' ``vector_entry_point``).
BATCHED_VIEWS: Dict[str, type] = {
    "CableComanip/SlaveOnly-v0": BatchedSlaveOnlyView,
    "CableComanip/MasterOnly-v0": BatchedMasterOnlyView,
    "CableComanip/Centralized-v0": BatchedCentralizedView,
}

__all__: List[str] = ["BatchedSingleAgentView", "BatchedSlaveOnlyView", "BatchedMasterOnlyView",
                      "BatchedCentralizedView", "BATCHED_VIEWS", "AUTORESET_MODES", "autoreset_mode_of", "base_env"]
