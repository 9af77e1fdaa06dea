"""The default reward: small unweighted terms and their weighted sum.

Per agent ``r = -(w_position * position_error + w_attitude * attitude_error + w_effort * effort)``
where

* ``position_error`` = |p_L - p̄_L| [m],
* ``attitude_error`` = angle between R_L e1 and R̄_L e1 [rad] (the controllable part),
* ``effort`` = squared norm of the (clipped, normalised) action: in ``team`` mode the mean over
  both agents, so both get the same reward; in ``individual`` mode the agent's own.

The unweighted terms go to ``infos[agent]["reward_terms"]``; richer rewards are wrappers.
"""

from __future__ import annotations

from typing import Dict, Tuple

from cable_comanip_env.core.params import RewardMode, RewardWeights

REWARD_TERMS: Tuple[str, ...] = ("position_error", "attitude_error", "effort")
_TERM_DOCS = {
    "position_error": ("\\|p_L - p̄_L\\|", "m"),
    "attitude_error": ("angle(R_L e1, R̄_L e1)", "rad"),
    "effort": ("\\|a\\|² of the clipped action (team: mean of both agents)", "-"),
}


def reward_table(weights: RewardWeights) -> str:
    """Markdown table of the reward terms and their weights (the README's table)."""
    rows = ["| term | definition | unit | weight in the reward |", "|---|---|---|---|"]
    for term, weight in zip(REWARD_TERMS, (weights.position, weights.attitude, weights.effort)):
        definition, unit = _TERM_DOCS[term]
        rows.append(f"| `{term}` | {definition} | {unit} | -{weight:g} |")
    return "\n".join(rows)


def reward_terms(position_error: float, attitude_error: float, effort_master: float, effort_slave: float,
                 mode: RewardMode) -> Tuple[Dict[str, float], Dict[str, float]]:
    """The unweighted terms of (master, slave)."""
    if mode is RewardMode.TEAM:
        effort_master = effort_slave = 0.5 * (effort_master + effort_slave)
    return ({"position_error": position_error, "attitude_error": attitude_error, "effort": effort_master},
            {"position_error": position_error, "attitude_error": attitude_error, "effort": effort_slave})


def weighted_reward(terms: Dict[str, float], weights: RewardWeights) -> float:
    """The reward of one agent: minus the weighted sum of its terms."""
    return -(weights.position * terms["position_error"] + weights.attitude * terms["attitude_error"]
             + weights.effort * terms["effort"])
