"""Gymnasium views on the parallel env: one learner, the rest of the world scripted.

Each view is a thin :class:`gymnasium.Env` around one parallel env (a
:class:`~cable_comanip_env.CableComanipEnv`, possibly wrapped, e.g. by the reward wrappers of
:mod:`cable_comanip_env.reward_wrappers`). The step logic lives in the parallel env only; a
view chooses what the learner sees and commands and fills in the other robot's action.

=====================================  ===================  =================  ======================
id                                     learner commands     learner observes   other robot
=====================================  ===================  =================  ======================
``CableComanip/SlaveOnly-v0``          slave (3,)           slave obs (15,)    admittance baseline
``CableComanip/MasterOnly-v0``         master (3,)          master obs (18,)   admittance baseline
``CableComanip/Centralized-v0``        both (6,)            ``state()`` (39,)  - (an oracle *with*
                                                                                communication)
=====================================  ===================  =================  ======================

For a team of N >= 3 (``num_robots``), MasterOnly's partners are every slave (3 numbers each, the
learner's observation unchanged) and Centralized commands all N robots (3N); SlaveOnly is one
learner for every slave, which is ``gym.make_vec`` with one sub-environment per slave
(:class:`~cable_comanip_env.envs.batched_views.BatchedSingleAgentView`), so ``gym.make`` refuses it.

SlaveOnly and MasterOnly are communication-less: the learner sees only its own robot's local
observation, as in the paper. Centralized sees the load and both robots and commands both: the
upper bound that shows what communication-less control costs. Actions are the parallel env's
(normalised accelerations in [-1, 1], world frame; the centralized action is master's 3 then
slave's 3).

Rewards: SlaveOnly/MasterOnly return the learner's reward from the parallel env; Centralized
returns the mean of both agents' rewards (equal under the default team reward). Infos: the
learner's infos of the parallel env (task metrics such as ``load_position_error`` and
``is_success`` whatever the reward), plus ``cable_tensions``: the tensions [N] of the cables of
the robots the learner commands, in :attr:`controlled_agents` order. The centralized info holds
the shared metrics, ``cable_tensions`` of both cables, ``agent_infos`` (both agents' infos) and,
when the parallel env is reward-wrapped, ``reward_components`` averaged over the agents.

    >>> import gymnasium as gym
    >>> env = gym.make("cable_comanip_env:CableComanip/SlaveOnly-v0", internal_force=1.5)
    >>> observation, info = env.reset(seed=0)

Episodes last ``task.time_limit``: the parallel env truncates, and the registrations
(:mod:`cable_comanip_env.envs.registration`) add no ``TimeLimit`` of their own, so
``gym.make(id, time_limit=60.0)`` runs 60 s.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Mapping, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cable_comanip_env.core.config import DEFAULT_SCENARIO
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.rendering import RENDER_MODES
from cable_comanip_env.task.termination import TERMINATION_REASONS, TerminationReason

#: ``observation (one agent's vector) -> action (3,)``: the scripted robot of a single-agent view.
PartnerPolicy = Callable[[np.ndarray], np.ndarray]


class _ParallelView(gym.Env):
    """What every view shares: owning the parallel env, seeding, rendering, closing."""

    # Every accepted mode (gym.make reads the class's: "human" reaches the env, no HumanRendering
    # wrapper); an instance lists the parallel env's, the modes that can work here.
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, scenario: Any, render_mode: Optional[str], parallel_env, overrides: Dict[str, Any]):
        if parallel_env is None:
            parallel_env = CableComanipEnv(scenario, render_mode=render_mode, **overrides)
        elif overrides or scenario is not DEFAULT_SCENARIO:
            raise ValueError("pass either parallel_env or scenario/overrides, not both")
        self.parallel_env = parallel_env
        core: CableComanipEnv = parallel_env.unwrapped
        #: Numeric infos (``info_format="numeric"``): the views' own info entries are arrays too.
        self._numeric = core.info_format == "numeric"
        #: The parallel env's :class:`~cable_comanip_env.core.params.EnvConfig`.
        self.config = core.config
        self.render_mode = core.render_mode
        self.metadata = {**self.metadata, "render_fps": core.metadata["render_fps"],
                         "render_modes": list(core.metadata["render_modes"])}

    @property
    def max_episode_steps(self) -> int:
        """Control steps until the scenario's time limit truncates the episode."""
        return self.parallel_env.unwrapped.max_episode_steps

    def _reset_parallel(self, seed: Optional[int], options: Optional[dict]):
        super().reset(seed=seed)  # gymnasium's own generator; the draws happen in the parallel env
        return self.parallel_env.reset(seed=seed, options=options)

    def render(self):
        """An RGB frame (H, W, 3) uint8 from the parallel env (``render_mode="rgb_array"``)."""
        return self.parallel_env.render()

    def close(self):
        self.parallel_env.close()


