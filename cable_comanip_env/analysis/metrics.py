"""Episode metrics and their summaries: convergence time, NaN-safe reductions, one summary type.

:func:`summarize` aggregates any list of :class:`~cable_comanip_env.analysis.episode.EpisodeResult`
(the seeds of an evaluation case, a contender of a comparison, a periodic evaluation during
training) into one :class:`Summary`. :func:`jsonable`, the package's one JSON sanitizer, is
re-exported here.

Units: SI (m, s, N); angles in radians.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.jsonable import json_float, json_list, jsonable

__all__ = ["Summary", "convergence_time", "json_float", "json_list", "jsonable", "nan_median", "nan_percentile",
           "nan_percentile_bands", "nan_reduce", "summarize"]


# ---------------------------------------------------------------------------- reductions
def nan_reduce(function: Callable[[np.ndarray], Any], values: Any) -> float:
    """``function(values)`` as a float, NaN when no value is finite (instead of a warning).

    Args:
        function: a NaN-ignoring NumPy reduction (``np.nanmax``, ``np.nanmean``, ...).
        values: numbers, any shape.
    """
    array = np.asarray(values, dtype=float)
    return float(function(array)) if np.isfinite(array).any() else math.nan


def nan_median(values: Any) -> float:
    """Median ignoring NaN; NaN if no value is finite."""
    return nan_reduce(np.nanmedian, values)


def nan_percentile(values: Any, q: float) -> float:
    """`q`-th percentile (0..100, linear interpolation) ignoring NaN; NaN if no value is finite."""
    return nan_reduce(lambda array: np.nanpercentile(array, q), values)


def nan_percentile_bands(values: np.ndarray, low: float = 10.0,
                         high: float = 90.0) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of `values` (episodes, samples): the median and the `low` and `high` percentiles.

    NaN values are ignored; a column with no finite value stays NaN (without a warning).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column
        return (np.nanmedian(values, axis=0), np.nanpercentile(values, low, axis=0),
                np.nanpercentile(values, high, axis=0))


# ---------------------------------------------------------------------------- convergence
def convergence_time(times: ArrayLike, position_errors: ArrayLike, attitude_errors: ArrayLike,
                     position_tolerance: float, attitude_tolerance: float) -> Optional[float]:
    """Earliest sample time after which both errors stay below their tolerances to the end.

    Below means strictly below, as the env's ``is_success``. A NaN error counts as not below.

    Args:
        times: sample times [s], increasing.
        position_errors: [m], same length.
        attitude_errors: [rad], same length.
        position_tolerance: [m].
        attitude_tolerance: [rad].

    Returns:
        The time [s] of the first sample of the final run of samples inside both tolerances
        (the last crossing into the tolerance region), or None if the last sample is outside
        (or there are no samples).

    Raises:
        ValueError: the three sequences differ in shape.
    """
    t = np.asarray(times, dtype=float)
    position = np.asarray(position_errors, dtype=float)
    attitude = np.asarray(attitude_errors, dtype=float)
    if not t.shape == position.shape == attitude.shape:
        raise ValueError(f"times {t.shape}, position_errors {position.shape} and "
                         f"attitude_errors {attitude.shape} must have the same shape")
    inside = (position < position_tolerance) & (attitude < attitude_tolerance)
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first_inside = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[first_inside])


# ---------------------------------------------------------------------------- summary
@dataclass
class Summary:
    """Aggregate over a list of episodes (the seeds of a case or of a contender).

    Statistics of errors, tensions, efforts and returns ignore NaN values (a metric a wrapper
    dropped) and are NaN when no episode has a finite value; such an episode still counts in
    ``episodes`` and, as a failure, in ``success_rate``. Percentiles use linear interpolation
    (``np.nanpercentile``).

    Attributes:
        episodes: number of episodes.
        successes: episodes that ended successful (see ``EpisodeResult.success``).
        success_rate: successes / episodes, in [0, 1] (NaN for no episode).
        converged: episodes whose errors settled below the success tolerances.
        median_final_position_error, p90_final_position_error: median and 90th percentile of
            the final load position error [m].
        median_final_attitude_error, p90_final_attitude_error: the same for the final
            attitude error [rad].
        min_final_attitude_error, max_final_attitude_error: range over the episodes [rad].
        median_convergence_time: median over the converged episodes only [s]; None if none.
        max_peak_tension: largest cable tension over every episode [N] (the worst case).
        median_peak_tension: median over the episodes of each one's peak tension [N].
        mean_control_effort: mean of the episodes' control efforts [-] (see
            ``EpisodeResult.control_effort``).
        mean_return, std_return: mean and population standard deviation (ddof=0) of the
            episode returns [-].
        terminations: reason -> number of episodes the env terminated for it (episodes that
            ran to the time limit are not listed), sorted by reason.
    """

    episodes: int
    successes: int
    success_rate: float
    converged: int
    median_final_position_error: float
    p90_final_position_error: float
    median_final_attitude_error: float
    p90_final_attitude_error: float
    min_final_attitude_error: float
    max_final_attitude_error: float
    median_convergence_time: Optional[float]
    max_peak_tension: float
    median_peak_tension: float
    mean_control_effort: float
    mean_return: float
    std_return: float
    terminations: Dict[str, int]

    @property
    def final_attitude_error_spread(self) -> float:
        """max - min of the final attitude errors over the episodes [rad]."""
        return self.max_final_attitude_error - self.min_final_attitude_error

    @property
    def terminated(self) -> int:
        """Number of episodes the env terminated before the time limit."""
        return sum(self.terminations.values())

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able (angles in rad; non-finite values become None)."""
        out: Dict[str, Any] = jsonable(dict(self.__dict__))
        out["final_attitude_error_spread"] = json_float(self.final_attitude_error_spread)
        out["terminated"] = self.terminated
        return out


def summarize(episodes: Sequence[EpisodeResult]) -> Summary:
    """Aggregate a list of episode results (see :class:`Summary`)."""
    count = len(episodes)
    successes = sum(bool(e.success) for e in episodes)
    converged = [e.convergence_time for e in episodes if e.convergence_time is not None]
    position = [e.final_position_error for e in episodes]
    attitude = [e.final_attitude_error for e in episodes]
    peaks = [e.peak_tension for e in episodes]
    returns = [e.episode_return for e in episodes]
    reasons = Counter(e.termination_reason for e in episodes if e.termination_reason is not None)
    return Summary(
        episodes=count,
        successes=successes,
        success_rate=successes / count if count else math.nan,
        converged=len(converged),
        median_final_position_error=nan_median(position),
        p90_final_position_error=nan_percentile(position, 90),
        median_final_attitude_error=nan_median(attitude),
        p90_final_attitude_error=nan_percentile(attitude, 90),
        min_final_attitude_error=nan_reduce(np.nanmin, attitude),
        max_final_attitude_error=nan_reduce(np.nanmax, attitude),
        median_convergence_time=float(np.median(converged)) if converged else None,
        max_peak_tension=nan_reduce(np.nanmax, peaks),
        median_peak_tension=nan_median(peaks),
        mean_control_effort=nan_reduce(np.nanmean, [e.control_effort for e in episodes]),
        mean_return=nan_reduce(np.nanmean, returns),
        std_return=nan_reduce(np.nanstd, returns),
        terminations=dict(sorted(reasons.items())),
    )
