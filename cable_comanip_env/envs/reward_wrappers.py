"""Composable reward wrappers for the parallel env and its Gymnasium views alike.

In the style of SuperSuit, each wrapper is a lowercase function that takes either kind of env
and returns the matching wrapper: a :class:`RewardParallelWrapper` (a PettingZoo
``BaseParallelWrapper``) around a ``pettingzoo.ParallelEnv`` (:func:`cable_comanip_env.parallel_env`
or any parallel wrapper of it), or a :class:`RewardGymWrapper` (a ``gymnasium.Wrapper``) around a
Gymnasium single-learner view. Wrappers stack in any order::

    env = weighted_terms(cable_comanip_env.parallel_env(), action_rate=0.05, tension_band=0.01)
    env = potential_shaping(env, gamma=0.99)
    env = success_bonus(env, bonus=1.0)
    env = termination_penalty(env, penalty=100.0)

Wrappers
--------
Below, ``info`` is the learner's info of the step, ``a_i`` the clipped (to [-1, 1]) action of
the learner's robot i, ``T_i`` the tension of its cable [N], ``V`` = ``info["storage"]`` the
storage function of eq. (18) [J].

:func:`weighted_terms` ``(env, weights=None, **keyword_weights)`` REPLACES the reward with
``r = -(w_position e_p + w_attitude e_R + w_effort effort + w_action_rate action_rate
+ w_tension_band tension_band + w_storage V)``; the unweighted terms (all >= 0) are

* ``position_error`` = ``info["load_position_error"]`` [m],
* ``attitude_error`` = ``info["load_attitude_error"]`` [rad] (the controllable attitude error),
* ``effort`` = mean over the learner's robots of |a_i|² [-],
* ``action_rate`` = mean over the learner's robots of |a_i(t) - a_i(t-1)|² [-], 0 on the
  first step after a reset,
* ``tension_band`` = mean over the learner's cables of ``max(0, t_low - T_i)² +
  max(0, T_i - t_high)²`` [N²]; the band ``tension_band_limits=(t_low, t_high)`` [N] defaults
  to ``t_low = 0.5`` (taut) and ``t_high = 0.5 * cables.<agent>.breaking_tension`` per cable,
* ``storage`` = V [J] (>= 0 up to rounding near the target).

The weights (:class:`RewardTermWeights`) default to the env's ``reward.position``,
``reward.attitude``, ``reward.effort`` and ``reward.mode`` and 0 for the new terms, so
``weighted_terms(env)`` reproduces the env's own reward (up to rounding).

:func:`potential_shaping` ``(env, gamma, scale=1.0)`` ADDS ``F = gamma Phi(s') - Phi(s)`` with
``Phi(s) = -scale V(s)`` (Ng, Harada & Russell, ICML 1999: leaves the optimal policies
unchanged). ``Phi(s')`` is 0 on a terminated step (the absorbing terminal state); on
truncation it is the real ``Phi(s')``. ``gamma`` must be the learner's discount factor.

:func:`alive_bonus` ``(env, bonus=1.0)`` ADDS ``bonus`` on every step that does not terminate
with a failure (Gymnasium MuJoCo's ``healthy_reward``). Sizing: a failure ends the stream of
per-step rewards, so with per-step costs ``c`` a learner prefers failing to going on whenever
``c / (1 - gamma)`` exceeds the termination penalty; an alive bonus above the typical cost (or a
penalty above the largest ``c / (1 - gamma)``) removes that incentive. With ``Phi = -V <= 0``
the terminal shaping term ``-Phi(s) = scale V(s)`` is a reward, too: keep ``scale V`` at a
failure well below the penalty.

:func:`success_bonus` ``(env, bonus=1.0, once=False)`` ADDS ``bonus`` on every step where
``info["is_success"]`` is True (``once=True``: only on the first such step of an episode).

:func:`termination_penalty` ``(env, penalty=100.0)`` ADDS ``-penalty`` on the step that
terminates the episode with a failure (``terminated`` and ``info["termination_reason"]`` not
None); never on truncation.

Info keys written (on a copy of the info; the inner env's dicts are never modified)
-----------------------------------------------------------------------------------
* ``reward_components``: name -> signed contribution to the reward (float). The returned
  reward is exactly ``sum(info["reward_components"].values())``. A wrapper that adds to the
  reward keeps the incoming components (or ``{"env": reward}`` when the incoming info has none;
  a residual ``"other"`` component keeps the sum when an unaware wrapper in between changed the
  reward) and appends its own: ``"shaping"``, ``"alive_bonus"``, ``"success_bonus"``,
  ``"termination_penalty"``
  (a name already present, e.g. from stacking the same wrapper twice, is accumulated).
  :func:`weighted_terms` discards the incoming components and writes ``"position"``,
  ``"attitude"``, ``"effort"``, ``"action_rate"``, ``"tension_band"``, ``"storage"`` (each
  ``-w * term``). Every wrapper writes all of its names on every step (0.0 when inactive). At
  reset ``reward_components`` is ``{}`` (no reward is paid at reset).
* ``reward_term_values`` (:func:`weighted_terms` only, steps only): the unweighted terms above.

The task metrics (``load_position_error``, ``is_success``, ``storage``, ...) and the env's own
``reward_terms`` are left as the env wrote them, whatever the reward.

The two env kinds
-----------------
* Parallel env: each agent is a learner with its own robot and cable (its action (3,), its
  ``info["cable_tension"]``). With ``mode="team"`` (:func:`weighted_terms` only) every agent gets
  the mean over agents of the per-agent term values and components, hence the same reward;
  with ``mode="individual"`` each agent pays its own effort, action rate and tension band.
* Gymnasium view (``env.unwrapped`` has ``config`` and ``controlled_agents``; the action is
  ``Box(-1, 1, (3k,))`` with robot i at ``action[3i:3i+3]``; ``info["cable_tensions"]`` holds the
  k tensions in ``controlled_agents`` order): one learner owns the k robots and cables, so
  ``mode`` is ignored. ``gymnasium.Wrapper`` does not forward attributes: use
  ``env.unwrapped.config`` or ``env.get_wrapper_attr(...)``.

All of the per-step logic lives in the :class:`RewardRule` classes, which see only a
:class:`StepData` (info, clipped actions (k, 3), tensions (k,), terminated, truncated); the two
wrapper classes only translate each API into :class:`StepData`.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass
from typing import Any, Dict, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
import pettingzoo
from pettingzoo.utils import BaseParallelWrapper

from cable_comanip_env.core.params import AGENTS, EnvConfig
from cable_comanip_env.core.reward_weights import RewardMode
from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative

# (weight field / component name, unweighted term name) of weighted_terms, in reward order.
TERMS: Tuple[Tuple[str, str], ...] = (
    ("position", "position_error"),
    ("attitude", "attitude_error"),
    ("effort", "effort"),
    ("action_rate", "action_rate"),
    ("tension_band", "tension_band"),
    ("storage", "storage"),
)
DEFAULT_TAUT_TENSION = 0.5  # N, default lower edge of the tension band
DEFAULT_HIGH_FRACTION = 0.5  # default upper edge of the band, as a fraction of the breaking tension


# ---------------------------------------------------------------------------------------- weights
@dataclass(frozen=True)
class RewardTermWeights:
    """Weights of :func:`weighted_terms`; the reward is ``-sum(w * term)``.

    Attributes:
        position: on the load position error [1/m].
        attitude: on the controllable attitude error [1/rad].
        effort: on the mean squared clipped action [-].
        action_rate: on the mean squared change of the clipped action [-].
        tension_band: on the mean squared tension outside the band [1/N²].
        storage: on the storage function V [1/J].
        mode: ``team`` or ``individual`` (parallel env only; see the module docstring).
        tension_band_limits: ``(t_low, t_high)`` [N]; ``t_high=None`` is
            ``0.5 * breaking_tension`` of each cable. Needs ``0 <= t_low < t_high``.
    """

    position: float = 1.0
    attitude: float = 1.0
    effort: float = 0.01
    action_rate: float = 0.0
    tension_band: float = 0.0
    storage: float = 0.0
    mode: RewardMode = RewardMode.TEAM
    tension_band_limits: Tuple[float, Optional[float]] = (DEFAULT_TAUT_TENSION, None)

    def __post_init__(self):
        for weight, _ in TERMS:
            value = getattr(self, weight)
            if isinstance(value, (tuple, list)) and weight == "tension_band":
                raise ConfigError(f"reward.tension_band={value!r} is the weight of the term; "
                                  "give the band as tension_band_limits=(low, high)")
            object.__setattr__(self, weight, _non_negative(f"reward.{weight}", value))
        try:
            object.__setattr__(self, "mode", RewardMode(self.mode))
        except ValueError:
            raise ConfigError(f"reward.mode={self.mode!r} must be one of {[m.value for m in RewardMode]}") from None
        object.__setattr__(self, "tension_band_limits", _band_limits(self.tension_band_limits))

    @classmethod
    def resolve(cls, config: EnvConfig, weights: Union[None, Mapping[str, Any], "RewardTermWeights"] = None,
                **keyword_weights: Any) -> "RewardTermWeights":
        """The weights of an env: ``config.reward`` defaults, then `weights`, then keywords.

        Args:
            config: the env's config; gives position, attitude, effort and mode.
            weights: a mapping (e.g. a YAML ``reward:`` section) or a :class:`RewardTermWeights`
                (which then replaces the config defaults).
            **keyword_weights: field values; they win over `weights`.

        Raises:
            ConfigError: an unknown key (with a close-match hint) or an invalid value.
        """
        reward = config.reward
        base = cls(position=reward.position, attitude=reward.attitude, effort=reward.effort, mode=reward.mode)
        if isinstance(weights, RewardTermWeights):
            base, weights = weights, {}
        elif weights is None:
            weights = {}
        elif not isinstance(weights, Mapping):
            raise ConfigError(f"weights must be a mapping or RewardTermWeights, got {type(weights).__name__}")
        changes = {**weights, **keyword_weights}
        _check_keys(changes)
        return dataclasses.replace(base, **changes)

    def band(self, breaking_tension: float, cable: str) -> Tuple[float, float]:
        """The band ``(t_low, t_high)`` [N] of a cable of that breaking tension [N]."""
        low, high = self.tension_band_limits
        if high is None:
            high = DEFAULT_HIGH_FRACTION * breaking_tension
            if not high > low:
                raise ConfigError(f"reward.tension_band_limits low={low} N is not below the default high "
                                  f"{high} N (half the breaking tension) of the {cable} cable; give high too")
        return low, high


def _check_keys(changes: Mapping[str, Any]) -> None:
    names = [f.name for f in dataclasses.fields(RewardTermWeights)]
    for key in changes:
        if key not in names:
            hint = difflib.get_close_matches(str(key), names, n=1)
            raise ConfigError(f"unknown reward key {str(key)!r}" + (f"; did you mean {hint[0]!r}?" if hint else
                              f"; expected one of {names}"))


def _band_limits(value: Any) -> Tuple[float, Optional[float]]:
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ConfigError(f"reward.tension_band_limits={value!r} must be (low, high) in N")
    low = _non_negative("reward.tension_band_limits low", value[0])
    if value[1] is None:
        return low, None
    high = _finite("reward.tension_band_limits high", value[1])
    if not high > low:
        raise ConfigError(f"reward.tension_band_limits=({low}, {high}) needs high > low")
    return low, high


# ---------------------------------------------------------------------------------------- terms
def effort(actions: np.ndarray) -> float:
    """Mean over robots of |a_i|² of clipped actions of shape (k, 3) [-]."""
    return float((actions * actions).sum()) / len(actions)


def action_rate(actions: np.ndarray, previous: Optional[np.ndarray]) -> float:
    """Mean over robots of |a_i(t) - a_i(t-1)|² [-]; 0 without a previous action."""
    if previous is None:
        return 0.0
    change = actions - previous
    return float((change * change).sum()) / len(change)


def tension_band(tensions: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """Mean over cables of ``max(0, low - T)² + max(0, T - high)²`` [N²]."""
    below = np.maximum(low - tensions, 0.0)
    above = np.maximum(tensions - high, 0.0)
    return float((below * below + above * above).sum()) / len(tensions)


def clip_actions(action: Any, robots: int) -> np.ndarray:
    """An action as a float64 array (robots, 3), clipped to [-1, 1] as the env does."""
    return np.clip(np.asarray(action, dtype=np.float64).reshape(robots, 3), -1.0, 1.0)


# ---------------------------------------------------------------------------------------- rules
class StepData(NamedTuple):
    """What a learner's reward depends on at one step.

    Attributes:
        info: the learner's info (metrics of the state after the step).
        actions: the learner's clipped actions, shape (k, 3) (None for rules that do not use them).
        tensions: the tensions of the learner's cables, shape (k,) [N] (as ``actions``).
        terminated, truncated: the learner's end-of-episode flags.
    """

    info: Mapping[str, Any]
    actions: Optional[np.ndarray]
    tensions: Optional[np.ndarray]
    terminated: bool
    truncated: bool


class Contribution(NamedTuple):
    """A rule's output for one learner and step: signed components, optional unweighted terms."""

    components: Dict[str, float]
    term_values: Optional[Dict[str, float]] = None


