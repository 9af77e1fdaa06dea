"""Validation helpers shared by the config dataclasses: one error type, one way to check a number."""

from __future__ import annotations

import math


class ConfigError(ValueError):
    """A configuration value or key is invalid. The message names the field."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number") from None
    _require(math.isfinite(value), f"{name}={value} is not finite")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    _require(value > 0.0, f"{name}={value} must be > 0")
    return value


def _non_negative(name: str, value: float) -> float:
    value = _finite(name, value)
    _require(value >= 0.0, f"{name}={value} must be >= 0")
    return value
