"""The one JSON sanitizer of the package: plain JSON types, non-finite numbers as null.

Every JSON file the package writes (evaluation and comparison results, benchmark reports,
run metadata) goes through :func:`jsonable`, so ``json.dumps(..., allow_nan=False)`` never
meets a NaN, an infinity, a NumPy scalar or array, or a YAML date.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, List, Optional

import numpy as np


def json_float(value: Optional[float]) -> Optional[float]:
    """`value` as a plain float, or None if it is None, NaN or infinite."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def json_list(values: Any) -> List[Optional[float]]:
    """A 1-D array of numbers as a list of plain floats (non-finite ones become None)."""
    return [json_float(v) for v in np.asarray(values, dtype=float).ravel().tolist()]


def jsonable(value: Any) -> Any:
    """`value` made of plain JSON types, recursively.

    Mappings become dicts with string keys; lists, tuples and NumPy arrays become lists;
    NumPy scalars their Python value; non-finite floats None; booleans, integers, strings and
    None stay; anything else (a YAML date, a ``Path``) becomes its text.

    Args:
        value: any nesting of the above.

    Returns:
        A value that ``json.dumps(..., allow_nan=False)`` accepts.
    """
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return json_float(value)
    return str(value)
