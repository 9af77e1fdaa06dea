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

These are the terms of the task's reward, computed by its kernel
(:func:`cable_comanip_env.task.kernels.learner_terms`, as the env's own reward), and the
weights are the scenario's :class:`~cable_comanip_env.core.reward_weights.RewardWeights`: they
default to the env's ``reward:`` section (``position``, ``attitude``, ``effort``, ``action_rate``,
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

:func:`precision_bonus` ``(env, bonus=1.0, position_scale=None, attitude_scale=None)`` ADDS
``bonus exp(-e_p / position_scale - e_R / attitude_scale)`` on every step: bounded in (0, bonus],
largest at the target and steepest near the scales, which default to the success tolerances (the
shape of OmniDrones' ``exp(-distance)`` rewards, in units of the tolerance): at one tolerance off,
1 cm closer is worth ``0.18 bonus`` more per step for the paper's 2 cm, while the alive bonus pays
the same for every pose.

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
  reward) and appends its own: ``"shaping"``, ``"alive_bonus"``, ``"precision_bonus"``, ``"success_bonus"``,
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

The rules themselves (parameters, validation, per-step arithmetic) are those of
:mod:`cable_comanip_env.envs.reward_rules`, the one implementation, which the batched env's
:mod:`~cable_comanip_env.envs.batched_rewards` calls on its copies too; the two wrapper classes
here only translate each API's infos into the rules' one-copy :class:`StepArrays` and write the
contributions back into the infos.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
import pettingzoo
from pettingzoo.utils import BaseParallelWrapper

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardWeights
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.client_options import require_readable_infos
from cable_comanip_env.envs.reward_rules import (
    ENV_COMPONENT, AliveBonusRule, Arrays, Contribution, PotentialShapingRule, RewardRule, StepArrays,
    PrecisionBonusRule, SuccessBonusRule, TerminationPenaltyRule, WeightedTermsRule, add_contribution, cable_indices,
    resolve_weights)
from cable_comanip_env.task.kernels import clip_finite_commands

#: The one copy of a wrapper's step: it always advances.
_ONE_COPY = np.ones(1, bool)


# ---------------------------------------------------------------------------------------- one copy
def one_copy_step(infos: Sequence[Mapping[str, Any]], terminated: Sequence[Any], reads: Sequence[str],
                  actions: Optional[Sequence[Any]] = None, tensions: Optional[Sequence[Any]] = None) -> StepArrays:
    """The rules' :class:`StepArrays` of one copy from each payee's readable info and flag.

    Args:
        infos, terminated: per payee, its info (the state after the step) and ``terminated``.
        reads: the fields to pack (a rule's :attr:`~RewardRule.reads`); the others are None.
        actions: per payee, its action (k robots, 3 each, any shape of 3k numbers), clipped here
            to [-1, 1] as the env clips it (needed if `reads` has ``actions``). tensions: per
            payee, its k cable tensions [N] (if `reads` has ``tensions``).
    """
    return StepArrays(**{field: _pack(field, infos, terminated, actions, tensions) for field in reads})


#: StepArrays' float fields read from an info key of the same meaning.
_INFO_KEYS = {"position_error": "load_position_error", "attitude_error": "load_attitude_error", "storage": "storage"}


def _pack(field: str, infos: Sequence[Mapping[str, Any]], terminated: Sequence[Any],
          actions: Optional[Sequence[Any]], tensions: Optional[Sequence[Any]]) -> np.ndarray:
    """One :class:`StepArrays` field of one copy (see :func:`one_copy_step`)."""
    if field in _INFO_KEYS:
        return np.array([[info[_INFO_KEYS[field]] for info in infos]], dtype=np.float64)
    if field == "is_success":
        return np.array([[bool(info["is_success"]) for info in infos]])
    if field == "terminated":
        return np.array([[bool(done) for done in terminated]])
    if field == "failed":
        return np.array([[bool(done) and info.get("termination_reason") is not None
                          for done, info in zip(terminated, infos)]])
    if field == "actions":
        assert actions is not None
        clipped = np.array(actions, dtype=np.float64).reshape(1, len(actions), -1, 3)  # a new array
        clip_finite_commands(clipped)  # the env's own clip (it refused non-finite actions already)
        return clipped
    if field == "tensions":
        assert tensions is not None
        return np.array([np.asarray(t, dtype=np.float64).reshape(-1) for t in tensions])[None]
    raise ValueError(f"no step array named {quote(field)}")


def incoming_components(reward: float, info: Mapping[str, Any]) -> Dict[str, float]:
    """The components of the incoming reward: the info's, or ``{"env": reward}``.

    If they do not sum to `reward` (a wrapper unaware of components changed it), the
    difference is added as ``"other"``.
    """
    components = info.get("reward_components")
    if components is None:
        return {ENV_COMPONENT: float(reward)}
    components = dict(components)
    residual = float(reward) - sum(components.values())
    if residual != 0.0:
        components["other"] = components.get("other", 0.0) + residual
    return components


def apply_contribution(reward: float, info: Mapping[str, Any], contribution: Contribution, payee: int,
                       rule: RewardRule) -> Tuple[float, Dict[str, Any]]:
    """The new reward of one payee of a one-copy step and a new info holding its ``reward_components``
    (and ``reward_term_values``)."""
    return apply_contributions(reward, info, ((contribution, rule),), payee)


def apply_contributions(reward: float, info: Mapping[str, Any],
                        contributions: Sequence[Tuple[Contribution, RewardRule]],
                        payee: int) -> Tuple[float, Dict[str, Any]]:
    """:func:`apply_contribution` of several rules in order, building the info once: the same
    components, term values and reward as applying them one after the other (each reward is the
    sum of its components, so the next rule finds no unexplained remainder)."""
    components = incoming_components(reward, info)
    term_values = None
    for contribution, rule in contributions:
        contributed, terms = contribution.of(payee, copy=0)
        components = add_contribution(components, contributed, rule.replaces)
        if terms is not None:
            term_values = terms
    info = dict(info)
    info["reward_components"] = components
    if term_values is not None:
        info["reward_term_values"] = term_values
    return float(sum(components.values())), info


def _reset_info(info: Mapping[str, Any]) -> Dict[str, Any]:
    return {**info, "reward_components": {}}


# ---------------------------------------------------------------------------------------- wrappers
def _config_of(env: Any) -> EnvConfig:
    config = getattr(env.unwrapped, "config", None)
    if not isinstance(config, EnvConfig):
        raise ValueError(f"{type(env.unwrapped).__name__} has no EnvConfig 'config': reward wrappers need a "
                         "cable_comanip_env env (cable_comanip_env.parallel_env or a Gymnasium view of it)")
    return config


def _rule_tuple(rule: Union[RewardRule, Sequence[RewardRule]]) -> Tuple[RewardRule, ...]:
    """One rule or a non-empty sequence of rules as a tuple, or TypeError."""
    rules = (rule,) if isinstance(rule, RewardRule) else tuple(rule)
    if not rules or not all(isinstance(r, RewardRule) for r in rules):
        raise TypeError(f"a reward wrapper takes a RewardRule or a non-empty sequence of them, got {quote(rule)}")
    return rules


def _reads(rules: Sequence[RewardRule]) -> Tuple[str, ...]:
    """The step arrays any of `rules` reads, each once, in first-read order."""
    return tuple(dict.fromkeys(field for rule in rules for field in rule.reads))


def _nested_name(rules: Sequence[RewardRule], inner: Any) -> str:
    """``Last<...<First<env>>...>``: the rules as the chain of one-rule wrappers prints them."""
    text = str(inner)
    for rule in rules:
        text = f"{type(rule).__name__}<{text}>"
    return text


class RewardParallelWrapper(BaseParallelWrapper):
    """Applies a :class:`RewardRule`, or several in order, to a PettingZoo parallel env: one copy,
    each agent a payee owning its robot and cable. Every agent is paid at every step (the env ends
    the agents' episodes together); a step returning rewards for other agents raises ``ValueError``.

    Several rules in one wrapper give exactly the rewards and infos of a chain of one-rule
    wrappers in the same order (a test), with one conversion of the step into arrays instead of
    one per rule (the training envs stack five).

    Everything else (spaces, ``agents``, ``state()``, ``observation_layout``, ``config``, ...)
    is forwarded to the wrapped env.
    """

    def __init__(self, env: pettingzoo.ParallelEnv, rule: Union[RewardRule, Sequence[RewardRule]]):
        super().__init__(env)
        config = _config_of(env)
        self.rules = _rule_tuple(rule)
        #: The rule of a one-rule wrapper (None when it stacks several: see :attr:`rules`).
        self.rule: Optional[RewardRule] = self.rules[0] if len(self.rules) == 1 else None
        self._reads = _reads(self.rules)
        self._payees: Tuple[str, ...] = tuple(env.possible_agents)
        cables = [cable_indices(config, (agent,)) for agent in self._payees]
        self._memories: Tuple[Arrays, ...] = tuple(r.memory(1, cables) for r in self.rules)

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        storage = np.array([[infos[a]["storage"] for a in self._payees]], dtype=np.float64)
        for rule, memory in zip(self.rules, self._memories):
            rule.start(memory, _ONE_COPY, storage)
        return observations, {agent: _reset_info(info) for agent, info in infos.items()}

    def step(self, actions):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        payees, reads = self._payees, self._reads
        if set(rewards) != set(payees):
            raise ValueError(f"reward wrappers pay every agent at every step; the env returned rewards for "
                             f"{sorted(rewards)}, not {list(payees)}")
        data = one_copy_step([infos[a] for a in payees], [terminations[a] for a in payees], reads,
                             [actions[a] for a in payees] if "actions" in reads else None,
                             [infos[a]["cable_tension"] for a in payees] if "tensions" in reads else None)
        contributions = [(rule.step(memory, data, _ONE_COPY), rule) for rule, memory in zip(self.rules, self._memories)]
        rewards, infos = dict(rewards), dict(infos)
        for p, agent in enumerate(payees):
            rewards[agent], infos[agent] = apply_contributions(rewards[agent], infos[agent], contributions, p)
        return observations, rewards, terminations, truncations, infos

    def __str__(self) -> str:
        return _nested_name(self.rules, self.env)


class RewardGymWrapper(gymnasium.Wrapper):
    """Applies a :class:`RewardRule`, or several in order (as :class:`RewardParallelWrapper`), to a
    Gymnasium view: one copy, one payee owning ``env.unwrapped.controlled_agents`` (``mode`` is
    ignored: a single payee is its own team)."""

    def __init__(self, env: gymnasium.Env, rule: Union[RewardRule, Sequence[RewardRule]]):
        super().__init__(env)
        config = _config_of(env)
        controlled = getattr(env.unwrapped, "controlled_agents", None)
        if not controlled:
            raise ValueError(f"{type(env.unwrapped).__name__} has no 'controlled_agents': reward wrappers need a "
                             "Gymnasium view of cable_comanip_env")
        self.controlled_agents = tuple(controlled)
        self.rules = _rule_tuple(rule)
        #: The rule of a one-rule wrapper (None when it stacks several: see :attr:`rules`).
        self.rule: Optional[RewardRule] = self.rules[0] if len(self.rules) == 1 else None
        self._reads = _reads(self.rules)
        cables = [cable_indices(config, self.controlled_agents)]
        self._memories: Tuple[Arrays, ...] = tuple(r.memory(1, cables) for r in self.rules)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        observation, info = self.env.reset(seed=seed, options=options)
        storage = np.array([[info["storage"]]], dtype=np.float64)
        for rule, memory in zip(self.rules, self._memories):
            rule.start(memory, _ONE_COPY, storage)
        return observation, _reset_info(info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        reads = self._reads
        data = one_copy_step([info], [terminated], reads, [action] if "actions" in reads else None,
                             [info["cable_tensions"]] if "tensions" in reads else None)
        contributions = [(rule.step(memory, data, _ONE_COPY), rule) for rule, memory in zip(self.rules, self._memories)]
        new_reward, info = apply_contributions(float(reward), info, contributions, 0)
        return observation, new_reward, terminated, truncated, info


def wrap(env: Any, rule: Union[RewardRule, Sequence[RewardRule]]) -> Union[RewardParallelWrapper, RewardGymWrapper]:
    """Wrap a parallel env or a Gymnasium view with a rule, or several applied in order in one
    wrapper (the right wrapper type for each)."""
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
REWARD_KEYS: Tuple[str, ...] = ("weighted_terms", "potential_shaping", "alive_bonus", "precision_bonus",
                                "success_bonus", "termination_penalty")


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


def precision_bonus(env: Any, bonus: float = 1.0, position_scale: Optional[float] = None,
                    attitude_scale: Optional[float] = None):
    """Add ``bonus exp(-e_p / position_scale - e_R / attitude_scale)`` (bonus >= 0, scales > 0
    [m], [rad]) on every step: a bounded positive reward, largest at the target pose. The scales
    default to the env's success tolerances (``task.success_position_tolerance``,
    ``task.success_attitude_tolerance``)."""
    return wrap(env, PrecisionBonusRule.for_config(_check_kind(env), bonus, position_scale, attitude_scale))


def termination_penalty(env: Any, penalty: float = 100.0):
    """Add ``-penalty`` (penalty >= 0) on the step that terminates with a failure, not on truncation."""
    _check_kind(env)
    return wrap(env, TerminationPenaltyRule(penalty))


__all__ = ["AliveBonusRule", "Contribution", "PotentialShapingRule", "REWARD_KEYS", "RewardGymWrapper",
           "RewardParallelWrapper", "RewardRule", "StepArrays", "SuccessBonusRule", "TerminationPenaltyRule",
           "WeightedTermsRule", "alive_bonus", "potential_shaping", "precision_bonus", "PrecisionBonusRule",
           "resolve_weights", "success_bonus",
           "termination_penalty", "weighted_terms", "wrap"]