class RewardRule:
    """One reward transformation, independent of the env API.

    A rule owns the state of each learner (created by :meth:`learner` with the learner's cable
    indices, 0 = master, 1 = slave). ``replaces``: the rule discards the incoming reward.
    ``team``: in a parallel env, each agent gets the mean over agents of the contributions.
    """

    replaces = False
    team = False
    #: Whether :meth:`Learner.step` reads ``StepData.actions`` and ``tensions`` (else they are
    #: None: clipping and packing them costs more than the rest of a cheap rule).
    uses_actions = False

    def learner(self, cables: Tuple[int, ...]) -> "Learner":
        raise NotImplementedError


class Learner:
    """Per-learner state of a rule."""

    def reset(self, info: Mapping[str, Any]) -> None:
        """Start an episode from its reset info."""

    def step(self, step: StepData) -> Contribution:
        raise NotImplementedError


class WeightedTermsRule(RewardRule):
    """:func:`weighted_terms`: the reward is ``-sum(w * term)``."""

    replaces = True
    uses_actions = True

    def __init__(self, config: EnvConfig, weights: RewardTermWeights):
        self.config = config
        self.weights = weights
        self.team = weights.mode is RewardMode.TEAM
        for i, agent in enumerate(AGENTS):  # fail at construction, not at the first step
            weights.band(config.cables[i].breaking_tension, agent)

    def learner(self, cables: Tuple[int, ...]) -> "Learner":
        bands = [self.weights.band(self.config.cables[i].breaking_tension, AGENTS[i]) for i in cables]
        return _TermsLearner(self.weights, np.array([b[0] for b in bands]), np.array([b[1] for b in bands]))


