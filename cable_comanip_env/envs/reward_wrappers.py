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

These are the terms of the task's reward, computed by the functions of
:mod:`cable_comanip_env.task.rewards`, and the weights are the scenario's
:class:`~cable_comanip_env.core.reward_weights.RewardWeights`: they default to
the env's ``reward:`` section (``position``, ``attitude``, ``effort``, ``action_rate``,
``tension_band``, ``storage``, ``mode``, ``tension_band_limits``), so ``weighted_terms(env)``
re-weighs the env's own reward and, with no weights given, reproduces it exactly on the
parallel env and the centralized view.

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
  the mean over agents of the per-agent term values, and their weighted components, hence the
  same reward (the env's team reward); with ``mode="individual"`` each agent pays its own
  effort, action rate and tension band.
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

from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
import pettingzoo
from pettingzoo.utils import BaseParallelWrapper

from cable_comanip_env.envs.client_options import require_readable_infos
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardMode, RewardWeights
from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative, quote
from cable_comanip_env.task.rewards import Actions, Band, cable_bands, learner_terms, weighted_components


# ---------------------------------------------------------------------------------------- weights
def resolve_weights(config: EnvConfig, weights: Union[None, Mapping[str, Any], RewardWeights] = None,
                    **keyword_weights: Any) -> RewardWeights:
    """The weights of :func:`weighted_terms`: ``config.reward``, then `weights`, then keywords.

    Args:
        config: the env's config; its ``reward`` section gives the defaults.
        weights: a mapping (e.g. a YAML ``reward:`` section) of :class:`RewardWeights` fields,
            or a :class:`RewardWeights` (which then replaces the config's).
        **keyword_weights: field values; they win over `weights`.

    Raises:
        ConfigError: an unknown key (with a close-match hint) or an invalid value.
    """
    base = config.reward
    if isinstance(weights, RewardWeights):
        base, weights = weights, {}
    elif weights is None:
        weights = {}
    elif not isinstance(weights, Mapping):
        raise ConfigError(f"weights must be a mapping or RewardWeights, got {type(weights).__name__}")
    return base.replace(**{**weights, **keyword_weights})


def clip_actions(action: Any, robots: int) -> List[List[float]]:
    """An action as ``robots`` lists of 3 floats, clipped to [-1, 1] as the env does."""
    return np.clip(np.asarray(action, dtype=np.float64).reshape(robots, 3), -1.0, 1.0).tolist()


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
    actions: Optional[Actions]
    tensions: Optional[Sequence[float]]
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

    def team_contribution(self, contributions: Sequence["Contribution"]) -> "Contribution":
        """What every agent of a team gets (``team`` rules only): by default the mean of each
        component and term value over the agents' contributions."""
        return team_mean(contributions)


class Learner:
    """Per-learner state of a rule."""

    def reset(self, info: Mapping[str, Any]) -> None:
        """Start an episode from its reset info."""

    def step(self, step: StepData) -> Contribution:
        raise NotImplementedError


class WeightedTermsRule(RewardRule):
    """:func:`weighted_terms`: the reward is ``-sum(w * term)`` over the terms of the task's reward."""

    replaces = True
    uses_actions = True

    def __init__(self, config: EnvConfig, weights: RewardWeights):
        self.config = config
        self.weights = weights
        self.team = weights.mode is RewardMode.TEAM
        # Fails at construction, not at the first step, if the band does not fit a cable.
        self.bands: List[Band] = cable_bands(config, weights)

    def learner(self, cables: Tuple[int, ...]) -> "Learner":
        return _TermsLearner(self.weights, [self.bands[i] for i in cables])

    def team_contribution(self, contributions: Sequence[Contribution]) -> Contribution:
        """The team's: the mean over agents of each term, weighted (as the env's team reward)."""
        terms = _mean([c.term_values for c in contributions if c.term_values is not None])
        return Contribution(weighted_components(terms, self.weights), terms)


class _TermsLearner(Learner):
    def __init__(self, weights: RewardWeights, bands: List[Band]):
        self.weights, self.bands = weights, bands
        self.previous: Optional[Actions] = None

    def reset(self, info):
        self.previous = None

    def step(self, step):
        info, actions = step.info, step.actions
        terms = learner_terms(float(info["load_position_error"]), float(info["load_attitude_error"]), actions,
                              self.previous, step.tensions, self.bands, float(info["storage"]))
        self.previous = actions  # a new list every step (clip_actions), so no copy is needed
        return Contribution(weighted_components(terms, self.weights), terms)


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
    terms = [c.term_values for c in contributions if c.term_values is not None]
    return Contribution(_mean([c.components for c in contributions]),
                        _mean(terms) if len(terms) == len(contributions) else None)


def _reset_info(info: Mapping[str, Any]) -> Dict[str, Any]:
    return {**info, "reward_components": {}}


# ---------------------------------------------------------------------------------------- wrappers
def _config_of(env: Any) -> EnvConfig:
    config = getattr(env.unwrapped, "config", None)
    if not isinstance(config, EnvConfig):
        raise ValueError(f"{type(env.unwrapped).__name__} has no EnvConfig 'config': reward wrappers need a "
                         "cable_comanip_env env (cable_comanip_env.parallel_env or a Gymnasium view of it)")
    return config


def _cable_index(agent: Any, config: EnvConfig) -> int:
    """The index of the agent's robot and cable in the config (agent order)."""
    if agent not in config.agents:
        raise ValueError(f"unknown agent {quote(agent)}; reward wrappers expect agents among {list(config.agents)}")
    return config.agents.index(agent)


class RewardParallelWrapper(BaseParallelWrapper):
    """Applies a :class:`RewardRule` to a PettingZoo parallel env, each agent a learner.

    Everything else (spaces, ``agents``, ``state()``, ``observation_layout``, ``config``, ...)
    is forwarded to the wrapped env.
    """

    def __init__(self, env: pettingzoo.ParallelEnv, rule: RewardRule):
        super().__init__(env)
        config = _config_of(env)
        self.rule = rule
        self._learners = {agent: rule.learner((_cable_index(agent, config),)) for agent in env.possible_agents}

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
                [float(infos[agent]["cable_tension"])] if uses_actions else None,
                bool(terminations[agent]), bool(truncations[agent])))
            for agent in rewards}
        if self.rule.team and contributions:
            shared = self.rule.team_contribution(list(contributions.values()))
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
        config = _config_of(env)
        controlled = getattr(env.unwrapped, "controlled_agents", None)
        if not controlled:
            raise ValueError(f"{type(env.unwrapped).__name__} has no 'controlled_agents': reward wrappers need a "
                             "Gymnasium view of cable_comanip_env")
        self.controlled_agents = tuple(controlled)
        self.rule = rule
        self._learner = rule.learner(tuple(_cable_index(a, config) for a in self.controlled_agents))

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
            _tensions(info["cable_tensions"], robots) if uses_actions else None,
            bool(terminated), bool(truncated)))
        new_reward, info = apply_contribution(float(reward), info, contribution, self.rule.replaces)
        return observation, new_reward, terminated, truncated, info