def learners_and_partners(learner: str, agents) -> Tuple[Tuple[str, ...], Tuple[str, ...]]:
    """``(learners, partners)`` of the single-learner views for the team `agents` (robot 0 the master).

    ``"master"``: the master learns, every slave is a partner. ``"slave"``: every slave learns (one
    policy, each from its own observation), the master is the partner. For the paper's team both
    tuples hold one name.

    Raises:
        ValueError: `learner` is neither role.
    """
    agents = tuple(agents)
    if learner not in ("master", "slave"):
        raise ValueError(f"learner={quote(learner)}; expected 'master' or 'slave'")
    learners = agents[:1] if learner == "master" else agents[1:]
    return learners, tuple(a for a in agents if a not in learners)


class ScriptedPartners:
    """The robots a single-learner view flies by a scripted policy, each from its own observation:
    what the single views here and the batched ones (:mod:`~cable_comanip_env.envs.batched_views`)
    share. :meth:`_script_partners` sets them up; ``partner_policy`` reads or replaces the policy."""

    #: The robots a scripted policy flies, in robot order.
    partners: Tuple[str, ...]
    #: The partner of the paper's team of two (the first partner otherwise).
    partner: str
    #: Each partner's policy (``observation -> action``, or ``(n, obs_dim) -> (n, 3)`` when batched).
    partner_policies: Dict[str, Callable[[np.ndarray], np.ndarray]]

    def _script_partners(self, partners: Tuple[str, ...], policy: Any, env: Any, batched: bool = False) -> None:
        """Fly `partners` by `policy` (see :func:`partner_policies`; None: the baseline of `env`)."""
        self.partners, self.partner = tuple(partners), partners[0]
        self._partner_env, self._partner_batched = env, batched
        self.partner_policies = partner_policies(policy, self.partners, env, batched)

    @property
    def partner_policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """The policy of :attr:`partner` (the only partner of a team of two); setting it gives
        every partner that policy."""
        return self.partner_policies[self.partner]

    @partner_policy.setter
    def partner_policy(self, policy: Callable[[np.ndarray], np.ndarray]) -> None:
        self.partner_policies = partner_policies(policy, self.partners, self._partner_env, self._partner_batched)