class _TermsLearner(Learner):
    def __init__(self, weights: RewardTermWeights, low: np.ndarray, high: np.ndarray):
        self.weights, self.low, self.high = weights, low, high
        self.previous: Optional[np.ndarray] = None

    def reset(self, info):
        self.previous = None

    def step(self, step):
        info = step.info
        values = {"position_error": float(info["load_position_error"]),
                  "attitude_error": float(info["load_attitude_error"]),
                  "effort": effort(step.actions),
                  "action_rate": action_rate(step.actions, self.previous),
                  "tension_band": tension_band(step.tensions, self.low, self.high),
                  "storage": float(info["storage"])}
        self.previous = step.actions
        return Contribution(weighted_components(values, self.weights), values)


def weighted_components(values: Mapping[str, float], weights: RewardTermWeights) -> Dict[str, float]:
    """The signed components ``-w * term``, keyed by weight name."""
    return {weight: -getattr(weights, weight) * values[term] for weight, term in TERMS}


class PotentialShapingRule(RewardRule):
    """:func:`potential_shaping`: adds ``F = gamma Phi(s') - Phi(s)``, ``Phi = -scale V``."""

    def __init__(self, gamma: float, scale: float):
        gamma = _finite("potential_shaping.gamma", gamma)
        if not 0.0 < gamma <= 1.0:
            raise ConfigError(f"potential_shaping.gamma={gamma} must be in (0, 1] (the learner's discount)")
        self.gamma = gamma
        self.scale = _non_negative("potential_shaping.scale", scale)

    def potential(self, info: Mapping[str, Any]) -> float:
        """``Phi(s) = -scale V(s)`` [J * scale]."""
        return -self.scale * float(info["storage"])

    def learner(self, cables):
        return _ShapingLearner(self)


