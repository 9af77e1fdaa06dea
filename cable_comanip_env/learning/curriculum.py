"""A training curriculum: easier starts and a stiffer attitude first, the scenario's own task at the end.

A hyperparameter entry's ``curriculum`` section, for instance::

    curriculum: {start_spread: [0.25, 1.0], internal_force: [3.0, 1.5], until: 0.5}

moves each named knob linearly over the fraction of the training budget, from its first value at
the start of training to its second at ``until`` (a fraction in (0, 1]), and holds the second
after. The knobs:

* ``start_spread``: a factor on every half-width of the start distribution
  (``task.initial_state``: position, roll, pitch and yaw ranges), so a start is
  ``target + spread * U(-range, range)``; 0 starts every episode at the target, 1 is the scenario's
  own distribution. Its final value must be 1.
* ``internal_force``: t_L [N] (eq. 5). Theorem 3: a larger t_L > 0 makes the target pose more
  strongly stable, so the beam forgives more. Both values must be > 0 (tension), the final one the
  scenario's own (checked against the scenario when training starts, :meth:`Curriculum.check_scenario`).

At and after ``until`` the stage is the scenario itself (:func:`stage_config` returns the scenario's
config object), so the last part of training, the periodic validation (which never uses a
curriculum) and ``compare`` all see the real task. A stage applies to new episodes only
(``set_episode_config`` of the envs, :mod:`cable_comanip_env.envs.episode_config`); the SB3
callback that applies it is :mod:`cable_comanip_env.learning.curriculum_callback`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Dict, Mapping, Optional, Tuple

from cable_comanip_env.core.params import ConfigError, EnvConfig
from cable_comanip_env.core.validation import quote

#: The keys of a ``curriculum`` section.
CURRICULUM_KEYS = ("start_spread", "internal_force", "until")
#: The knobs a curriculum may move, in the order of a stage's values.
KNOBS = ("start_spread", "internal_force")
#: The widest start distribution a curriculum may begin with, as a factor on the scenario's.
MAX_START_SPREAD = 10.0
#: The largest internal force a curriculum may use [N] (the start stretch check of the config bounds it further).
MAX_INTERNAL_FORCE = 1_000.0


@dataclass(frozen=True)
class Curriculum:
    """Linear schedules of the training task over the fraction of the budget.

    Attributes:
        start_spread: ``(first, final)`` factors on the start distribution's half-widths, final 1;
            or None (the scenario's distribution throughout).
        internal_force: ``(first, final)`` t_L [N], both > 0, final the scenario's; or None.
        until: the fraction of the budget at which every knob reaches its final value, in (0, 1].
    """

    start_spread: Optional[Tuple[float, float]] = None
    internal_force: Optional[Tuple[float, float]] = None
    until: float = 0.5

    def stage(self, fraction: float) -> Dict[str, float]:
        """The knobs' values at `fraction` of the training budget (clipped to [0, 1]):
        ``{knob: value}`` for the knobs the curriculum moves. At and after :attr:`until` each value is
        exactly its final one."""
        if not isinstance(fraction, (int, float)) or isinstance(fraction, bool) or math.isnan(fraction):
            raise ValueError(f"fraction={quote(fraction)} must be a number")
        progress = min(max(float(fraction), 0.0) / self.until, 1.0)
        values: Dict[str, float] = {}
        for name in KNOBS:
            schedule = getattr(self, name)
            if schedule is not None:
                first, final = schedule
                values[name] = final if progress >= 1.0 else first + (final - first) * progress
        return values

    def final_stage(self) -> Dict[str, float]:
        """The knobs' final values (the scenario's own task)."""
        return self.stage(1.0)

    def check_scenario(self, config: EnvConfig) -> None:
        """Refuse a curriculum whose final stage is not `config` itself, or whose first stage cannot
        be built (before anything trains).

        Raises:
            ConfigError: the curriculum moves ``internal_force`` while the scenario's ``randomization``
                draws it, the final ``internal_force`` is not the scenario's t_L, or the first stage's
                config is invalid (a start stretch beyond the cables' reach, a range beyond the bounds).
        """
        drawn = config.randomization.internal_force_range
        if self.internal_force is not None and drawn is not None:
            raise ConfigError(f"curriculum.internal_force moves t_L, but the scenario's randomization."
                              f"internal_force_range={list(drawn)} draws it for every episode: use one of the two")
        if self.internal_force is not None and self.internal_force[1] != config.task.internal_force:
            raise ConfigError(f"curriculum.internal_force ends at {self.internal_force[1]:g} N, but the scenario's "
                              f"internal force is {config.task.internal_force:g} N: the last stage must be the "
                              f"scenario's own task (end the schedule at {config.task.internal_force:g})")
        if stage_config(config, self.final_stage()) is not config:
            raise ConfigError("curriculum: the final stage must be the scenario itself")
        try:
            stage_config(config, self.stage(0.0))
        except ValueError as error:  # ConfigError is a ValueError
            raise ConfigError(f"curriculum: the first stage is not a valid scenario: {error}") from None

    def to_dict(self) -> Dict[str, Any]:
        """The section as written to a run's ``train.yaml`` (reloadable with :func:`check_curriculum`)."""
        section: Dict[str, Any] = {name: list(getattr(self, name)) for name in KNOBS if getattr(self, name) is not None}
        section["until"] = self.until
        return section


def check_curriculum(section: Any) -> Optional[Curriculum]:
    """A hyperparameter entry's ``curriculum`` section as a :class:`Curriculum` (None: no curriculum).

    Raises:
        ConfigError: not a mapping, an unknown key, no knob, a schedule that is not two finite
            numbers, a ``start_spread`` outside [0, 10] or not ending at 1, an ``internal_force``
            not > 0, ``until`` missing or outside (0, 1].
    """
    if section is None:
        return None
    if not isinstance(section, Mapping):
        raise ConfigError(f"curriculum must be a mapping of {list(CURRICULUM_KEYS)}, got {quote(section)}")
    unknown = sorted(str(key) for key in section if key not in CURRICULUM_KEYS)
    if unknown:
        raise ConfigError(f"unknown curriculum key(s) {unknown}; expected {list(CURRICULUM_KEYS)}")
    if not any(name in section for name in KNOBS):
        raise ConfigError(f"curriculum needs at least one of {list(KNOBS)}")
    if "until" not in section:
        raise ConfigError("curriculum.until is missing: the fraction of the budget (0 < until <= 1) at which the "
                          "schedules reach the scenario's own task")
    until = _number("curriculum.until", section["until"])
    if not 0.0 < until <= 1.0:
        raise ConfigError(f"curriculum.until={quote(section['until'])} must be a fraction of the budget in (0, 1]")
    spread = force = None
    if "start_spread" in section:
        spread = _pair("curriculum.start_spread", section["start_spread"])
        if not all(0.0 <= value <= MAX_START_SPREAD for value in spread):
            raise ConfigError(f"curriculum.start_spread={quote(section['start_spread'])}: factors on the start "
                              f"distribution must lie in [0, {MAX_START_SPREAD:g}]")
        if spread[1] != 1.0:
            raise ConfigError(f"curriculum.start_spread={quote(section['start_spread'])} must end at 1 (the scenario's "
                              "own start distribution)")
    if "internal_force" in section:
        force = _pair("curriculum.internal_force", section["internal_force"])
        if not all(0.0 < value <= MAX_INTERNAL_FORCE for value in force):
            raise ConfigError(f"curriculum.internal_force={quote(section['internal_force'])} [N] must be > 0 (tension, "
                              f"where Theorem 3 applies) and at most {MAX_INTERNAL_FORCE:g}")
    return Curriculum(start_spread=spread, internal_force=force, until=until)


def stage_config(config: EnvConfig, stage: Mapping[str, float]) -> EnvConfig:
    """`config` at a curriculum stage (``{knob: value}``, :meth:`Curriculum.stage`).

    The final stage (spread 1, the scenario's t_L) returns `config` itself, unchanged.

    Raises:
        ConfigError: the staged config is invalid (a range beyond the bounds, a start stretch
            beyond the cables' reach).
    """
    unknown = sorted(set(stage) - set(KNOBS))
    if unknown:
        raise ValueError(f"unknown curriculum knob(s) {unknown}; expected {list(KNOBS)}")
    task = config.task
    changes: Dict[str, Any] = {}
    spread = stage.get("start_spread", 1.0)
    if spread != 1.0:
        dist = task.initial_state
        x, y, z = dist.position_range
        changes["initial_state"] = replace(
            dist, position_range=(spread * x, spread * y, spread * z), roll_range=spread * dist.roll_range,
            pitch_range=spread * dist.pitch_range, yaw_range=spread * dist.yaw_range)
    force = stage.get("internal_force", task.internal_force)
    if force != task.internal_force:
        changes["internal_force"] = force
    if not changes:
        return config
    return replace(config, task=replace(task, **changes))


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{name}={quote(value)} must be a finite number")
    return float(value)


def _pair(name: str, value: Any) -> Tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{name}={quote(value)} must be [first, final]: two numbers")
    return _number(f"{name}[0]", value[0]), _number(f"{name}[1]", value[1])
