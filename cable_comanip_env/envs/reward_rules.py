"""The training reward rules, written once, over arrays of C copies and P payees.

One rule object holds a reward transformation's parameters (validated when it is built) and its
per-step arithmetic; every env API calls the same rules:

* :class:`~cable_comanip_env.envs.reward_wrappers.RewardParallelWrapper` (PettingZoo): one copy,
  each agent a payee owning its own robot and cable;
* :class:`~cable_comanip_env.envs.reward_wrappers.RewardGymWrapper` (a Gymnasium view): one copy,
  one payee owning the view's ``controlled_agents``;
* :class:`~cable_comanip_env.envs.batched_rewards.BatchedRewardEnv`: the batch's C copies, each
  agent a payee.

A *payee* is who receives one reward: an agent of the parallel env, or the learner of a view.
What a rule remembers between steps (the previous actions, the potential, whether the bonus was
paid) is its *memory*: a dict of arrays the wrapper owns, made by :meth:`RewardRule.memory` for a
layout of copies and payees, so one rule object may serve any number of wrappers. The wrappers
translate their infos into a :class:`StepArrays` and back; they hold no reward arithmetic.

Rules (the wrapper functions of :mod:`~cable_comanip_env.envs.reward_wrappers` build them):
:class:`WeightedTermsRule` (``-w * term`` over the task's terms; team mode: the payees' mean
terms), :class:`PotentialShapingRule` (``gamma Phi(s') - Phi(s)``, ``Phi = -scale V``),
:class:`SuccessBonusRule`, :class:`AliveBonusRule`, :class:`PrecisionBonusRule` (a bounded positive
reward peaked at the target), :class:`TerminationPenaltyRule`.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardMode, RewardWeights
from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative, quote
from cable_comanip_env.task.kernels import learner_terms as learner_terms_kernel
from cable_comanip_env.task.rewards import TERM_NAMES, TERMS, Band, cable_bands, weighted_components

#: Name -> array (a rule's memory; components and term values, (C, P) each).
Arrays = Dict[str, np.ndarray]
#: The component of the incoming reward when no rule replaces it (the env's own reward).
ENV_COMPONENT = "env"


class StepArrays(NamedTuple):
    """What the rules read at one step of C copies and P payees (the state after the step).

    A field is None when no rule of the caller reads it (:attr:`RewardRule.reads`): packing an
    info into arrays costs more than a cheap rule's arithmetic.

    Attributes:
        position_error, attitude_error: e_p [m], e_R [rad], (C, P).
        storage: V [J], (C, P).
        is_success: (C, P) bool.
        terminated: (C, P) bool, the payee's episode terminated.
        failed: (C, P) bool, terminated with a termination reason (a failure, never a truncation).
        actions: the payees' clipped actions (C, P, k, 3).
        tensions: the tensions of the payees' cables (C, P, k) [N].
    """

    position_error: Optional[np.ndarray] = None
    attitude_error: Optional[np.ndarray] = None
    storage: Optional[np.ndarray] = None
    is_success: Optional[np.ndarray] = None
    terminated: Optional[np.ndarray] = None
    failed: Optional[np.ndarray] = None
    actions: Optional[np.ndarray] = None
    tensions: Optional[np.ndarray] = None


class Contribution(NamedTuple):
    """A rule's output at one step: signed components and, optionally, the unweighted terms, (C, P) each."""

    components: Arrays
    term_values: Optional[Arrays] = None

    def of(self, payee: int, copy: Optional[int] = None) -> Tuple[Dict[str, Any], Optional[Dict[str, Any]]]:
        """``(components, term_values)`` of one payee: (C,) arrays, or floats of one `copy`."""
        def pick(values: Arrays) -> Dict[str, Any]:
            return {name: (value[:, payee] if copy is None else float(value[copy, payee]))
                    for name, value in values.items()}
        return pick(self.components), None if self.term_values is None else pick(self.term_values)


class RewardRule:
    """One reward transformation on arrays (see the module docstring).

    Class attributes: ``replaces`` (the rule discards the incoming reward), ``reads`` (the
    :class:`StepArrays` fields :meth:`step` reads; the others may be None), ``names`` (the
    components it writes, in order), ``term_names`` (the unweighted terms it reports,
    :class:`WeightedTermsRule` only).
    """

    replaces = False
    reads: Tuple[str, ...] = ()
    names: Tuple[str, ...] = ()
    term_names: Tuple[str, ...] = ()

    def memory(self, copies: int, cables: Sequence[Tuple[int, ...]]) -> Arrays:
        """A new memory for `copies` copies of the payees owning `cables` (each payee's cable
        indices, 0 = master, 1 = slave, all of one length k); no episode has started yet."""
        return {}

    def start(self, memory: Arrays, rows: np.ndarray, storage: np.ndarray) -> None:
        """Start the episodes of the copies where `rows` (C,) is True, from the reset's V (C, P) [J]."""

    def step(self, memory: Arrays, data: StepArrays, active: np.ndarray) -> Contribution:
        """Every payee's contribution at a step. Only the copies where `active` (C,) is True
        advanced: the memory of the others (held copies) is left as it was (their outputs are
        the caller's to discard)."""
        raise NotImplementedError