class _ShapingLearner(Learner):
    def __init__(self, rule: PotentialShapingRule):
        self.rule = rule
        self.phi = 0.0

    def reset(self, info):
        self.phi = self.rule.potential(info)

    def step(self, step):
        phi_next = 0.0 if step.terminated else self.rule.potential(step.info)
        shaping = self.rule.gamma * phi_next - self.phi
        self.phi = phi_next
        return Contribution({"shaping": shaping})


class SuccessBonusRule(RewardRule):
    """:func:`success_bonus`: adds ``bonus`` on steps with ``info["is_success"]``."""

    def __init__(self, bonus: float, once: bool):
        self.bonus = _non_negative("success_bonus.bonus", bonus)
        if not isinstance(once, bool):
            raise ConfigError(f"success_bonus.once={once!r} must be True or False")
        self.once = once

    def learner(self, cables):
        return _BonusLearner(self)


class _BonusLearner(Learner):
    def __init__(self, rule: SuccessBonusRule):
        self.rule = rule
        self.paid = False

    def reset(self, info):
        self.paid = False

    def step(self, step):
        earned = bool(step.info["is_success"]) and not (self.rule.once and self.paid)
        self.paid = self.paid or earned
        return Contribution({"success_bonus": self.rule.bonus if earned else 0.0})


