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

from baselines.admittance import AdmittancePolicy
from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.batched import FINAL_INFO, FINAL_OBS, FINAL_STATE, BatchedCableEnv
from cable_comanip_env.envs.views import learner_and_partner
from cable_comanip_env.task.batched_task import NON_FINITE_CODE

#: ``(n, obs_dim) observations -> (n, 3) actions``: the scripted robot of a single-learner view.
BatchPartnerPolicy = Callable[[np.ndarray], np.ndarray]
#: Prefix of the per-term reward contributions a reward-wrapped batched env reports.
COMPONENT_PREFIX = "reward_component_"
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
                 overrides: Dict[str, Any]):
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
            batched_env = BatchedCableEnv(1 if num_envs is None else num_envs, scenario, num_threads=num_threads,
                                          **overrides)
        elif overrides or scenario is not DEFAULT_SCENARIO or num_threads is not None:
            raise ValueError("pass either batched_env or scenario/num_threads/overrides, not both")
        elif num_envs is not None and num_envs != batched_env.num_envs:
            raise ValueError(f"num_envs={quote(num_envs)} differs from the batched env's {batched_env.num_envs}")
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
        self.num_envs = batched_env.num_envs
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
        self._pending = done.copy()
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


class BatchedSingleAgentView(_BatchedView):
    """One robot learns in every copy from its own local observation; the other runs the baseline.

    Args:
        learner: ``"slave"`` or ``"master"``.
        num_envs, scenario, num_threads, batched_env, **overrides: as :class:`_BatchedView`.
        partner_policy: ``(n, obs_dim) -> (n, 3)`` for the other robot, fed that robot's own
            observations; default the paper's admittance controller (``act_batch``).

    Reward: the learner's reward (N,) float64. Infos: the learner's numeric infos plus
    ``cable_tensions`` (N, 1).
    """

    def __init__(self, learner: str = "slave", num_envs: Optional[int] = None, scenario: Any = DEFAULT_SCENARIO,
                 num_threads: Optional[int] = None, partner_policy: Optional[BatchPartnerPolicy] = None,
                 batched_env: Any = None, **overrides: Any):
        super().__init__(num_envs, scenario, num_threads, batched_env, overrides)
        self.learner, self.partner = learner_and_partner(learner, self._base.possible_agents)
        #: The agents whose actions the learner chooses.
        self.controlled_agents: Tuple[str, ...] = (learner,)
        if partner_policy is None:
            partner_policy = AdmittancePolicy(self._base).agents[self.partner].act_batch
        self.partner_policy = partner_policy
        self._set_spaces(self.batched_env.observation_space(learner), self.batched_env.action_space(learner))
        self._partner_observations: Optional[np.ndarray] = None

    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        observations, infos = self._reset_batched(seed, options)
        self._partner_observations = observations[self.partner]
        return observations[self.learner], self._vector_infos(self._info(infos[self.learner]), _none(self), None, None)

    def step(self, actions: Any):
        learner_actions = self._actions(actions, self._action_width)
        assert self._partner_observations is not None
        held = self._held()
        if held is None:
            partner_actions = self.partner_policy(self._partner_observations)
        else:  # a held copy's partner does not act (as a single view's reset)
            partner_actions = np.zeros((self.num_envs, 3), np.float32)
            moving = ~held
            if moving.any():
                partner_actions[moving] = self.partner_policy(self._partner_observations[moving])
        observations, rewards, terminations, truncations, infos = self._step_batched(
            {self.learner: learner_actions, self.partner: partner_actions})
        self._partner_observations = observations[self.partner]
        info = infos[self.learner]
        terminated, truncated = terminations[self.learner], truncations[self.learner]
        done = terminated | truncated
        final_obs = info.get(FINAL_OBS)
        final_info = self._info(info[FINAL_INFO]) if FINAL_INFO in info else None
        observation, vector_infos = self._outputs(observations[self.learner], self._info(info), done, final_obs,
                                                  final_info)
        return observation, rewards[self.learner], terminated, truncated, vector_infos

    def _info(self, info: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
        out = {key: value for key, value in info.items() if not _is_final(key)}
        out["cable_tensions"] = np.asarray(info["cable_tension"], np.float64)[:, None].copy()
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
