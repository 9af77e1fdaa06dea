"""The reward wrappers of :mod:`cable_comanip_env.envs.reward_wrappers` on the batched env.

:func:`wrap_rewards` ``(env, reward, gamma)`` wraps a
:class:`~cable_comanip_env.envs.batched.BatchedCableEnv` with the rules of a training ``reward:``
spec, the same spec ``cable-comanip train`` reads (``configs/hyperparams/ppo.yaml``)::

    env = batched_env(8, "paper_regulation")
    env = wrap_rewards(env, {"weighted_terms": {"position": 5.0, "effort": 0.01},
                             "potential_shaping": {"scale": 1.0},
                             "alive_bonus": {"bonus": 10.0},
                             "termination_penalty": {"penalty": 100.0}}, gamma=0.995)

Copy ``i`` of the result pays the reward of
``learning.learner_envs.make_parallel_env(scenario, overrides, reward, gamma)`` (the parallel env
under the wrapper stack) reset with seed ``s + i`` and then reset without a seed after each
episode: the rules are the wrappers' own (:class:`~.reward_wrappers.WeightedTermsRule`,
:class:`~.reward_wrappers.PotentialShapingRule`, ...; their validation, defaults and constants),
applied in the order of :data:`REWARD_KEYS`, each agent a learner, on (N,) arrays instead of
floats, with the same operations in the same order (so the rewards differ from the single env's
only as far as the batched env's infos do; a test checks every copy's reward, components and
term values against the single env to 1e-9).

Spec
----
``{rule: {argument: value}}`` with the rules of :data:`REWARD_KEYS` and the keyword arguments of
the wrapper function of the same name (``weighted_terms``: the :class:`RewardWeights` fields or
``weights``; ``potential_shaping``: ``scale``, its ``gamma`` is the ``gamma`` argument, the
learner's discount; ``alive_bonus``: ``bonus``; ``success_bonus``: ``bonus``, ``once``;
``termination_penalty``: ``penalty``), with the wrappers' defaults. An unknown rule or argument,
or a bad value, raises :class:`~cable_comanip_env.core.validation.ConfigError` (a ``ValueError``)
naming it; nothing is built then and the env is untouched.

Per-copy state and autoreset
----------------------------
Each rule keeps its state per copy and agent: the previous clipped action (``action_rate``),
the potential Phi(s) (``potential_shaping``), whether the success bonus was paid (``once``).
On the step where copy ``i`` ends (Gymnasium ``SAME_STEP`` autoreset: ``infos[agent]["_final_info"]``
is True in row ``i``) the rules read row ``i`` of ``infos[agent]["final_info"]`` (the old
episode's last infos, e.g. its ``storage`` for the shaping term and its ``termination_code``
for a failure), then start the new episode of row ``i`` from the step's own infos (the reset
infos): Phi from the new episode's first ``storage``, no previous action, bonus not paid.

Infos written (numeric, one (N,) float64 array per key, new dicts: the inner env's are untouched)
------------------------------------------------------------------------------------------------
* ``reward_component_<name>``: the signed contribution of component ``<name>`` to the returned
  reward, the names of the wrappers' ``info["reward_components"]`` (``position``, ``attitude``,
  ``effort``, ``action_rate``, ``tension_band``, ``storage`` from ``weighted_terms``; ``env``,
  the inner env's reward, when ``weighted_terms`` is not in the spec; ``shaping``,
  ``alive_bonus``, ``success_bonus``, ``termination_penalty``). Row ``i`` always explains row
  ``i`` of the returned rewards (also on the step where copy ``i`` ended, whose other info rows
  are the new episode's): ``rewards[agent]`` is exactly the sum of the components, in the order
  of :attr:`BatchedRewardEnv.component_names`.
* ``reward_term_value_<term>`` (``weighted_terms`` only): the unweighted terms
  (``position_error``, ``attitude_error``, ``effort``, ``action_rate``, ``tension_band``,
  ``storage``), the wrappers' ``info["reward_term_values"]`` (team mode: the agents' mean).
* The same keys in ``final_info`` (rows of the copies that ended; zeros elsewhere), so that the
  final infos of an episode are its last step's infos, as in the single env.
* At :meth:`BatchedRewardEnv.reset`: every key, all zeros (no reward is paid at reset; the keys
  stay fixed for clients that stack infos).

Everything else (``num_envs``, ``possible_agents``, ``agents``, ``observation_space()``,
``action_space()``, ``observation_layout()``, ``model``, ``frame_skip``, ``dt``,
``max_episode_steps``, ``state()``, ``config``, ``backend``, ``metadata``, ...) is the wrapped
env's, forwarded; observations, terminations and truncations are passed through unchanged.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Tuple

import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.validation import ConfigError, quote
from cable_comanip_env.envs import reward_wrappers
from cable_comanip_env.envs.batched import FINAL_INFO, BatchedCableEnv
from cable_comanip_env.envs.reward_wrappers import (
    REWARD_KEYS, AliveBonusRule, Contribution, PotentialShapingRule, RewardRule, SuccessBonusRule,
    TerminationPenaltyRule, WeightedTermsRule, resolve_weights)
from cable_comanip_env.task.kernels import learner_terms as learner_terms_kernel
from cable_comanip_env.task.rewards import TERM_NAMES, TERMS, Band, weighted_components

#: Prefixes of the info keys written by the wrapper.
COMPONENT_PREFIX, TERM_VALUE_PREFIX = "reward_component_", "reward_term_value_"
#: The component of the inner env's reward when no rule replaces it (the wrappers' name).
ENV_COMPONENT = "env"
#: The info keys the rules read.
_READ_KEYS = ("load_position_error", "load_attitude_error", "storage", "cable_tension", "is_success",
              "termination_code")

#: Name -> (N,) array. Typed Any: the wrappers' Contribution and task.rewards' functions are
#: typed for floats and compute the same on arrays.
Arrays = Dict[str, Any]


# ---------------------------------------------------------------------------------------- spec
def _weighted_terms(config: EnvConfig, arguments: Mapping[str, Any]) -> RewardRule:
    return WeightedTermsRule(config, resolve_weights(config, arguments["weights"], **arguments["keyword_weights"]))


#: Rule name -> builder of the wrappers' rule from the bound arguments of the wrapper function.
_BUILDERS: Dict[str, Callable[[EnvConfig, Mapping[str, Any]], RewardRule]] = {
    "weighted_terms": _weighted_terms,
    "potential_shaping": lambda config, a: PotentialShapingRule(a["gamma"], a["scale"]),
    "alive_bonus": lambda config, a: AliveBonusRule(a["bonus"]),
    "success_bonus": lambda config, a: SuccessBonusRule(a["bonus"], a["once"]),
    "termination_penalty": lambda config, a: TerminationPenaltyRule(a["penalty"]),
}


def parse_spec(config: EnvConfig, reward: Optional[Mapping[str, Any]], gamma: float) -> List[Tuple[str, RewardRule]]:
    """The wrappers' rules of a ``reward:`` spec, in :data:`REWARD_KEYS` order.

    The arguments are bound to the signature of the wrapper function of the same name
    (:func:`~.reward_wrappers.alive_bonus`, ...), so the defaults are the wrappers'; the rule
    classes validate the values.

    Args:
        config: the env's config (the defaults of ``weighted_terms`` and the cables' bands).
        reward: ``{rule: {argument: value}}``, or None for no rule.
        gamma: the learner's discount, ``potential_shaping``'s ``gamma`` (in (0, 1]).

    Raises:
        ConfigError: not a mapping, an unknown rule or argument (with a close-match hint), a
            ``gamma`` inside ``potential_shaping``, a bad value.
    """
    if reward is None:
        return []
    if not isinstance(reward, Mapping):
        raise ConfigError(f"reward must be a mapping of wrapper name -> arguments, got {type(reward).__name__}")
    for key in reward:
        if key not in REWARD_KEYS:
            hint = difflib.get_close_matches(str(key), REWARD_KEYS, n=1)
            raise ConfigError(f"unknown reward wrapper {quote(key)}" + (f"; did you mean {hint[0]!r}?" if hint else "")
                              + f" (known: {list(REWARD_KEYS)})")
    rules = []
    for name in REWARD_KEYS:
        if name not in reward:
            continue
        arguments = reward[name]
        if not isinstance(arguments, Mapping):
            raise ConfigError(f"reward.{name} must be a mapping of arguments, got {quote(arguments)}")
        if name == "potential_shaping":
            if "gamma" in arguments:
                raise ConfigError("reward.potential_shaping.gamma is the learner's gamma; pass gamma instead")
            arguments = {**arguments, "gamma": gamma}
        rules.append((name, _BUILDERS[name](config, _bind(name, arguments))))
    return rules


def _bind(name: str, arguments: Mapping[str, Any]) -> Dict[str, Any]:
    """`arguments` bound to the wrapper function `name` (its defaults applied), or ConfigError."""
    signature = inspect.signature(getattr(reward_wrappers, name))
    parameters = list(signature.parameters.values())[1:]  # after `env`
    named = [p.name for p in parameters if p.kind is not inspect.Parameter.VAR_KEYWORD]
    any_name = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    for key in arguments:
        if not isinstance(key, str) or not (key in named or any_name):
            hint = difflib.get_close_matches(str(key), named, n=1)
            raise ConfigError(f"unknown argument {quote(key)} of reward.{name}"
                              + (f"; did you mean {hint[0]!r}?" if hint else "") + f" (known: {named})")
    bound = signature.bind(None, **arguments)
    bound.apply_defaults()
    return dict(bound.arguments)


# ---------------------------------------------------------------------------------------- vectorised terms
def batch_learner_terms(position_error: np.ndarray, attitude_error: np.ndarray, actions: np.ndarray,
                        previous: np.ndarray, has_previous: np.ndarray, tensions: np.ndarray, band: Band,
                        storage: np.ndarray) -> Arrays:
    """:func:`~cable_comanip_env.task.rewards.learner_terms` of N one-robot learners (one agent of N copies).

    The same compiled function (``task.kernels.learner_terms``) as the single env's wrappers, so
    the terms are bit-equal to theirs on equal inputs.

    Args:
        position_error: e_p (N,) [m]. attitude_error: e_R (N,) [rad]. storage: V (N,) [J].
        actions: the clipped normalised actions (N, 3) [-]; previous: those of the step before
            (N, 3), used where `has_previous` (N,) is True (elsewhere ``action_rate`` is 0).
        tensions: the learner's cable tensions (N,) [N]; band: its ``(t_low, t_high)`` [N].

    Returns:
        The terms of :data:`~cable_comanip_env.task.rewards.TERM_NAMES`, (N,) arrays each.
    """
    low, high = band
    before = np.where(np.asarray(has_previous, dtype=bool)[:, None], previous, np.nan)
    values = learner_terms_kernel(np.ascontiguousarray(position_error, dtype=np.float64),
                                  np.ascontiguousarray(attitude_error, dtype=np.float64),
                                  np.ascontiguousarray(storage, dtype=np.float64),
                                  np.ascontiguousarray(actions, dtype=np.float64)[:, None],
                                  np.ascontiguousarray(before, dtype=np.float64)[:, None],
                                  np.ascontiguousarray(tensions, dtype=np.float64)[:, None],
                                  np.array([low], dtype=np.float64), np.array([high], dtype=np.float64))
    return {name: values[:, k].copy() for k, name in enumerate(TERM_NAMES)}


# ---------------------------------------------------------------------------------------- batched rules
class _StepArrays(NamedTuple):
    """What the rules see at one step, per agent (agent order): the infos of the state after the
    step (the old episode's final infos in the rows that ended), the clipped actions (N, 3) and
    the flags (N,)."""

    infos: List[Arrays]
    actions: List[np.ndarray]
    terminated: List[np.ndarray]
    truncated: List[np.ndarray]


class _BatchedRule:
    """A wrappers' rule on N copies: per-copy state for every agent, contributions as (N,) arrays."""

    #: The component names the rule writes, in its order.
    names: Tuple[str, ...] = ()
    #: The term value names (``weighted_terms`` only).
    term_names: Tuple[str, ...] = ()

    def __init__(self, rule: RewardRule, agents: int, copies: int):
        self.rule = rule
        self.replaces = rule.replaces

    def start(self, rows: np.ndarray, infos: List[Arrays]) -> None:
        """Start the episodes of the copies where `rows` (N,) is True from their reset infos."""

    def step(self, data: _StepArrays) -> List[Contribution]:
        """Every agent's contribution (components and term values as (N,) arrays)."""
        raise NotImplementedError


class _BatchedTerms(_BatchedRule):
    """:class:`~.reward_wrappers.WeightedTermsRule`: ``-w * term``, team mode by its ``team_contribution``."""

    names = tuple(term.weight for term in TERMS)
    term_names = TERM_NAMES

    def __init__(self, rule: RewardRule, agents: int, copies: int):
        super().__init__(rule, agents, copies)
        assert isinstance(rule, WeightedTermsRule)
        self.terms_rule = rule
        self.previous = np.zeros((agents, copies, 3))
        self.has_previous = np.zeros((agents, copies), bool)

    def start(self, rows, infos):
        self.has_previous[:, rows] = False

    def step(self, data):
        rule = self.terms_rule
        contributions = []
        for k, info in enumerate(data.infos):
            terms = batch_learner_terms(info["load_position_error"], info["load_attitude_error"], data.actions[k],
                                        self.previous[k], self.has_previous[k], info["cable_tension"],
                                        rule.bands[k], info["storage"])
            contributions.append(Contribution(weighted_components(terms, rule.weights), terms))
        if rule.team:
            contributions = [rule.team_contribution(contributions)] * len(contributions)
        self.previous = np.stack(data.actions)
        self.has_previous[:] = True
        return contributions


class _BatchedShaping(_BatchedRule):
    """:class:`~.reward_wrappers.PotentialShapingRule`: ``gamma Phi(s') - Phi(s)``, ``Phi = -scale V``,
    ``Phi(s') = 0`` on termination."""

    names = ("shaping",)

    def __init__(self, rule: RewardRule, agents: int, copies: int):
        super().__init__(rule, agents, copies)
        assert isinstance(rule, PotentialShapingRule)
        self.shaping_rule = rule
        self.phi = np.zeros((agents, copies))

    def potential(self, storage: np.ndarray) -> np.ndarray:
        """:meth:`PotentialShapingRule.potential` of (N,) storages V [J]."""
        return -self.shaping_rule.scale * storage

    def start(self, rows, infos):
        for k, info in enumerate(infos):
            self.phi[k, rows] = self.potential(info["storage"][rows])

    def step(self, data):
        contributions = []
        for k, info in enumerate(data.infos):
            phi_next = np.where(data.terminated[k], 0.0, self.potential(info["storage"]))
            shaping: Any = self.shaping_rule.gamma * phi_next - self.phi[k]
            contributions.append(Contribution({"shaping": shaping}))
            self.phi[k] = phi_next
        return contributions


class _BatchedSuccess(_BatchedRule):
    """:class:`~.reward_wrappers.SuccessBonusRule`: ``bonus`` where ``is_success`` (``once``: the first time)."""

    names = ("success_bonus",)

    def __init__(self, rule: RewardRule, agents: int, copies: int):
        super().__init__(rule, agents, copies)
        assert isinstance(rule, SuccessBonusRule)
        self.bonus_rule = rule
        self.paid = np.zeros((agents, copies), bool)

    def start(self, rows, infos):
        self.paid[:, rows] = False

    def step(self, data):
        rule = self.bonus_rule
        contributions = []
        for k, info in enumerate(data.infos):
            earned = info["is_success"].astype(bool)
            if rule.once:
                earned &= ~self.paid[k]
            self.paid[k] |= earned
            bonus: Any = np.where(earned, rule.bonus, 0.0)
            contributions.append(Contribution({"success_bonus": bonus}))
        return contributions


class _BatchedFailure(_BatchedRule):
    """The wrappers' failure rules (:class:`~.reward_wrappers.AliveBonusRule`,
    :class:`~.reward_wrappers.TerminationPenaltyRule`): ``on_failure`` on a terminated step with a
    termination reason (``termination_code != 0``), ``otherwise`` elsewhere."""

    def __init__(self, rule: RewardRule, agents: int, copies: int):
        super().__init__(rule, agents, copies)
        assert isinstance(rule, (AliveBonusRule, TerminationPenaltyRule))
        self.failure_rule = rule
        self.names = (rule.component,)

    def step(self, data):
        rule = self.failure_rule
        contributions = []
        for info, terminated in zip(data.infos, data.terminated):
            value: Any = np.where(terminated & (info["termination_code"] != 0), rule.on_failure, rule.otherwise)
            contributions.append(Contribution({rule.component: value}))
        return contributions


_BATCHED: Dict[str, Callable[[RewardRule, int, int], _BatchedRule]] = {
    "weighted_terms": _BatchedTerms, "potential_shaping": _BatchedShaping, "alive_bonus": _BatchedFailure,
    "success_bonus": _BatchedSuccess, "termination_penalty": _BatchedFailure,
}


# ---------------------------------------------------------------------------------------- the wrapper
def wrap_rewards(env: BatchedCableEnv, reward: Optional[Mapping[str, Mapping[str, Any]]],
                 gamma: float) -> "BatchedRewardEnv":
    """`env` paying the reward of the wrapper stack of a ``reward:`` spec (see the module docstring).

    Args:
        env: the batched env (:func:`~cable_comanip_env.envs.batched.batched_env`).
        reward: ``{rule: {argument: value}}``, rules of :data:`REWARD_KEYS` (applied in that
            order); None or ``{}``: the env's own reward.
        gamma: the learner's discount factor, in (0, 1] (``potential_shaping``'s ``gamma``).

    Raises:
        TypeError: `env` is not a :class:`BatchedCableEnv`.
        ConfigError: a bad spec (see :func:`parse_spec`); `env` is untouched.
    """
    return BatchedRewardEnv(env, reward, gamma)


class BatchedRewardEnv:
    """A :class:`BatchedCableEnv` whose rewards are those of a reward spec's wrapper stack.

    The interface is the wrapped env's (every attribute is forwarded); :meth:`reset` and
    :meth:`step` add the numeric info keys of the module docstring and :meth:`step` returns the
    shaped rewards.

    Attributes:
        env: the wrapped batched env.
        rules: the names of the spec's rules, in the order they are applied.
        component_names: the ``reward_component_<name>`` names, in the order they are summed.
        term_names: the ``reward_term_value_<name>`` names (empty without ``weighted_terms``).
    """

    def __init__(self, env: BatchedCableEnv, reward: Optional[Mapping[str, Mapping[str, Any]]], gamma: float):
        if not isinstance(env, BatchedCableEnv):
            raise TypeError(f"wrap_rewards wraps a BatchedCableEnv (cable_comanip_env.batched_env), got "
                            f"{type(env).__name__}; give every rule in one reward spec")
        parsed = parse_spec(env.config, reward, gamma)
        self.env = env
        agents, copies = len(env.possible_agents), env.num_envs
        self._rules = [_BATCHED[name](rule, agents, copies) for name, rule in parsed]
        self.rules: Tuple[str, ...] = tuple(name for name, _ in parsed)
        names: List[str] = []
        for batched in self._rules:
            if batched.replaces:
                names = []
            elif not names:
                names = [ENV_COMPONENT]
            names += [name for name in batched.names if name not in names]
        self.component_names: Tuple[str, ...] = tuple(names) if self._rules else ()
        self.term_names: Tuple[str, ...] = next((r.term_names for r in self._rules if r.term_names), ())

    # ------------------------------------------------------------------ API
    def reset(self, seed: Any = None, options: Optional[dict] = None):
        """The wrapped env's :meth:`~BatchedCableEnv.reset`; every rule starts every copy's episode."""
        observations, infos = self.env.reset(seed=seed, options=options)
        rows = np.ones(self.env.num_envs, bool)
        per_agent = [infos[agent] for agent in self.env.possible_agents]
        for rule in self._rules:
            rule.start(rows, per_agent)
        zero = np.zeros(self.env.num_envs)
        keys = self._keys()
        return observations, {agent: {**info, **{key: zero.copy() for key in keys}} for agent, info in infos.items()}

    def step(self, actions: Mapping[str, Any]):
        """The wrapped env's :meth:`~BatchedCableEnv.step` with the shaped rewards and their components.

        Raises:
            ValueError, RuntimeError: as the wrapped env's (bad actions, no reset); nothing changes.
        """
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if not self._rules:
            return observations, rewards, terminations, truncations, infos
        agents = self.env.possible_agents
        ended = infos[agents[0]].get("_" + FINAL_INFO)
        ended = np.zeros(self.env.num_envs, bool) if ended is None else np.asarray(ended, bool)
        data = _StepArrays([self._step_infos(infos[a], ended) for a in agents],
                           [np.clip(np.asarray(actions[a], np.float64), -1.0, 1.0) for a in agents],
                           [np.asarray(terminations[a], bool) for a in agents],
                           [np.asarray(truncations[a], bool) for a in agents])
        components: List[Arrays] = [{} if self._rules[0].replaces else {ENV_COMPONENT: np.array(rewards[a], np.float64)}
                                    for a in agents]
        term_values: List[Arrays] = [{} for _ in agents]
        for rule in self._rules:
            for k, contribution in enumerate(rule.step(data)):
                if rule.replaces:
                    components[k] = {}
                for name, value in contribution.components.items():  # as reward_wrappers.apply_contribution
                    components[k][name] = components[k].get(name, 0.0) + value
                if contribution.term_values is not None:
                    term_values[k] = dict(contribution.term_values)
        if ended.any():
            for rule in self._rules:
                rule.start(ended, [infos[a] for a in agents])
        out_rewards, out_infos = {}, {}
        for k, agent in enumerate(agents):
            out_rewards[agent] = sum(components[k].values())  # the wrappers' sum, in the same order
            written = {COMPONENT_PREFIX + name: value for name, value in components[k].items()}
            written.update({TERM_VALUE_PREFIX + name: np.array(value) for name, value in term_values[k].items()})
            info = {**infos[agent], **written}
            final = infos[agent].get(FINAL_INFO)
            if final is not None:
                info[FINAL_INFO] = {**final, **{key: np.where(ended, value, 0.0) for key, value in written.items()}}
            out_infos[agent] = info
        return observations, out_rewards, terminations, truncations, out_infos

    def observation_space(self, agent: str) -> Any:
        """One copy's observation space of `agent` (the wrapped env's)."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        """One copy's action space of `agent` (the wrapped env's)."""
        return self.env.action_space(agent)

    def state(self) -> np.ndarray:
        """Every copy's full state (the wrapped env's)."""
        return self.env.state()

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()

    @property
    def unwrapped(self) -> BatchedCableEnv:
        """The wrapped batched env."""
        return self.env

    def __getattr__(self, name: str) -> Any:
        # Everything else is the wrapped env's; dunders and `env` itself (before __init__ set it,
        # e.g. while unpickling) are not forwarded.
        if name == "env" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def __repr__(self) -> str:
        return f"BatchedRewardEnv({list(self.rules)}, {self.env!r})"

    # ------------------------------------------------------------------ internals
    def _keys(self) -> List[str]:
        return ([COMPONENT_PREFIX + name for name in self.component_names]
                + [TERM_VALUE_PREFIX + name for name in self.term_names])

    @staticmethod
    def _step_infos(info: Mapping[str, Any], ended: np.ndarray) -> Arrays:
        """The infos the rules read: the step's, with the old episode's final infos in the rows that ended."""
        final = info.get(FINAL_INFO)
        if final is None or not ended.any():
            return {key: np.asarray(info[key]) for key in _READ_KEYS}
        return {key: np.where(ended, final[key], info[key]) for key in _READ_KEYS}


__all__ = ["BatchedRewardEnv", "COMPONENT_PREFIX", "REWARD_KEYS", "TERM_VALUE_PREFIX", "batch_learner_terms",
           "parse_spec", "wrap_rewards"]
