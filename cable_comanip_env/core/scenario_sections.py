"""Config sections beyond the plant and the task: the controller's model of the system, the
disturbances and sensor faults, and the per-episode randomisation of the plant.

* ``controller``: the system *as the controller believes it to be*. Every field is optional;
  an unset one means "the plant's value". The pre-mission commands (Theorem 1) come from this
  model, the physics from the plant, so a mismatch is a model error the admittance law must
  live with (the paper's robustness studies, tech report VI-B to VI-D).
* ``disturbances``: an external wrench on the load (constant, plus seeded random gusts),
  force-sensor bias and delay, observation delay and actuation lag.
* ``randomization``: per-episode draws of the plant's load mass, anchors and cable stiffnesses,
  and of the task's internal force, for robustness studies and domain randomisation (the
  controller's model of the plant stays as configured).

All SI units (kg, m, s, N, N m); world frame unless said otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative, _positive, _require, quote

#: The largest |t_L| a per-episode draw may reach [N] (the config's start-stretch check bounds it further).
MAX_INTERNAL_FORCE = 1_000.0

#: The agents of the paper's two-robot team (robot order; robot 0 the master).
AGENT_NAMES: Tuple[str, str] = ("master", "slave")
#: The most robots a team may have.
MAX_ROBOTS = 16
#: Largest anchor offset from the load's centre of mass [m].
MAX_ANCHOR = 1e3
#: Largest delay or lag [s].
MAX_DELAY = 10.0


def check_num_robots(value: Any) -> int:
    """`value` as a team size: a whole number (not a bool) from 2 to :data:`MAX_ROBOTS`, or a
    ConfigError naming ``num_robots``."""
    _require(isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
             and bool(2 <= value <= MAX_ROBOTS),
             f"num_robots={quote(value)} must be a whole number from 2 to {MAX_ROBOTS} (one robot cannot "
             "share a load: its cable holds it only straight below)")
    return int(value)


def agent_names(num_robots: int) -> Tuple[str, ...]:
    """The agents of a team of `num_robots` robots, in robot order: ``("master", "slave")`` for two
    (the paper's), ``("master", "slave_1", ..., "slave_{N-1}")`` for N >= 3."""
    if num_robots == 2:
        return AGENT_NAMES
    return ("master",) + tuple(f"slave_{i}" for i in range(1, num_robots))


def anchor_mapping(name: str, value: Any) -> Optional[Dict[str, Tuple[float, float, float]]]:
    """``{agent: [x, y, z]}`` anchor positions in the load frame [m] (None: unset), validated as
    numbers; which agents it must name is checked by ``EnvConfig`` (it knows the team)."""
    if value is None:
        return None
    _require(isinstance(value, Mapping) and 1 <= len(value) <= MAX_ROBOTS and all(isinstance(k, str) for k in value),
             f"{name}={quote(value)} must map each agent's name to 3 numbers [m] in the load frame")
    anchors = {}
    for agent, vector in value.items():
        _require(isinstance(vector, (list, tuple)) and len(vector) == 3,
                 f"{name}.{agent}={quote(vector)} must be 3 numbers [m]")
        x, y, z = (_finite(f"{name}.{agent}[{i}]", c, limit=MAX_ANCHOR) for i, c in enumerate(vector))
        anchors[agent] = (x, y, z)
    return anchors


def check_agent_keys(name: str, mapping: Optional[Mapping[str, Any]], agents: Tuple[str, ...]) -> None:
    """A per-agent mapping names exactly the team's agents (ConfigError naming the field)."""
    if mapping is not None:
        _require(set(mapping) == set(agents),
                 f"{name} names {sorted(mapping)}; it must name each of {list(agents)} exactly once")


# ---------------------------------------------------------------------------------- controller
@dataclass(frozen=True)
class ControllerLoad:
    """The load as the controller believes it to be (None: the plant's).

    Attributes:
        mass: believed m_L [kg].
        anchors: believed anchors ``{agent: [x, y, z]}`` in the load frame, relative to the CoM [m].
    """

    mass: Optional[float] = None
    anchors: Optional[Dict[str, Tuple[float, float, float]]] = None

    def __post_init__(self):
        if self.mass is not None:
            object.__setattr__(self, "mass", _positive("controller.load.mass", self.mass))
        object.__setattr__(self, "anchors", anchor_mapping("controller.load.anchors", self.anchors))


@dataclass(frozen=True)
class ControllerCable:
    """A cable as the controller believes it to be (None: the plant's).

    Attributes:
        stiffness: believed k_i [N/m]. rest_length: believed l0_i [m].
    """

    stiffness: Optional[float] = None
    rest_length: Optional[float] = None

    def __post_init__(self):
        if self.stiffness is not None:
            object.__setattr__(self, "stiffness", _positive("controller.cables.stiffness", self.stiffness,
                                                            minimum=1e-3))
        if self.rest_length is not None:
            object.__setattr__(self, "rest_length", _positive("controller.cables.rest_length", self.rest_length,
                                                              maximum=1e6))


@dataclass(frozen=True)
class ControllerRobot:
    """A robot as the controller believes it to be (None: the plant's).

    Attributes:
        mass: believed m_Ri [kg] (used by a robot model's inner loop, e.g. the quadrotor's
            thrust feed-forward).
    """

    mass: Optional[float] = None

    def __post_init__(self):
        if self.mass is not None:
            object.__setattr__(self, "mass", _positive("controller.robots.mass", self.mass))


def unset_per_agent(kind, count: int) -> tuple:
    """`count` unset entries of a ``controller`` per-agent section (the plant's values)."""
    return tuple(kind() for _ in range(count))


def _per_agent(kind):
    """The default: unset entries for the paper's two robots (``EnvConfig`` resizes them to its team)."""
    return field(default_factory=lambda: unset_per_agent(kind, len(AGENT_NAMES)))


@dataclass(frozen=True)
class ControllerModel:
    """The ``controller`` section: the system as the controller believes it to be.

    Example (YAML)::

        controller:
          load: {mass: 1.08}                 # believes the load 20 % heavier
          cables: {master: {rest_length: 1.05}, slave: {rest_length: 1.05}}
    """

    load: ControllerLoad = field(default_factory=ControllerLoad)
    cables: Tuple[ControllerCable, ...] = _per_agent(ControllerCable)
    robots: Tuple[ControllerRobot, ...] = _per_agent(ControllerRobot)

    def __post_init__(self):
        _require(isinstance(self.load, ControllerLoad), "controller.load must be ControllerLoad")
        for name, kind in (("cables", ControllerCable), ("robots", ControllerRobot)):
            value = getattr(self, name)
            _require(isinstance(value, tuple) and 1 <= len(value) <= MAX_ROBOTS
                     and all(isinstance(v, kind) for v in value),
                     f"controller.{name} must hold one {kind.__name__} per agent")

    @property
    def is_plant(self) -> bool:
        """True when nothing is set: the controller knows the plant exactly."""
        return (self.load == ControllerLoad() and all(c == ControllerCable() for c in self.cables)
                and all(r == ControllerRobot() for r in self.robots))


# ---------------------------------------------------------------------------------- disturbances
@dataclass(frozen=True)
class DisturbanceParams:
    """The ``disturbances`` section: external wrench on the load, sensor faults, actuation lag.

    Every random draw uses the env's generator (seeded by ``reset(seed=...)``).

    Attributes:
        load_force: constant external force on the load's CoM, world frame [N].
        load_torque: constant external torque on the load, world frame [N m].
        gust_rate: mean number of gusts per second (Poisson arrivals) [1/s]; 0: no gusts.
        gust_force: standard deviation per world axis of a gust's force on the load's CoM [N].
        gust_duration: how long a gust blows, constant force [s].
        force_bias: constant bias added to every robot's measured cable force, world frame [N].
        force_bias_std: standard deviation per axis of a per-episode random bias of each robot's
            measured cable force [N].
        force_delay: the measured cable force is this old [s] (a whole number of control periods).
        observation_delay: the measured blocks of an observation (position, velocity, cable
            force) are this old [s] (a whole number of control periods); adds to ``force_delay``.
        actuation_lag: time constant of a first-order lag between the commanded and the applied
            acceleration [s]; 0: none.
    """

    load_force: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    load_torque: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_rate: float = 0.0
    gust_force: float = 0.0
    gust_duration: float = 0.5
    force_bias: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_bias_std: float = 0.0
    force_delay: float = 0.0
    observation_delay: float = 0.0
    actuation_lag: float = 0.0

    def __post_init__(self):
        for name in ("load_force", "load_torque", "force_bias"):
            value = getattr(self, name)
            _require(isinstance(value, (list, tuple)) and len(value) == 3,
                     f"disturbances.{name}={quote(value)} must be 3 numbers")
            object.__setattr__(self, name, tuple(_finite(f"disturbances.{name}[{i}]", x, limit=1e6)
                                                 for i, x in enumerate(value)))
        object.__setattr__(self, "gust_rate", _non_negative("disturbances.gust_rate", self.gust_rate, maximum=1e3))
        object.__setattr__(self, "gust_force", _non_negative("disturbances.gust_force", self.gust_force,
                                                             maximum=1e6))
        object.__setattr__(self, "gust_duration", _positive("disturbances.gust_duration", self.gust_duration,
                                                            maximum=MAX_DELAY))
        object.__setattr__(self, "force_bias_std", _non_negative("disturbances.force_bias_std",
                                                                 self.force_bias_std, maximum=1e6))
        for name in ("force_delay", "observation_delay", "actuation_lag"):
            object.__setattr__(self, name, _non_negative(f"disturbances.{name}", getattr(self, name),
                                                         maximum=MAX_DELAY))

    def delay_steps(self, name: str, control_period: float) -> int:
        """A delay field as a whole number of control periods.

        Raises:
            ConfigError: the delay is not a whole multiple of the control period.
        """
        delay = getattr(self, name)
        steps = round(delay / control_period)
        if abs(steps * control_period - delay) > 1e-9 * max(1.0, delay):
            raise ConfigError(f"disturbances.{name}={delay:g} s is not a whole multiple of "
                              f"task.control_period={control_period:g} s")
        return int(steps)


@dataclass(frozen=True)
class RandomizationParams:
    """The ``randomization`` section: the plant, and the task's internal force, drawn anew at every
    reset (uniformly).

    Attributes:
        load_mass: relative half-width: m_L is drawn from m_L (1 + U(-x, x)); x < 1. The load's
            inertia scales with it.
        anchors: half-width per load-frame component of each anchor's offset [m].
        stiffness: relative half-width: each k_i from k_i (1 + U(-x, x)); x < 1.
        internal_force_range: ``[low, high]`` [N]: the episode's t_L (``task.internal_force``, eq. 5) drawn
            from U(low, high), so its target equilibrium, its pre-mission commands and V are those
            of the drawn t_L; None: the task's own t_L in every episode.
    """

    load_mass: float = 0.0
    anchors: float = 0.0
    stiffness: float = 0.0
    internal_force_range: Optional[Tuple[float, float]] = None

    def __post_init__(self):
        for name in ("load_mass", "stiffness"):
            value = _non_negative(f"randomization.{name}", getattr(self, name))
            _require(value < 1.0, f"randomization.{name}={value:g} must be below 1 (a relative half-width)")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "anchors", _non_negative("randomization.anchors", self.anchors, maximum=1.0))
        if self.internal_force_range is not None:
            bounds: Any = self.internal_force_range
            _require(isinstance(bounds, (list, tuple)) and len(bounds) == 2,
                     f"randomization.internal_force_range={quote(bounds)} must be [low, high]: two numbers [N]")
            low = _finite("randomization.internal_force_range[0]", bounds[0], limit=MAX_INTERNAL_FORCE)
            high = _finite("randomization.internal_force_range[1]", bounds[1], limit=MAX_INTERNAL_FORCE)
            _require(low <= high, f"randomization.internal_force_range={quote(bounds)}: low must not exceed high")
            object.__setattr__(self, "internal_force_range", (low, high))

    @property
    def enabled(self) -> bool:
        """The plant is drawn per episode (load mass, anchors or stiffness; not the internal force)."""
        return self.load_mass > 0 or self.anchors > 0 or self.stiffness > 0

    @property
    def draws_internal_force(self) -> bool:
        """Each episode draws its own t_L (:attr:`internal_force_range`)."""
        return self.internal_force_range is not None
