"""Statistics across training seeds: one metric of a learner's runs as a mean and a Student-t interval.

Each run of a learner (one training seed) gives one value per metric of :data:`SEED_METRICS`;
:func:`seed_interval` pools them into a :class:`SeedInterval`: the mean over the runs and the
two-sided Student-t interval at :data:`CONFIDENCE` (95 %), clipped to the metric's range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Optional, Tuple

from scipy import special  # stdtrit; scipy.stats would add ~1.5 s to every CLI start

from cable_comanip_env.analysis.jsonable import json_float

__all__ = ["CONFIDENCE", "SEED_METRICS", "SeedInterval", "check_confidence", "seed_interval", "t_quantile"]

#: Confidence level of the intervals across training seeds.
CONFIDENCE = 0.95


#: The per-run metrics averaged over the runs of one learner, each with the range it lives in
#: (intervals are clipped to it): success rate [-], median final position error [m], median
#: final attitude error [rad], median convergence time [s] (of the runs that converged at all).
SEED_METRICS: Tuple[Tuple[str, float, float], ...] = (
    ("success_rate", 0.0, 1.0),
    ("median_final_position_error", 0.0, math.inf),
    ("median_final_attitude_error", 0.0, math.pi),
    ("median_convergence_time", 0.0, math.inf),
)


def t_quantile(probability: float, df: int) -> float:
    """The `probability` quantile of Student's t distribution with `df` degrees of freedom.

    ``t_quantile(0.975, n - 1)`` is the factor of a two-sided 95 % interval over n runs
    (12.706 for 2 runs, 4.303 for 3, 2.776 for 5, 2.045 for 30).

    Raises:
        ValueError: `probability` outside (0, 1) or `df` < 1.
    """
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability {probability!r} must be in (0, 1)")
    if isinstance(df, bool) or not isinstance(df, int) or df < 1:
        raise ValueError(f"degrees of freedom {df!r} must be an integer >= 1")
    return float(special.stdtrit(df, probability))


@dataclass(frozen=True)
class SeedInterval:
    """A metric across the runs of one learner (one value per training seed).

    Attributes:
        mean: mean of the runs' values (NaN if no run has a finite value).
        low, high: the two-sided Student-t interval ``mean -+ t_{(1+c)/2, n-1} s / sqrt(n)``
            (s the sample standard deviation, ddof=1) at confidence c, clipped to the metric's
            range; NaN for fewer than two values.
        std: sample standard deviation (ddof=1; NaN for fewer than two values).
        n: runs with a finite value (the others, e.g. a run that never converged, are left out).
        confidence: c.
        values: the runs' values in run order (non-finite ones as NaN).
    """

    mean: float
    low: float
    high: float
    std: float
    n: int
    confidence: float
    values: Tuple[float, ...]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able (NaN as null)."""
        return {"mean": json_float(self.mean), "low": json_float(self.low), "high": json_float(self.high),
                "std": json_float(self.std), "n": self.n, "confidence": self.confidence,
                "values": [json_float(v) for v in self.values]}


def seed_interval(values: Iterable[Optional[float]], confidence: float = CONFIDENCE, low: float = -math.inf,
                  high: float = math.inf) -> SeedInterval:
    """Mean and Student-t interval of one metric over runs (see :class:`SeedInterval`).

    Args:
        values: one value per run; None and non-finite values are left out of the statistics.
        confidence: two-sided confidence level in (0, 1).
        low, high: the metric's range; the interval is clipped to it.

    Raises:
        ValueError: `confidence` outside (0, 1).
    """
    check_confidence(confidence)
    every = tuple(math.nan if v is None else float(v) for v in values)
    finite = [v for v in every if math.isfinite(v)]
    n = len(finite)
    mean = math.fsum(finite) / n if n else math.nan
    if n < 2:
        return SeedInterval(mean, math.nan, math.nan, math.nan, n, confidence, every)
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in finite) / (n - 1))
    half = t_quantile(0.5 + confidence / 2.0, n - 1) * std / math.sqrt(n)
    return SeedInterval(mean, max(low, mean - half), min(high, mean + half), std, n, confidence, every)


def check_confidence(confidence: float) -> None:
    """Refuse a confidence level outside (0, 1).

    Raises:
        ValueError: `confidence` outside (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r} must be in (0, 1), e.g. 0.95")