class WeightedTermsRule(RewardRule):
    """:func:`~.reward_wrappers.weighted_terms`: the reward is ``-sum(w * term)`` over the task's terms.

    The terms of each payee are :func:`cable_comanip_env.task.kernels.learner_terms` of its k
    robots (the env's own reward's kernel). In team mode every payee gets the mean over payees
    of each term, weighted (the env's team reward); a single payee (a view) is its own team.
    """

    replaces = True
    reads = ("position_error", "attitude_error", "storage", "actions", "tensions")
    names = tuple(term.weight for term in TERMS)
    term_names = TERM_NAMES

    def __init__(self, config: EnvConfig, weights: RewardWeights):
        self.config = config
        self.weights = weights
        self.team = weights.mode is RewardMode.TEAM
        # Fails at construction, not at the first step, if the band does not fit a cable.
        self.bands: List[Band] = cable_bands(config, weights)

    def memory(self, copies, cables):
        edges = np.array([[self.bands[i] for i in owned] for owned in cables], dtype=np.float64).reshape(
            len(cables), -1, 2)
        # previous: the last step's clipped actions, NaN after a reset (the kernel's "no previous").
        return {"previous": np.full((copies,) + edges.shape[:2] + (3,), np.nan),
                "low": np.ascontiguousarray(edges[..., 0]), "high": np.ascontiguousarray(edges[..., 1])}

    def start(self, memory, rows, storage):
        memory["previous"][rows] = np.nan

    def step(self, memory, data, active):
        assert data.position_error is not None and data.attitude_error is not None and data.storage is not None
        assert data.actions is not None and data.tensions is not None
        actions = np.ascontiguousarray(data.actions, dtype=np.float64)
        values = learner_terms_kernel(_floats(data.position_error), _floats(data.attitude_error),
                                      _floats(data.storage), actions, memory["previous"], _floats(data.tensions),
                                      memory["low"], memory["high"])  # (C, P, terms)
        payees = values.shape[1]
        if self.team and payees > 1:
            values = np.repeat(values.sum(axis=1, keepdims=True) / payees, payees, axis=1)
        terms = {name: values[:, :, k] for k, name in enumerate(TERM_NAMES)}
        memory["previous"] = np.where(active[:, None, None, None], actions, memory["previous"])
        return Contribution(weighted_components(terms, self.weights), terms)


def _floats(values: np.ndarray) -> np.ndarray:
    """`values` as a C-contiguous float64 array (what the compiled kernel takes; no copy if it is one)."""
    return np.ascontiguousarray(values, dtype=np.float64)


class PotentialShapingRule(RewardRule):
    """:func:`~.reward_wrappers.potential_shaping`: adds ``F = gamma Phi(s') - Phi(s)``,
    ``Phi = -scale V``, ``Phi(s') = 0`` on a terminated step (the absorbing state)."""

    reads = ("storage", "terminated")
    names = ("shaping",)

    def __init__(self, gamma: float, scale: float):
        gamma = _finite("potential_shaping.gamma", gamma)
        if not 0.0 < gamma <= 1.0:
            raise ConfigError(f"potential_shaping.gamma={gamma} must be in (0, 1] (the learner's discount)")
        self.gamma = gamma
        self.scale = _non_negative("potential_shaping.scale", scale)

    def potential(self, storage: np.ndarray) -> np.ndarray:
        """``Phi(s) = -scale V(s)`` of storages V [J]."""
        return -self.scale * np.asarray(storage, dtype=np.float64)

    def memory(self, copies, cables):
        return {"phi": np.zeros((copies, len(cables)))}  # Phi of the state before the step

    def start(self, memory, rows, storage):
        memory["phi"][rows] = self.potential(storage)[rows]

    def step(self, memory, data, active):
        assert data.storage is not None and data.terminated is not None
        phi_next = np.where(data.terminated, 0.0, self.potential(data.storage))
        shaping = self.gamma * phi_next - memory["phi"]
        memory["phi"] = np.where(active[:, None], phi_next, memory["phi"])
        return Contribution({"shaping": shaping})


class SuccessBonusRule(RewardRule):
    """:func:`~.reward_wrappers.success_bonus`: adds ``bonus`` on steps with ``is_success``
    (``once``: only the first of an episode)."""

    reads = ("is_success",)
    names = ("success_bonus",)

    def __init__(self, bonus: float, once: bool):
        self.bonus = _non_negative("success_bonus.bonus", bonus)
        if not isinstance(once, bool):
            raise ConfigError(f"success_bonus.once={quote(once)} must be True or False")
        self.once = once

    def memory(self, copies, cables):
        return {"paid": np.zeros((copies, len(cables)), bool)}  # the bonus was paid this episode

    def start(self, memory, rows, storage):
        memory["paid"][rows] = False

    def step(self, memory, data, active):
        assert data.is_success is not None
        earned = np.asarray(data.is_success, bool)
        if self.once:
            earned = earned & ~memory["paid"]
        memory["paid"] = memory["paid"] | (earned & active[:, None])
        return Contribution({"success_bonus": np.where(earned, self.bonus, 0.0)})