def _tensions(value: Any, robots: int) -> List[float]:
    """A view's ``info["cable_tensions"]`` as `robots` floats [N]."""
    return np.asarray(value, dtype=np.float64).reshape(robots).tolist()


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
    require_readable_infos(env, "a reward wrapper")
    return _config_of(env)


# ---------------------------------------------------------------------------------------- public API
#: The wrapper functions a training ``reward:`` spec may name, in the order they are applied
#: (``learning.hyperparams`` reads specs with it; :mod:`~cable_comanip_env.envs.batched_rewards`
#: applies them to the batched env in the same order).
REWARD_KEYS: Tuple[str, ...] = ("weighted_terms", "potential_shaping", "alive_bonus", "success_bonus",
                                "termination_penalty")


def weighted_terms(env: Any, weights: Union[None, Mapping[str, Any], RewardWeights] = None,
                   **keyword_weights: Any):
    """Replace the reward with ``-sum(w * term)`` over the terms of the module docstring.

    Args:
        env: a parallel env or a Gymnasium view.
        weights: a mapping (e.g. a YAML ``reward:`` section) or a :class:`RewardWeights`; the
            env's ``reward`` section gives the defaults (see :func:`resolve_weights`).
        **keyword_weights: ``position``, ``attitude``, ``effort``, ``action_rate``,
            ``tension_band``, ``storage``, ``mode``, ``tension_band_limits``; they win over `weights`.

    Raises:
        TypeError: `env` is neither kind. ConfigError: unknown key, invalid value.
    """
    config = _check_kind(env)
    return wrap(env, WeightedTermsRule(config, resolve_weights(config, weights, **keyword_weights)))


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


__all__ = ["AliveBonusRule", "Contribution", "Learner", "PotentialShapingRule", "REWARD_KEYS", "RewardGymWrapper",
           "RewardParallelWrapper", "RewardRule", "StepData", "SuccessBonusRule",
           "TerminationPenaltyRule", "WeightedTermsRule", "alive_bonus", "potential_shaping", "success_bonus",
           "termination_penalty", "weighted_terms", "wrap"]
