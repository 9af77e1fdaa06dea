"""Small geometric helpers in plain NumPy."""

from __future__ import annotations

import numpy as np


def point_segment_distance(point, start, end) -> float:
    """Distance [m] from a point to the segment [start, end]."""
    point, start, end = (np.asarray(x, dtype=float) for x in (point, start, end))
    direction = end - start
    denominator = float(direction @ direction)
    s = 0.0 if denominator == 0.0 else min(1.0, max(0.0, float((point - start) @ direction) / denominator))
    return float(np.linalg.norm(point - (start + s * direction)))
