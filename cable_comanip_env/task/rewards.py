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

from typing import Dict, List, Sequence, Tuple

from cable_comanip_env.core.reward_weights import RewardMode, RewardWeights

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


def effort(actions) -> float:
    """Effort of a learner's clipped, normalised actions (k, 3): the mean over its k robots of |a_i|².

    The one definition of ``effort`` in the package: the env's reward term (k = 1 per agent),
    the reward wrappers and the evaluation tables all use it.
    """
    total = 0.0
    for action in actions:
        total += action[0] * action[0] + action[1] * action[1] + action[2] * action[2]
    return float(total) / len(actions)


def reward_terms(position_error: float, attitude_error: float, efforts: Sequence[float],
                 mode: RewardMode) -> List[Dict[str, float]]:
    """The unweighted terms of each agent, in agent order; ``efforts[i]`` is |a_i|² of agent i."""
    if mode is RewardMode.TEAM:
        team = sum(efforts) / len(efforts)
        efforts = [team] * len(efforts)
    return [{"position_error": position_error, "attitude_error": attitude_error, "effort": e} for e in efforts]


def weighted_reward(terms: Dict[str, float], weights: RewardWeights) -> float:
    """The reward of one agent: minus the weighted sum of its terms."""
    return -(weights.position * terms["position_error"] + weights.attitude * terms["attitude_error"]
             + weights.effort * terms["effort"])
