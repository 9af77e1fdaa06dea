"""Validation helpers shared by the config dataclasses: one error type, one way to check a number.

Rules every config number follows (scalars and the elements of vectors and matrices alike):

* a real number (``int``, ``float``, NumPy real scalars, a 0-d real array) or a numeric string
  (PyYAML 1.1 reads ``1e-3`` as the string ``"1e-3"``, and ``--set KEY=1e-3`` goes through
  PyYAML, so such strings are accepted everywhere a number is);
* not a bool (``True`` is not a mass), not complex, not a container, not ``None``;
* finite, and at most :data:`MAX_QUANTITY` in magnitude unless the field sets its own bound, so
  that no product in the model overflows.

A refused value raises :class:`ConfigError` naming the field, with the value quoted short by
:func:`quote`.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from typing import Any, Optional

import numpy as np

#: Generous upper bound on any physical magnitude, SI units (kg, m, s, N, N/m, ...).
MAX_QUANTITY = 1e9
#: Characters of a value's repr kept in an error message.
QUOTE_LIMIT = 60
#: Longest numeric string read as a number (longer ones are refused, not parsed).
_MAX_NUMBER_TEXT = 100

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = _repr.maxfrozenset = 6
_repr.maxstring = _repr.maxother = QUOTE_LIMIT
_repr.maxlong = 40


class ConfigError(ValueError):
    """A configuration value or key is invalid. The message names the field."""


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """The repr of a (possibly huge or deeply nested) value, cut to about `limit` characters.

    Never raises and never builds the full repr of a big value: containers are shown to a few
    levels and items, huge ints by their size.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<int of {value.bit_length()} bits>"
    try:
        text = _repr.repr(value)
    except Exception:  # a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit] + "..."


def shorten(text: str, limit: int = 300) -> str:
    """`text` (an error message, not a value) cut to `limit` characters."""
    return text if len(text) <= limit else text[:limit] + "..."


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _number(name: str, value: Any) -> float:
    """`value` as a float, refusing anything that is not a real number (see the module docstring).

    The result may be inf or NaN (a numeric string "inf", a float inf); callers check finiteness.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name}={value!r} must be a number, not a bool")
    if isinstance(value, str):
        text = value.strip()
        if len(text) > _MAX_NUMBER_TEXT:
            raise ConfigError(f"{name}={quote(value)} is not a number")
        try:
            return float(text)
        except ValueError:
            raise ConfigError(f"{name}={quote(value)} is not a number") from None
    if not isinstance(value, numbers.Real):
        kind = "complex" if isinstance(value, numbers.Complex) else type(value).__name__
        raise ConfigError(f"{name}={quote(value)} is not a number (got {kind})")
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(f"{name}={quote(value)} is too large (at most {MAX_QUANTITY:g})") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={quote(value)} is not a number") from None


def strict_number(name: str, value: Any) -> float:
    """`value` as a finite float, for numbers read from a data file (JSON): only what the file
    wrote as a number is one.

    Refused, with ``{name} must be a finite number, got ...`` (a :class:`ConfigError`): a bool
    (``true`` is an ``int`` to Python, but not a count), a string (even ``"10"``), ``None``, a
    container, an integer too large for a float (``10**400``: Python's ``float()`` would raise
    OverflowError), inf and NaN.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must be a finite number, got {value!r} (a bool)")
    if isinstance(value, str):
        raise ConfigError(f"{name} must be a finite number, got {quote(value)} (a string)")
    if not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} must be a finite number, got {quote(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise ConfigError(f"{name} must be a finite number, got {quote(value)} (too large)") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a finite number, got {quote(value)}") from None
    if not math.isfinite(number):
        raise ConfigError(f"{name} must be a finite number, got {quote(value)}")
    return number


def _finite(name: str, value: Any, *, limit: Optional[float] = MAX_QUANTITY) -> float:
    """A finite number with ``|value| <= limit`` (no bound if `limit` is None)."""
    number = _number(name, value)
    if not (math.isfinite(number)):
        raise ConfigError(f"{name}={quote(value)} is not finite")
    if limit is not None and abs(number) > limit:
        raise ConfigError(f"{name}={number:g} is too large in magnitude (at most {limit:g})")
    return number


def _positive(name: str, value: Any, *, minimum: Optional[float] = None, maximum: float = MAX_QUANTITY) -> float:
    """A finite number in ``(0, maximum]``, and at least `minimum` if given."""
    number = _finite(name, value, limit=None)
    _require(number > 0.0, f"{name}={number} must be > 0")
    if minimum is not None and number < minimum:
        raise ConfigError(f"{name}={number:g} must be >= {minimum:g}")
    _require(number <= maximum, f"{name}={number:g} is too large (at most {maximum:g})")
    return number


def _non_negative(name: str, value: Any, *, maximum: float = MAX_QUANTITY) -> float:
    """A finite number in ``[0, maximum]``."""
    number = _finite(name, value, limit=None)
    _require(number >= 0.0, f"{name}={number} must be >= 0")
    _require(number <= maximum, f"{name}={number:g} is too large (at most {maximum:g})")
    return number


def _real_array(name: str, value: Any, expected: str, *, max_size: int = 9, max_depth: int = 2) -> np.ndarray:
    """Nested lists/tuples/arrays of numbers (or one number) as a float64 array.

    Elements follow :func:`_number` (no bools, numeric strings allowed) and must be finite.
    At most `max_depth` levels and `max_size` items per level are looked at, so a huge value is
    refused without being converted.

    Args:
        name: the field, for the messages (elements are named ``name[i]`` / ``name[i][j]``).
        value: the value to convert.
        expected: what the field takes, e.g. ``"a list of 3 numbers"``, for the shape message.
    """
    def walk(item: Any, label: str, depth: int) -> Any:
        if isinstance(item, np.ndarray) and item.ndim > 0:
            if item.size > max_size ** max_depth:
                raise ConfigError(f"{name}={quote(value)} must be {expected}")
            item = item.tolist()
        if isinstance(item, (list, tuple)):
            if depth >= max_depth or len(item) > max_size:
                raise ConfigError(f"{name}={quote(value)} must be {expected}")
            return [walk(x, f"{label}[{i}]", depth + 1) for i, x in enumerate(item)]
        if depth == 0 and not isinstance(item, (str, numbers.Number, np.generic, np.ndarray)):
            raise ConfigError(f"{name}={quote(value)} must be {expected}")  # a dict, None, a set, ...
        if depth == 0 and isinstance(item, str):
            try:
                return _number(label, item)  # one number (the caller checks the shape)
            except ConfigError:
                raise ConfigError(f"{name}={quote(value)} must be {expected}") from None
        number = _number(label, item)
        if not (math.isfinite(number)):
            raise ConfigError(f"{label}={quote(item)} is not finite")
        return number

    nested = walk(value, name, 0)
    try:
        array = np.asarray(nested, dtype=float)
    except ValueError:  # ragged nesting
        raise ConfigError(f"{name}={quote(value)} must be {expected}") from None
    return array