def failed(step: StepData) -> bool:
    """The step ended the episode with a failure (terminated, with a termination reason)."""
    return step.terminated and step.info.get("termination_reason") is not None


class _FailureRule(RewardRule, Learner):
    """A stateless rule paying one value on a failing step and another on every other step
    (it is its own learner)."""

    component = ""
    on_failure = 0.0
    otherwise = 0.0

    def learner(self, cables):
        return self

    def step(self, step):
        return Contribution({self.component: self.on_failure if failed(step) else self.otherwise})


class AliveBonusRule(_FailureRule):
    """:func:`alive_bonus`: adds ``bonus`` on every step that does not end in a failure."""

    component = "alive_bonus"

    def __init__(self, bonus: float):
        self.bonus = self.otherwise = _non_negative("alive_bonus.bonus", bonus)


class TerminationPenaltyRule(_FailureRule):
    """:func:`termination_penalty`: adds ``-penalty`` on a failure's terminating step."""

    component = "termination_penalty"

    def __init__(self, penalty: float):
        self.penalty = _non_negative("termination_penalty.penalty", penalty)
        self.on_failure = -self.penalty


# ---------------------------------------------------------------------------------------- combining
def incoming_components(reward: float, info: Mapping[str, Any]) -> Dict[str, float]:
    """The components of the incoming reward: the info's, or ``{"env": reward}``.

    If they do not sum to `reward` (a wrapper unaware of components changed it), the
    difference is added as ``"other"``.
    """
    components = info.get("reward_components")
    if components is None:
        return {"env": float(reward)}
    components = dict(components)
    residual = float(reward) - sum(components.values())
    if residual != 0.0:
        components["other"] = components.get("other", 0.0) + residual
    return components


def apply_contribution(reward: float, info: Mapping[str, Any], contribution: Contribution,
                       replaces: bool) -> Tuple[float, Dict[str, Any]]:
    """The new reward and a new info holding ``reward_components`` (and ``reward_term_values``)."""
    components = {} if replaces else incoming_components(reward, info)
    for name, value in contribution.components.items():
        components[name] = components.get(name, 0.0) + value
    info = dict(info)
    info["reward_components"] = components
    if contribution.term_values is not None:
        info["reward_term_values"] = dict(contribution.term_values)
    return float(sum(components.values())), info


