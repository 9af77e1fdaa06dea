"""The weights of the env's reward (the ``reward:`` section of a scenario)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from cable_comanip_env.core.validation import ConfigError, _non_negative


class RewardMode(str, Enum):
    """Who gets which reward.

    ``team``: both agents receive the same reward (load errors plus both robots' effort).
    ``individual``: load errors are shared, each agent pays only its own effort.
    """

    TEAM = "team"
    INDIVIDUAL = "individual"


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the default reward, r = -(position * e_p + attitude * e_R + effort * effort).

    Attributes:
        position: weight on the load position error e_p [1/m].
        attitude: weight on the controllable attitude error e_R [1/rad].
        effort: weight on the squared normalised action |a|^2 (dimensionless).
        mode: ``team`` (everyone's effort, same reward) or ``individual`` (own effort).
    """

    position: float = 1.0
    attitude: float = 1.0
    effort: float = 0.01
    mode: RewardMode = RewardMode.TEAM

    def __post_init__(self):
        for name in ("position", "attitude", "effort"):
            object.__setattr__(self, name, _non_negative(f"reward.{name}", getattr(self, name)))
        try:
            object.__setattr__(self, "mode", RewardMode(self.mode))
        except ValueError:
            raise ConfigError(f"reward.mode={self.mode!r} must be one of {[m.value for m in RewardMode]}") from None