class SingleAgentView(ScriptedPartners, _ParallelView):
    """One robot learns from its own local observation; the others run a scripted policy.

    Args:
        learner: ``"slave"`` or ``"master"``.
        scenario: a shipped scenario name or a YAML path (as ``parallel_env``).
        render_mode: ``None``, ``"rgb_array"`` or ``"human"`` (with ``render_width``,
            ``render_height``, ``camera`` among the keywords, as for the parallel env).
        partner_policy: ``observation -> action`` for every other robot, each fed its own
            observation (or a mapping agent -> policy); default the paper's admittance controller
            (``baselines``).
        parallel_env: use this (possibly wrapped) parallel env instead of building one; then
            leave scenario and overrides out.
        **overrides: config overrides, as for ``parallel_env`` (``internal_force=1.5``).

    Teams: the master learns beside any number of baseline slaves. A slave learns alone only in the
    paper's team of two: with more slaves, one learner flies them all, which is a vector env of one
    sub-environment per slave (``gym.make_vec``, :mod:`~cable_comanip_env.envs.batched_views`).

    The spaces are the learner's spaces of the parallel env; see the module docstring for the
    reward and the infos.
    """

    def __init__(self, learner: str = "slave", scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None,
                 partner_policy: Any = None, parallel_env=None, **overrides: Any):
        owned = parallel_env is None
        super().__init__(scenario, render_mode, parallel_env, overrides)
        try:
            self._choose_robots(learner, partner_policy)
        except Exception:
            if owned:  # an env this view built for itself; a caller's env stays the caller's
                self.parallel_env.close()
            raise

    def _choose_robots(self, learner: str, partner_policy: Any) -> None:
        agents = self.parallel_env.possible_agents
        learners, partners = learners_and_partners(learner, agents)
        if len(learners) != 1:
            raise ValueError(f"a team of {len(agents)} robots has {len(learners)} slaves, and one slave-only learner "
                             f"flies them all: use gym.make_vec(id, num_envs={len(learners)} * copies, ...) with its "
                             "default vector entry point, one sub-environment per slave (gym.make and the 'sync' and "
                             "'async' vector modes give one learner to a team of two)")
        self.learner = learners[0]
        #: The agents whose actions the learner chooses.
        self.controlled_agents: Tuple[str, ...] = (self.learner,)
        self._script_partners(partners, partner_policy, self.parallel_env.unwrapped)
        self.observation_space = self.parallel_env.observation_space(self.learner)
        self.action_space = self.parallel_env.action_space(self.learner)
        #: The parallel env's last observations (every agent's; the partners act on theirs).
        self._last_observations: Optional[Dict[str, np.ndarray]] = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        observations, infos = self._reset_parallel(seed, options)
        self._last_observations = observations
        return observations[self.learner], self._info(infos)

    def step(self, action):
        observations = self._last_observations
        if observations is None:
            raise RuntimeError("step() before reset()")
        actions = {agent: policy(observations[agent]) for agent, policy in self.partner_policies.items()}
        actions[self.learner] = action
        observations, rewards, terminations, truncations, infos = self.parallel_env.step(actions)
        self._last_observations = observations
        learner = self.learner
        return (observations[learner], float(rewards[learner]), bool(terminations[learner]),
                bool(truncations[learner]), self._info(infos))

    def _info(self, infos: Dict[str, dict]) -> dict:
        info = dict(infos[self.learner])
        tensions = (info["cable_tension"],)
        info["cable_tensions"] = np.array(tensions) if self._numeric else tensions
        return info