def _mean(dicts: Sequence[Mapping[str, float]]) -> Dict[str, float]:
    return {key: sum(d[key] for d in dicts) / len(dicts) for key in dicts[0]}


def team_mean(contributions: Sequence[Contribution]) -> Contribution:
    """The mean over learners of each component and term value."""
    terms = [c.term_values for c in contributions]
    return Contribution(_mean([c.components for c in contributions]),
                        None if any(t is None for t in terms) else _mean(terms))


def _reset_info(info: Mapping[str, Any]) -> Dict[str, Any]:
    return {**info, "reward_components": {}}


# ---------------------------------------------------------------------------------------- wrappers
def _config_of(env: Any) -> EnvConfig:
    config = getattr(env.unwrapped, "config", None)
    if not isinstance(config, EnvConfig):
        raise ValueError(f"{type(env.unwrapped).__name__} has no EnvConfig 'config': reward wrappers need a "
                         "cable_comanip_env env (cable_comanip_env.parallel_env or a Gymnasium view of it)")
    return config


def _cable_index(agent: Any) -> int:
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}; reward wrappers expect agents among {list(AGENTS)}")
    return AGENTS.index(agent)


class RewardParallelWrapper(BaseParallelWrapper):
    """Applies a :class:`RewardRule` to a PettingZoo parallel env, each agent a learner.

    Everything else (spaces, ``agents``, ``state()``, ``observation_layout``, ``config``, ...)
    is forwarded to the wrapped env.
    """

    def __init__(self, env: pettingzoo.ParallelEnv, rule: RewardRule):
        super().__init__(env)
        _config_of(env)
        self.rule = rule
        self._learners = {agent: rule.learner((_cable_index(agent),)) for agent in env.possible_agents}

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        infos = dict(infos)
        for agent in self._learners:
            if agent in infos:
                self._learners[agent].reset(infos[agent])
                infos[agent] = _reset_info(infos[agent])
        return observations, infos

    def step(self, actions):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        uses_actions = self.rule.uses_actions
        contributions = {
            agent: self._learners[agent].step(StepData(
                infos[agent], clip_actions(actions[agent], 1) if uses_actions else None,
                np.array([infos[agent]["cable_tension"]], dtype=float) if uses_actions else None,
                bool(terminations[agent]), bool(truncations[agent])))
            for agent in rewards}
        if self.rule.team and contributions:
            shared = team_mean(list(contributions.values()))
            contributions = dict.fromkeys(contributions, shared)
        rewards, infos = dict(rewards), dict(infos)
        for agent, contribution in contributions.items():
            rewards[agent], infos[agent] = apply_contribution(rewards[agent], infos[agent], contribution,
                                                              self.rule.replaces)
        return observations, rewards, terminations, truncations, infos

    def __str__(self) -> str:
        return f"{type(self.rule).__name__}<{self.env}>"


