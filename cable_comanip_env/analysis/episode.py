"""What one episode leaves behind: its per-step trace and its metrics (data only).

Units: SI (m, s, N); angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Tuple

import numpy as np

from cable_comanip_env.analysis.jsonable import json_float, json_list
from cable_comanip_env.core.params import AGENTS


@dataclass
class EpisodeTrace:
    """Per-sample record of one episode. Sample 0 is the reset state, then one per env step.

    Attributes:
        time: simulation time, shape (n + 1,) [s].
        position_error: |p_L - p̄_L|, shape (n + 1,) [m].
        attitude_error: angle between R_L e1 and R̄_L e1, shape (n + 1,) [rad].
        pitch_yaw_error: |pitch - pitch̄| + |yaw - yaw̄| of the beam axis, shape (n + 1,) [rad].
        cable_tension: tension of each cable, shape (n + 1, N) [N], columns in agent order.
        agents: the agents of the columns (robot order).

    A sample whose infos lack a metric (a wrapper that drops it) is NaN. After a divergence
    the env repeats the last finite metrics, so the final sample stays finite.
    """

    time: np.ndarray
    position_error: np.ndarray
    attitude_error: np.ndarray
    pitch_yaw_error: np.ndarray
    cable_tension: np.ndarray
    agents: Tuple[str, ...] = AGENTS

    def to_dict(self) -> Dict[str, Any]:
        """The trace as JSON-able lists (non-finite values become None)."""
        return {
            "time": json_list(self.time),
            "position_error": json_list(self.position_error),
            "attitude_error": json_list(self.attitude_error),
            "pitch_yaw_error": json_list(self.pitch_yaw_error),
            "cable_tension": {agent: json_list(self.cable_tension[:, i]) for i, agent in enumerate(self.agents)},
        }


@dataclass
class EpisodeResult:
    """Metrics of one episode.

    Attributes:
        seed: the seed passed to ``env.reset`` (None: not reseeded).
        label: how the tables name the start ("3" for seed 3, "near" for the near-target start).
        success: ``is_success`` held at the last step and the episode was not terminated.
        final_position_error: load position error at the end [m].
        final_attitude_error: controllable attitude error at the end [rad].
        final_pitch_yaw_error: pitch + yaw error of the beam axis at the end [rad].
        convergence_time: earliest time after which both errors stay below the success
            tolerances until the end [s]; None if they are not below at the end or the
            episode was terminated.
        peak_tension: largest cable tension over both cables and the whole episode [N].
        termination_reason: the env's reason if the episode was terminated, else None
            (it ran to the time limit).
        episode_return: sum of the master's rewards (the team reward by default) [-].
        control_effort: the episode's mean over steps of
            :func:`cable_comanip_env.task.rewards.effort` of the clipped normalised actions
            (the mean over robots of |a_i|²), in [0, 3] [-] (3: every axis saturated).
        steps: number of env steps taken.
        trace: the per-step record.
    """

    seed: Optional[int]
    label: str
    success: bool
    final_position_error: float
    final_attitude_error: float
    final_pitch_yaw_error: float
    convergence_time: Optional[float]
    peak_tension: float
    termination_reason: Optional[str]
    episode_return: float
    control_effort: float
    steps: int
    trace: EpisodeTrace = field(repr=False)

    @property
    def converged(self) -> bool:
        """True if the errors settled below the success tolerances (see ``convergence_time``)."""
        return self.convergence_time is not None

    def to_dict(self, include_trace: bool = False) -> Dict[str, Any]:
        """JSON-able metrics (angles in rad; non-finite values become None)."""
        out: Dict[str, Any] = {
            "seed": self.seed,
            "start": self.label,
            "success": self.success,
            "final_position_error": json_float(self.final_position_error),
            "final_attitude_error": json_float(self.final_attitude_error),
            "final_pitch_yaw_error": json_float(self.final_pitch_yaw_error),
            "convergence_time": json_float(self.convergence_time),
            "peak_tension": json_float(self.peak_tension),
            "termination_reason": self.termination_reason,
            "episode_return": json_float(self.episode_return),
            "control_effort": json_float(self.control_effort),
            "steps": self.steps,
        }
        if include_trace:
            out["trace"] = self.trace.to_dict()
        return out