def partner_policies(policy: Any, partners: Tuple[str, ...], env: Any,
                     batched: bool = False) -> Dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Each partner's scripted policy: `policy` for every one (a callable), its entry (a mapping with
    one per partner), or by default the admittance baseline of `env`'s config for each
    (``act_batch`` when `batched`).

    Raises:
        ValueError: a mapping that does not name exactly the partners, or a non-callable policy.
    """
    if policy is None:
        from baselines import AdmittancePolicy  # the baselines package ships with the env

        laws = AdmittancePolicy(env).agents
        return {a: (laws[a].act_batch if batched else laws[a]) for a in partners}
    if isinstance(policy, Mapping):
        if set(policy) != set(partners):
            raise ValueError(f"partner_policy names {sorted(map(str, policy))}; expected one policy per partner "
                             f"{list(partners)}")
        chosen = {a: policy[a] for a in partners}
    else:
        chosen = {a: policy for a in partners}
    for agent, candidate in chosen.items():
        if not callable(candidate):
            raise ValueError(f"partner_policy for {agent!r} is not callable: {quote(candidate)}")
    return chosen


class SlaveOnlyView(SingleAgentView):
    """``CableComanip/SlaveOnly-v0``: the slave learns; the master is the admittance baseline."""

    def __init__(self, scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None, **kwargs: Any):
        super().__init__("slave", scenario, render_mode, **kwargs)


class MasterOnlyView(SingleAgentView):
    """``CableComanip/MasterOnly-v0``: the master learns; the slave is the admittance baseline."""

    def __init__(self, scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None, **kwargs: Any):
        super().__init__("master", scenario, render_mode, **kwargs)


class CentralizedView(_ParallelView):
    """``CableComanip/Centralized-v0``: one learner sees the full state and commands both robots.

    Observation: the parallel env's :meth:`~cable_comanip_env.CableComanipEnv.state` (39,)
    (layout ``parallel_env.unwrapped.state_layout``). Action: Box(-1, 1, (6,)), master's then
    slave's normalised acceleration. Reward: the mean of both agents' rewards.

    Args: as :class:`SingleAgentView`, without ``learner`` and ``partner_policy``.
    """

    def __init__(self, scenario: Any = DEFAULT_SCENARIO, render_mode: Optional[str] = None, parallel_env=None,
                 **overrides: Any):
        super().__init__(scenario, render_mode, parallel_env, overrides)
        self.controlled_agents: Tuple[str, ...] = tuple(self.parallel_env.possible_agents)
        self.observation_space = self.parallel_env.unwrapped.state_space
        self.action_space = spaces.Box(-1.0, 1.0, (3 * len(self.controlled_agents),), np.float32)
        self._last_observation: Optional[np.ndarray] = None
        state_space = self.parallel_env.unwrapped.state_space
        self._state_bounds = (state_space.low, state_space.high)
        self._action_slices = tuple((agent, slice(3 * i, 3 * i + 3)) for i, agent in enumerate(self.controlled_agents))

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        _, infos = self._reset_parallel(seed, options)
        self._last_observation = self._observation()
        return self._last_observation, self._info(infos)

    def step(self, action):
        agents = self.controlled_agents
        try:
            action = np.asarray(action)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"action is not numeric: {str(action)[:60]}") from None
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}; expected {self.action_space.shape} "
                             "(3 numbers per robot, in agent order)")
        actions = {agent: action[part] for agent, part in self._action_slices}
        _, rewards, terminations, truncations, infos = self.parallel_env.step(actions)
        info = self._info(infos)
        if "reward_components" in info:
            reward = sum(info["reward_components"].values())  # exactly the sum of its components
        else:
            reward = sum(float(rewards[a]) for a in agents) / len(agents)
        if not _diverged(infos[agents[0]]):
            self._last_observation = self._observation()
        elif self._last_observation is not None:  # MuJoCo diverged: a copy of the last finite state, as the
            self._last_observation = self._last_observation.copy()  # parallel env does
        return self._last_observation, reward, any(terminations.values()), any(truncations.values()), info

    def _observation(self) -> np.ndarray:
        # The state at a termination may lie beyond the bounds (e.g. a cable over its breaking
        # tension); the learner gets it clipped, as the parallel env clips its observations.
        low, high = self._state_bounds
        return np.clip(self.parallel_env.state(), low, high)

    def _info(self, infos: Dict[str, dict]) -> dict:
        agents = self.controlled_agents
        info = {key: value for key, value in infos[agents[0]].items()
                if key not in ("cable_tension", "reward_terms", "reward_components", "reward_term_values")}
        tensions = tuple(infos[a]["cable_tension"] for a in agents)
        info["cable_tensions"] = np.array(tensions) if self._numeric else tensions
        if self._numeric:  # numbers and arrays only: no nested agent infos
            return info
        components = [infos[a].get("reward_components") for a in agents]
        present = [c for c in components if c is not None]
        if len(present) == len(agents) and all(c.keys() == present[0].keys() for c in present):
            # The view's reward is the agents' mean, so its components are their means too.
            info["reward_components"] = {name: sum(c[name] for c in present) / len(agents) for name in present[0]}
        info["agent_infos"] = infos
        return info


_NON_FINITE_CODE = TERMINATION_REASONS.index(TerminationReason.NON_FINITE_STATE.value)


def _diverged(info: Dict[str, Any]) -> bool:
    """Whether the step's info says MuJoCo diverged (readable or numeric infos)."""
    if "termination_code" in info:
        return int(info["termination_code"]) == _NON_FINITE_CODE
    return info["termination_reason"] == TerminationReason.NON_FINITE_STATE.value
