"""The reward: small unweighted terms, one table of them, and their weighted sum.

The env's reward is computed by :func:`cable_comanip_env.task.kernels.reward_terms` and
:func:`~cable_comanip_env.task.kernels.weighted_rewards` (for every env, one copy or many); this
module names the terms (:data:`TERMS`, in the kernels' order), weighs a learner's terms
(:func:`weighted_reward`, the kernels' sum) and holds one-copy forms of the terms (for tables
and checks; the training reward rules call the kernel). The weights are one
:class:`~cable_comanip_env.core.reward_weights.RewardWeights` (the scenario's ``reward:``
section). Per agent

    r = -(w_position e_p + w_attitude e_R + w_effort effort + w_action_rate action_rate
          + w_tension_band tension_band + w_storage V)

with the terms of :data:`TERMS` (all >= 0):

* ``position_error`` e_p = |p_L - p̄_L| [m], world frame;
* ``attitude_error`` e_R = angle between R_L e1 and R̄_L e1 [rad] (the controllable part);
* ``effort`` = mean over a learner's robots of |a_i|², a_i the clipped normalised action [-];
* ``action_rate`` = mean over a learner's robots of |a_i(t) - a_i(t-1)|² [-], 0 on the first
  step after a reset;
* ``tension_band`` = mean over a learner's cables of ``max(0, t_low - T_i)² + max(0, T_i - t_high)²``
  [N²], T_i the cable tension; the band ``reward.tension_band_limits`` defaults to
  ``[0.5 N, half the cable's breaking tension]`` (taut and far from breaking);
* ``storage`` = V, the storage function of eq. (18) [J], zero at the target (computed with the
  physics read-outs by :func:`cable_comanip_env.task.kernels.storage_function`).

In the env each agent is a learner with one robot and one cable. ``reward.mode=team`` gives
every agent the mean over agents of each term, hence the same reward; ``individual`` charges
each agent its own effort, action rate and tension band. The defaults weigh only the first
three terms, ``-(e_p + e_R + 0.01 effort)``. The env reports the unweighted terms in
``infos[agent]["reward_terms"]``: those of :data:`REWARD_TERMS` always, the others when their
weight is nonzero (computing them every step would cost the default reward time for nothing).
:func:`~cable_comanip_env.reward_wrappers.weighted_terms` reports all of them.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardWeights
from cable_comanip_env.task.kernels import TERM_ORDER
from cable_comanip_env.task.kernels import learner_terms as learner_terms_kernel

#: Actions of robots: one 3-sequence (normalised acceleration, world frame) per robot.
Actions = Sequence[Sequence[float]]
#: ``(t_low, t_high)`` [N] of one cable.
Band = Tuple[float, float]


class RewardTerm(NamedTuple):
    """One row of the reward's table.

    Attributes:
        name: the key of the term in ``reward_terms`` / ``reward_term_values``.
        weight: the :class:`RewardWeights` field that weighs it (and the wrappers' component name).
        unit: the unit of the unweighted term.
        definition: Markdown, for :func:`reward_table` (``{band}`` is filled in with the band).
    """

    name: str
    weight: str
    unit: str
    definition: str


#: The terms of the reward, in the order they are summed.
TERMS: Tuple[RewardTerm, ...] = (
    RewardTerm("position_error", "position", "m", "\\|p_L - p̄_L\\|"),
    RewardTerm("attitude_error", "attitude", "rad", "angle(R_L e1, R̄_L e1)"),
    RewardTerm("effort", "effort", "-", "\\|a\\|² of the clipped action (team: mean over agents)"),
    RewardTerm("action_rate", "action_rate", "-", "\\|a_t - a_t-1\\|² of the clipped action, 0 after a reset "
               "(team: mean over agents)"),
    RewardTerm("tension_band", "tension_band", "N²", "squared cable tension outside {band} (team: mean over agents)"),
    RewardTerm("storage", "storage", "J", "storage function V of eq. (18), zero at the target"),
)
#: The names of all the terms, in the order of :data:`TERMS`.
TERM_NAMES: Tuple[str, ...] = tuple(term.name for term in TERMS)
if TERM_NAMES != TERM_ORDER:  # the kernels compute the terms in this order
    raise ImportError(f"rewards.TERMS {TERM_NAMES} must follow kernels.TERM_ORDER {TERM_ORDER}")
#: The terms the env reports at every step (``infos[agent]["reward_terms"]``), whatever the weights;
#: the others are reported only when weighted (``CableTask.reported_terms``).
REWARD_TERMS: Tuple[str, ...] = ("position_error", "attitude_error", "effort")


# ----------------------------------------------------------------------------------------- terms
def position_error(load_position: Sequence[float], target_position: Sequence[float]) -> float:
    """|p_L - p̄_L| [m] of the load position and its target (both world frame, [m])."""
    return math.dist(load_position, target_position)


def attitude_error(load_axis: Sequence[float], target_axis: Sequence[float]) -> float:
    """Angle between the beam axis R_L e1 and its target R̄_L e1 (unit vectors, world frame) [rad]."""
    t = target_axis
    return math.acos(min(1.0, max(-1.0, load_axis[0] * t[0] + load_axis[1] * t[1] + load_axis[2] * t[2])))


def learner_terms(position_error: float, attitude_error: float, actions: Actions, previous: Optional[Actions],
                  tensions: Sequence[float], bands: Sequence[Band], storage: float) -> Dict[str, float]:
    """The unweighted terms of one learner owning k robots and their cables
    (:func:`cable_comanip_env.task.kernels.learner_terms`, the one implementation, on one copy).

    Args:
        position_error: e_p [m]. attitude_error: e_R [rad]. storage: V [J] (all of the state).
        actions: the learner's clipped actions (k, 3); previous: those of the step before (None
            after a reset: ``action_rate`` 0).
        tensions: the tensions of the learner's k cables [N]; bands: their ``(t_low, t_high)`` [N].
    """
    now = np.asarray(actions, dtype=np.float64).reshape(1, 1, -1, 3)
    before = np.full(now.shape, np.nan) if previous is None else np.asarray(previous, dtype=np.float64).reshape(
        now.shape)
    edges = np.asarray(bands, dtype=np.float64).reshape(1, -1, 2)
    values = learner_terms_kernel(np.array([[position_error]], dtype=np.float64),
                                  np.array([[attitude_error]], dtype=np.float64),
                                  np.array([[storage]], dtype=np.float64), now, before,
                                  np.asarray(tensions, dtype=np.float64).reshape(1, 1, -1),
                                  np.ascontiguousarray(edges[..., 0]), np.ascontiguousarray(edges[..., 1]))
    return dict(zip(TERM_NAMES, values[0, 0].tolist()))


def effort(actions) -> float:
    """Effort of a learner's clipped, normalised actions (k, 3): the mean over its k robots of |a_i|²
    (:func:`learner_terms`'s term; the evaluation tables' effort)."""
    k = len(actions)
    return learner_terms(0.0, 0.0, actions, None, [0.0] * k, [(0.0, math.inf)] * k, 0.0)["effort"]


def action_rate(actions: Actions, previous: Optional[Actions]) -> float:
    """Mean over robots of |a_i(t) - a_i(t-1)|² of clipped actions (k, 3) [-]; 0 without a previous
    action (:func:`learner_terms`'s term)."""
    k = len(actions)
    return learner_terms(0.0, 0.0, actions, previous, [0.0] * k, [(0.0, math.inf)] * k, 0.0)["action_rate"]


def tension_band(tensions: Sequence[float], bands: Sequence[Band]) -> float:
    """Mean over cables of ``max(0, t_low - T_i)² + max(0, T_i - t_high)²`` [N²] (:func:`learner_terms`'s term).

    Args:
        tensions: the tensions T_i of the learner's cables [N].
        bands: ``(t_low, t_high)`` [N] of each of those cables.
    """
    k = len(tensions)
    return learner_terms(0.0, 0.0, [[0.0, 0.0, 0.0]] * k, None, tensions, bands, 0.0)["tension_band"]


def cable_bands(config: EnvConfig, weights: Optional[RewardWeights] = None) -> List[Band]:
    """The ``tension_band`` band of each cable [N], in agent order (weights default: ``config.reward``).

    Raises:
        ConfigError: the band's ``t_low`` is not below a cable's default ``t_high``.
    """
    weights = config.reward if weights is None else weights
    return [weights.band(cable.breaking_tension, agent) for cable, agent in zip(config.cables, config.agents)]


# ----------------------------------------------------------------------------------------- weighting
def weighted_reward(terms: Dict[str, float], weights: RewardWeights) -> float:
    """The reward of one agent: minus the weighted sum of its terms (in the order of :data:`TERMS`).

    Terms of zero weight are skipped, so they may be missing from `terms`.

    Raises:
        ValueError: a term of nonzero weight is missing from `terms`.
    """
    total = 0.0
    for term in TERMS:
        weight = getattr(weights, term.weight)
        if weight != 0.0:
            try:
                total += weight * terms[term.name]
            except KeyError:
                raise ValueError(f"reward term {term.name!r} (weight reward.{term.weight}={weight:g}) is missing; "
                                 f"got {sorted(terms)}") from None
    return -total


def weighted_components(terms: Mapping[str, Any], weights: RewardWeights) -> Dict[str, Any]:
    """The signed contributions ``-w * term`` of every term, keyed by weight name (the wrappers' components).

    The terms are floats, or arrays of them (the reward rules' (copies, payees) arrays). Their
    sum, in this order, is :func:`weighted_reward` (exactly, up to the sign of a zero).
    """
    return {term.weight: -getattr(weights, term.weight) * terms[term.name] for term in TERMS}


def reward_table(weights: RewardWeights) -> str:
    """Markdown table of the reward terms and their weights (the generated tables of the README and
    docs; tests/test_docs.py keeps them equal)."""
    low, high = weights.tension_band_limits
    band = f"[{low:g} N, " + ("half the breaking tension]" if high is None else f"{high:g} N]")
    rows = ["| term | definition | unit | weight in the reward |", "|---|---|---|---|"]
    for term in TERMS:
        weight = getattr(weights, term.weight)
        shown = f"-{weight:g}" if weight != 0.0 else "0"
        rows.append(f"| `{term.name}` | {term.definition.format(band=band)} | {term.unit} | {shown} |")
    return "\n".join(rows)
