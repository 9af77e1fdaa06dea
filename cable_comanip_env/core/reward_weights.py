"""The weights of the reward (the ``reward:`` section of a scenario), declared once.

The env's reward and :func:`cable_comanip_env.reward_wrappers.weighted_terms` both read these
weights; the terms they weigh are defined in :mod:`cable_comanip_env.task.rewards`.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass
from enum import Enum
from typing import Any, Optional, Sequence, Tuple

from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative, quote

#: Default lower edge of the tension band [N]: a cable below it is (nearly) slack.
DEFAULT_TAUT_TENSION = 0.5
#: Default upper edge of the tension band, as a fraction of the cable's breaking tension.
DEFAULT_HIGH_FRACTION = 0.5
#: The weight fields, in the order of the terms of :data:`cable_comanip_env.task.rewards.TERMS`.
WEIGHT_FIELDS: Tuple[str, ...] = ("position", "attitude", "effort", "action_rate", "tension_band", "storage")


class RewardMode(str, Enum):
    """Who gets which reward.

    ``team``: every agent receives the same reward (the load errors plus the mean over agents of
    the per-robot terms: effort, action rate, tension band).
    ``individual``: load errors are shared, each agent pays only its own per-robot terms.
    """

    TEAM = "team"
    INDIVIDUAL = "individual"


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward ``r = -sum(weight * term)`` over the terms of :mod:`~cable_comanip_env.task.rewards`.

    The defaults give the env's reward ``-(e_p + e_R + 0.01 effort)``; the other terms weigh 0.

    Attributes:
        position: on the load position error e_p [1/m].
        attitude: on the controllable attitude error e_R [1/rad].
        effort: on the squared normalised action |a|² (dimensionless).
        action_rate: on the squared change of the normalised action |a_t - a_t-1|² (dimensionless).
        tension_band: on the squared tension outside the band [1/N²].
        storage: on the storage function V of eq. (18) [1/J].
        mode: ``team`` (everyone pays the agents' mean, same reward) or ``individual`` (own terms).
        tension_band_limits: ``(t_low, t_high)`` [N] of the ``tension_band`` term; ``t_high=None``
            is ``0.5 * breaking_tension`` of each cable. Needs ``0 <= t_low < t_high``.
    """

    position: float = 1.0
    attitude: float = 1.0
    effort: float = 0.01
    action_rate: float = 0.0
    tension_band: float = 0.0
    storage: float = 0.0
    mode: RewardMode = RewardMode.TEAM
    tension_band_limits: Tuple[float, Optional[float]] = (DEFAULT_TAUT_TENSION, None)

    def __post_init__(self):
        for name in WEIGHT_FIELDS:
            value = getattr(self, name)
            if name == "tension_band" and isinstance(value, (tuple, list)):
                raise ConfigError(f"reward.tension_band={quote(value)} is the weight of the term; "
                                  "give the band as tension_band_limits=(low, high)")
            object.__setattr__(self, name, _non_negative(f"reward.{name}", value))
        try:
            object.__setattr__(self, "mode", RewardMode(self.mode))
        except (ValueError, TypeError):
            raise ConfigError(f"reward.mode={quote(self.mode)} must be one of "
                              f"{[m.value for m in RewardMode]}") from None
        object.__setattr__(self, "tension_band_limits", _band_limits(self.tension_band_limits))

    def replace(self, **changes: Any) -> "RewardWeights":
        """A validated copy with some fields changed.

        Raises:
            ConfigError: an unknown field (with a close-match hint) or an invalid value.
        """
        names = [f.name for f in dataclasses.fields(self)]
        for key in changes:
            if key not in names:
                hint = difflib.get_close_matches(str(key), names, n=1)
                raise ConfigError(f"unknown reward key {quote(str(key))}"
                                  + (f"; did you mean {hint[0]!r}?" if hint else f"; expected one of {names}"))
        return dataclasses.replace(self, **changes)

    def band(self, breaking_tension: float, cable: str) -> Tuple[float, float]:
        """The band ``(t_low, t_high)`` [N] of the ``tension_band`` term for one cable.

        Args:
            breaking_tension: the cable's breaking tension [N] (gives the default ``t_high``).
            cable: the cable's agent name, for the error message.

        Raises:
            ConfigError: ``t_low`` is not below the default ``t_high`` of that cable.
        """
        low, high = self.tension_band_limits
        if high is None:
            high = DEFAULT_HIGH_FRACTION * breaking_tension
            if not high > low:
                raise ConfigError(f"reward.tension_band_limits low={low} N is not below the default high "
                                  f"{high} N (half the breaking tension) of the {cable} cable; give high too")
        return low, high


def _band_limits(value: Any) -> Tuple[float, Optional[float]]:
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ConfigError(f"reward.tension_band_limits={quote(value)} must be (low, high) in N")
    low = _non_negative("reward.tension_band_limits low", value[0])
    if value[1] is None:
        return low, None
    high = _finite("reward.tension_band_limits high", value[1])
    if not high > low:
        raise ConfigError(f"reward.tension_band_limits=({low}, {high}) needs high > low")
    return low, high
