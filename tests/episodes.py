"""Hand-made episode results for the summary and comparison tests (not a test module).

:data:`HAND` is four episodes whose summary is worked out by hand in ``tests/test_analysis.py``:
two successes, an overspeed and a broken cable with a NaN final position error.
"""

from __future__ import annotations

import math

import numpy as np

from cable_comanip_env.analysis.episode import EpisodeResult, EpisodeTrace


def episode(seed, success, position, attitude, converge=None, tension=5.0, reason=None, ret=-10.0,
            effort=0.1) -> EpisodeResult:
    """An episode of three trace points ending at `position` [m] and `attitude` [rad]."""
    trace = EpisodeTrace(np.array([0.0, 0.5, 1.0]), np.array([0.5, 0.2, position]), np.array([0.5, 0.2, attitude]),
                         np.zeros(3), np.full((3, 2), tension))
    return EpisodeResult(seed=seed, label=str(seed), success=success, final_position_error=position,
                         final_attitude_error=attitude, final_pitch_yaw_error=0.0, convergence_time=converge,
                         peak_tension=tension, termination_reason=reason, episode_return=ret,
                         control_effort=effort, steps=2, trace=trace)


HAND = [episode(10_000, True, 0.01, 0.02, converge=1.0, tension=5.0, ret=-4.0),
        episode(10_001, False, 0.30, 0.50, tension=9.0, reason="overspeed", ret=-2.0, effort=0.3),
        episode(10_002, True, 0.002, 0.01, converge=3.0, tension=4.0, ret=-6.0),
        episode(10_003, False, math.nan, 0.1, tension=6.0, reason="cable_broken", ret=-8.0)]