class PrecisionBonusRule(RewardRule):
    """:func:`~.reward_wrappers.precision_bonus`: adds ``bonus exp(-e_p / position_scale - e_R /
    attitude_scale)`` on every step: bounded in (0, bonus], largest at the target pose, and worth
    ``bonus / e`` at one scale off (the scales default to the success tolerances, so the reward
    is steepest where the success criterion is decided)."""

    reads = ("position_error", "attitude_error")
    names = ("precision_bonus",)

    def __init__(self, bonus: float, position_scale: float, attitude_scale: float):
        self.bonus = _non_negative("precision_bonus.bonus", bonus)
        self.position_scale = _finite("precision_bonus.position_scale", position_scale)
        self.attitude_scale = _finite("precision_bonus.attitude_scale", attitude_scale)
        for name, scale in (("position_scale", self.position_scale), ("attitude_scale", self.attitude_scale)):
            if scale <= 0.0:
                raise ConfigError(f"precision_bonus.{name}={scale} must be > 0 (an error scale: m or rad)")

    @classmethod
    def for_config(cls, config: EnvConfig, bonus: float, position_scale: Optional[float] = None,
                   attitude_scale: Optional[float] = None) -> "PrecisionBonusRule":
        """The rule with each scale left as None set to `config`'s success tolerance."""
        task = config.task
        return cls(bonus, task.success_position_tolerance if position_scale is None else position_scale,
                   task.success_attitude_tolerance if attitude_scale is None else attitude_scale)

    def step(self, memory, data, active):
        assert data.position_error is not None and data.attitude_error is not None
        exponent = (np.asarray(data.position_error, np.float64) / self.position_scale
                    + np.asarray(data.attitude_error, np.float64) / self.attitude_scale)
        return Contribution({"precision_bonus": self.bonus * np.exp(-exponent)})


class _FailureRule(RewardRule):
    """A memoryless rule paying ``on_failure`` on a failing step and ``otherwise`` on every other step."""

    reads = ("failed",)
    on_failure = 0.0
    otherwise = 0.0

    def step(self, memory, data, active):
        assert data.failed is not None
        return Contribution({self.names[0]: np.where(data.failed, self.on_failure, self.otherwise)})


class AliveBonusRule(_FailureRule):
    """:func:`~.reward_wrappers.alive_bonus`: adds ``bonus`` on every step that does not end in a failure."""

    names = ("alive_bonus",)

    def __init__(self, bonus: float):
        self.bonus = self.otherwise = _non_negative("alive_bonus.bonus", bonus)


class TerminationPenaltyRule(_FailureRule):
    """:func:`~.reward_wrappers.termination_penalty`: adds ``-penalty`` on a failure's terminating step."""

    names = ("termination_penalty",)

    def __init__(self, penalty: float):
        self.penalty = _non_negative("termination_penalty.penalty", penalty)
        self.on_failure = -self.penalty


# ---------------------------------------------------------------------------------------- helpers
def resolve_weights(config: EnvConfig, weights: Union[None, Mapping[str, Any], RewardWeights] = None,
                    **keyword_weights: Any) -> RewardWeights:
    """The weights of :class:`WeightedTermsRule`: ``config.reward``, then `weights`, then keywords.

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


def cable_indices(config: EnvConfig, agents: Sequence[Any]) -> Tuple[int, ...]:
    """The indices of `agents`' robots and cables in the config (agent order), or ValueError."""
    for agent in agents:
        if agent not in config.agents:
            raise ValueError(f"unknown agent {quote(agent)}; reward wrappers expect agents among "
                             f"{list(config.agents)}")
    return tuple(config.agents.index(agent) for agent in agents)


def add_contribution(components: Mapping[str, Any], contributed: Mapping[str, Any], replaces: bool) -> Dict[str, Any]:
    """The components after a rule: the incoming ones (none if the rule `replaces` them) and the
    rule's, a name already present accumulated. Values are floats or arrays alike; the reward is
    the sum of the values, in this order."""
    out = {} if replaces else dict(components)
    for name, value in contributed.items():
        out[name] = out.get(name, 0.0) + value
    return out


def component_names(rules: Sequence[RewardRule]) -> Tuple[str, ...]:
    """The components a stack of `rules` (innermost first) writes, in order: ``"env"`` (the
    incoming reward) unless the first rule replaces it, then each rule's new names."""
    names: List[str] = []
    for rule in rules:
        if rule.replaces:
            names = []
        elif not names:
            names = [ENV_COMPONENT]
        names += [name for name in rule.names if name not in names]
    return tuple(names)


__all__ = ["AliveBonusRule", "Arrays", "Contribution", "ENV_COMPONENT", "PotentialShapingRule", "RewardRule",
           "StepArrays", "SuccessBonusRule", "TerminationPenaltyRule", "WeightedTermsRule", "add_contribution",
           "cable_indices", "component_names", "resolve_weights"]