class RewardGymWrapper(gymnasium.Wrapper):
    """Applies a :class:`RewardRule` to a Gymnasium view: one learner owning
    ``env.unwrapped.controlled_agents`` (``mode`` is ignored)."""

    def __init__(self, env: gymnasium.Env, rule: RewardRule):
        super().__init__(env)
        _config_of(env)
        controlled = getattr(env.unwrapped, "controlled_agents", None)
        if not controlled:
            raise ValueError(f"{type(env.unwrapped).__name__} has no 'controlled_agents': reward wrappers need a "
                             "Gymnasium view of cable_comanip_env")
        self.controlled_agents = tuple(controlled)
        self.rule = rule
        self._learner = rule.learner(tuple(_cable_index(a) for a in self.controlled_agents))

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        observation, info = self.env.reset(seed=seed, options=options)
        self._learner.reset(info)
        return observation, _reset_info(info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        robots = len(self.controlled_agents)
        uses_actions = self.rule.uses_actions
        contribution = self._learner.step(StepData(
            info, clip_actions(action, robots) if uses_actions else None,
            np.asarray(info["cable_tensions"], dtype=float).reshape(robots) if uses_actions else None,
            bool(terminated), bool(truncated)))
        reward, info = apply_contribution(reward, info, contribution, self.rule.replaces)
        return observation, reward, terminated, truncated, info


def wrap(env: Any, rule: RewardRule) -> Union[RewardParallelWrapper, RewardGymWrapper]:
    """Wrap a parallel env or a Gymnasium view with a rule (the right wrapper type for each)."""
    if isinstance(env, pettingzoo.ParallelEnv):
        return RewardParallelWrapper(env, rule)
    if isinstance(env, gymnasium.Env):
        return RewardGymWrapper(env, rule)
    raise _not_an_env(env)


def _not_an_env(env: Any) -> TypeError:
    hint = " (an AEC env: use cable_comanip_env.parallel_env() instead)" if isinstance(env, pettingzoo.AECEnv) else ""
    return TypeError(f"reward wrappers wrap a pettingzoo.ParallelEnv or a gymnasium.Env, got "
                     f"{type(env).__name__}{hint}")


def _check_kind(env: Any) -> EnvConfig:
    """The env's config; raises TypeError/ValueError if `env` is neither kind of cable_comanip_env env."""
    if not isinstance(env, (pettingzoo.ParallelEnv, gymnasium.Env)):
        raise _not_an_env(env)
    return _config_of(env)


# ---------------------------------------------------------------------------------------- public API
def weighted_terms(env: Any, weights: Union[None, Mapping[str, Any], RewardTermWeights] = None,
                   **keyword_weights: Any):
    """Replace the reward with ``-sum(w * term)`` over the terms of the module docstring.

    Args:
        env: a parallel env or a Gymnasium view.
        weights: a mapping (e.g. a YAML ``reward:`` section) or :class:`RewardTermWeights`.
        **keyword_weights: ``position``, ``attitude``, ``effort``, ``action_rate``,
            ``tension_band``, ``storage``, ``mode``, ``tension_band_limits``; they win over `weights`.

    Raises:
        TypeError: `env` is neither kind. ConfigError: unknown key, invalid value.
    """
    config = _check_kind(env)
    return wrap(env, WeightedTermsRule(config, RewardTermWeights.resolve(config, weights, **keyword_weights)))


def potential_shaping(env: Any, gamma: float, scale: float = 1.0):
    """Add ``F = gamma Phi(s') - Phi(s)``, ``Phi(s) = -scale * V(s)`` [V in J].

    Args:
        gamma: in (0, 1]; MUST equal the learner's discount factor, or the shaping changes the
            optimal policy.
        scale: >= 0, multiplies V [1/J].

    ``Phi(s')`` is 0 on a terminated step, the real value on truncation.
    """
    _check_kind(env)
    return wrap(env, PotentialShapingRule(gamma, scale))


def success_bonus(env: Any, bonus: float = 1.0, once: bool = False):
    """Add ``bonus`` (>= 0) on EVERY step with ``info["is_success"]`` (``once=True``: the first only)."""
    _check_kind(env)
    return wrap(env, SuccessBonusRule(bonus, once))


def alive_bonus(env: Any, bonus: float = 1.0):
    """Add ``bonus`` (>= 0) on every step that does not terminate with a failure (Gymnasium
    MuJoCo's ``healthy_reward``): surviving then pays ``bonus / (1 - gamma)`` in discounted return,
    so no state is worth leaving by a failure while the per-step costs stay below ``bonus``."""
    _check_kind(env)
    return wrap(env, AliveBonusRule(bonus))


def termination_penalty(env: Any, penalty: float = 100.0):
    """Add ``-penalty`` (penalty >= 0) on the step that terminates with a failure, not on truncation."""
    _check_kind(env)
    return wrap(env, TerminationPenaltyRule(penalty))


__all__ = ["AliveBonusRule", "Contribution", "Learner", "PotentialShapingRule", "RewardGymWrapper",
           "RewardParallelWrapper", "RewardRule", "RewardTermWeights", "StepData", "SuccessBonusRule", "TERMS",
           "TerminationPenaltyRule", "WeightedTermsRule", "alive_bonus", "potential_shaping", "success_bonus",
           "termination_penalty", "weighted_terms", "wrap"]
