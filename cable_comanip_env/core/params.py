"""Typed, frozen parameters of the system and the task.

Every physical object has one dataclass: the load, a cable, a robot, the admittance gains of a
robot; plus the task (target, internal force, timing, limits) and the reward weights.
`EnvConfig` bundles them. Defaults are Table I of Tognon et al., RA-L 2018 (see
``../shared/MODEL.md``). All quantities are SI: m, kg, s, N, rad.

Agents are indexed ``0 = "master"`` (robot 1 of the paper) and ``1 = "slave"`` (robot 2).
Per-agent parameters are stored as ``(master, slave)`` tuples.

The dataclasses validate themselves in ``__post_init__``; YAML loading, strict key checking and
overrides live in :mod:`cable_comanip_env.config`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

from cable_comanip_env.core.reward_weights import RewardWeights
from cable_comanip_env.core.validation import ConfigError, _finite, _non_negative, _positive, _require

AGENTS: Tuple[str, str] = ("master", "slave")
GRAVITY = 9.81  # m/s^2, along -z of the world frame

Vector3 = Tuple[float, float, float]
Matrix3 = Tuple[Vector3, Vector3, Vector3]


def _vector3(name: str, value) -> Vector3:
    array = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    _require(array is not None and array.shape == (3,), f"{name}={value!r} must be a list of 3 numbers")
    _require(bool(np.all(np.isfinite(array))), f"{name}={value!r} must be finite")
    return tuple(float(x) for x in array)  # type: ignore[return-value]


def _positive_vector3(name: str, value) -> Vector3:
    vector = _vector3(name, value)
    _require(all(x > 0 for x in vector), f"{name}={list(vector)} must be > 0 on every axis")
    return vector


def _matrix3(name: str, value) -> Matrix3:
    """A 3x3 gain from a scalar (times identity), a 3-vector (diagonal) or a 3x3 nested list."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be a scalar, 3 numbers or a 3x3 matrix") from None
    if array.ndim == 0:
        array = float(array) * np.eye(3)
    elif array.shape == (3,):
        array = np.diag(array)
    _require(array.shape == (3, 3), f"{name}={value!r} must be a scalar, 3 numbers or a 3x3 matrix")
    _require(bool(np.all(np.isfinite(array))), f"{name}={value!r} must be finite")
    _require(np.allclose(array, array.T, rtol=0.0, atol=1e-12), f"{name}={array.tolist()} must be symmetric")
    return tuple(tuple(float(x) for x in row) for row in array)  # type: ignore[return-value]


def _min_eigenvalue(matrix: Matrix3) -> float:
    return float(np.linalg.eigvalsh(np.asarray(matrix)).min())


@dataclass(frozen=True)
class LoadParams:
    """The beam carried by the two cables.

    Attributes:
        mass: m_L [kg].
        inertia: diagonal of J_L in the load frame F_L [kg m^2]; x_L is along the beam.
        anchor_offset: d [m]; the anchors are at Lb_1 = [d, 0, 0] (master) and
            Lb_2 = [-d, 0, 0] (slave) in F_L (Assumption 1: CoM at the midpoint).
        angular_damping: B_L [N m s/rad], isotropic viscous torque -B_L w_L on the load.
        radius: visual/collision radius of the beam [m], used for the robot-beam clearance.
    """

    mass: float = 0.900
    inertia: Vector3 = (0.112, 5.681, 5.681)
    anchor_offset: float = 0.433
    # B_L is not given in the paper. A small value keeps the roll motion (never controllable,
    # Theorem 2) from ringing forever while leaving the pitch/yaw dynamics essentially the
    # paper's: 0.01 N m s/rad against J_L,yy = 5.681 kg m^2 is a decay time of ~570 s.
    angular_damping: float = 0.01
    radius: float = 0.02

    def __post_init__(self):
        object.__setattr__(self, "mass", _positive("load.mass", self.mass))
        inertia = _positive_vector3("load.inertia", self.inertia)
        a, b, c = inertia
        _require(a + b >= c and b + c >= a and a + c >= b,
                 f"load.inertia={list(inertia)} violates the triangle inequality of a rigid body")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "anchor_offset", _positive("load.anchor_offset", self.anchor_offset))
        object.__setattr__(self, "angular_damping", _non_negative("load.angular_damping", self.angular_damping))
        object.__setattr__(self, "radius", _positive("load.radius", self.radius))

    @property
    def anchors_body(self) -> np.ndarray:
        """Anchor positions Lb_i in F_L, shape (2, 3) [m], rows (master, slave)."""
        d = self.anchor_offset
        return np.array([[d, 0.0, 0.0], [-d, 0.0, 0.0]])


@dataclass(frozen=True)
class CableParams:
    """One massless unilateral elastic cable, eq. (1).

    Attributes:
        stiffness: k_i [N/m].
        rest_length: l0_i [m].
        breaking_tension: tension above which the episode terminates [N].
    """

    stiffness: float = 20.0
    rest_length: float = 1.0
    breaking_tension: float = 40.0

    def __post_init__(self):
        object.__setattr__(self, "stiffness", _positive("cable.stiffness", self.stiffness))
        object.__setattr__(self, "rest_length", _positive("cable.rest_length", self.rest_length))
        object.__setattr__(self, "breaking_tension", _positive("cable.breaking_tension", self.breaking_tension))


@dataclass(frozen=True)
class RobotParams:
    """One aerial robot.

    In the default (ideal position-controlled) model the robot is the double integrator of
    eq. (2); `mass` and `inertia` are the airframe's and are kept for the quadrotor model.

    Attributes:
        mass: m_Ri [kg] (Table I), not used by the double-integrator model.
        inertia: diagonal of J_Ri [kg m^2], not used by the double-integrator model.
        max_acceleration: commanded-acceleration limit per axis [m/s^2]; an action of +-1
            commands +-max_acceleration.
        radius: robot radius for clearances and drawing [m].
    """

    mass: float = 1.0
    inertia: Vector3 = (0.015, 0.015, 0.015)
    max_acceleration: float = 10.0
    radius: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "mass", _positive("robot.mass", self.mass))
        object.__setattr__(self, "inertia", _positive_vector3("robot.inertia", self.inertia))
        object.__setattr__(self, "max_acceleration", _positive("robot.max_acceleration", self.max_acceleration))
        object.__setattr__(self, "radius", _positive("robot.radius", self.radius))


@dataclass(frozen=True)
class AdmittanceGains:
    """Gains of one robot's admittance controller, eq. (3).

    Each gain may be given as a scalar (times I3), three numbers (diagonal) or a 3x3 matrix;
    it is stored as a symmetric 3x3 tuple.

    Attributes:
        inertia: M_Ai, virtual inertia [kg], positive definite.
        damping: B_Ai, virtual damping [N s/m], positive definite.
        stiffness: K_Ai, virtual stiffness [N/m], positive definite for the master,
            zero (or positive definite) for the slave.
    """

    inertia: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    damping: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    stiffness: Matrix3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self):
        for name in ("inertia", "damping", "stiffness"):
            object.__setattr__(self, name, _matrix3(f"gains.{name}", getattr(self, name)))
        _require(_min_eigenvalue(self.inertia) > 0, f"gains.inertia={self.inertia} is not positive definite")
        _require(_min_eigenvalue(self.damping) > 0, f"gains.damping={self.damping} is not positive definite")
        _require(_min_eigenvalue(self.stiffness) >= 0,
                 f"gains.stiffness={self.stiffness} is not positive semi-definite")

    @property
    def is_zero_stiffness(self) -> bool:
        return not np.any(np.asarray(self.stiffness))


def _default_gains() -> Tuple[AdmittanceGains, AdmittanceGains]:
    return (AdmittanceGains(inertia=3.0, damping=18.0, stiffness=15.0),
            AdmittanceGains(inertia=0.5, damping=1.3, stiffness=0.0))


@dataclass(frozen=True)
class InitialStateParams:
    """Distribution of the initial state, drawn uniformly around the target.

    The load position is target + U(-position_range, position_range) per axis; roll, pitch and
    yaw are target + U(-range, range). The robots start at rest at the static equilibrium
    positions (Theorem 1) of the drawn load pose with the configured internal force, so the
    cables are taut.

    Attributes:
        position_range: half-width per axis [m].
        roll_range, pitch_range, yaw_range: half-widths [rad].
    """

    position_range: Vector3 = (0.3, 0.3, 0.3)
    roll_range: float = 0.0
    pitch_range: float = 0.3
    yaw_range: float = 0.5

    def __post_init__(self):
        position_range = _vector3("task.initial_state.position_range", self.position_range)
        _require(all(r >= 0 for r in position_range),
                 f"task.initial_state.position_range={list(position_range)} must be >= 0")
        object.__setattr__(self, "position_range", position_range)
        for name in ("roll_range", "pitch_range", "yaw_range"):
            object.__setattr__(self, name, _non_negative(f"task.initial_state.{name}", getattr(self, name)))


@dataclass(frozen=True)
class ObservationNoise:
    """Zero-mean Gaussian noise on the measurements (tech report VI-A uses 0.005, 0.01, 0.01).

    Attributes:
        position: standard deviation on the robot's own position [m].
        velocity: standard deviation on the robot's own velocity [m/s].
        force: standard deviation on the measured cable force [N].
    """

    position: float = 0.0
    velocity: float = 0.0
    force: float = 0.0

    def __post_init__(self):
        for name in ("position", "velocity", "force"):
            object.__setattr__(self, name, _non_negative(f"task.observation_noise.{name}", getattr(self, name)))

    @property
    def enabled(self) -> bool:
        return self.position > 0 or self.velocity > 0 or self.force > 0


@dataclass(frozen=True)
class TaskParams:
    """The regulation task, its timing and its safety limits.

    Attributes:
        target_position: p̄_L, desired load CoM position, world frame [m].
        target_rpy: desired load roll, pitch, yaw [rad]; R̄_L = Rz(yaw) Ry(pitch) Rx(roll).
        internal_force: t_L of eq. (5) [N]; > 0 tension, < 0 compression.
        initial_state: distribution of the initial state.
        time_limit: episode length [s]; reaching it truncates the episode.
        physics_step: MuJoCo time step [s].
        control_period: time between two actions [s]; a whole multiple of physics_step.
        workspace_low, workspace_high: box the load CoM must stay in, world frame [m].
        max_speed: a robot or the load faster than this terminates the episode [m/s].
        max_angular_speed: the load turning faster than this terminates the episode [rad/s].
        robot_clearance: minimum gap between the two robots' spheres (centre distance minus both
            radii) [m].
        beam_clearance: minimum gap between a robot's sphere and the beam's surface [m].
        success_position_tolerance: load position error counted as success [m].
        success_attitude_tolerance: controllable attitude error counted as success [rad].
        slave_knows_target_position: if true, the slave's pre-mission command also holds its
            own equilibrium position p̄_R2 (the paper's slave does not know it).
        observation_noise: measurement noise on the local observations.
    """

    target_position: Vector3 = (0.3, 0.3, 0.2)
    target_rpy: Vector3 = (0.0, math.pi / 8, math.pi / 7)
    internal_force: float = 1.5
    initial_state: InitialStateParams = field(default_factory=InitialStateParams)
    time_limit: float = 40.0
    physics_step: float = 0.002
    control_period: float = 0.02
    workspace_low: Vector3 = (-5.0, -5.0, -5.0)
    workspace_high: Vector3 = (5.0, 5.0, 5.0)
    max_speed: float = 10.0
    max_angular_speed: float = 20.0
    # Point robots by default: with t_L = -1 the paper's robots pass within 0.26 m of each other
    # (compression pulls them together), so a realistic airframe clearance would end those
    # runs. Set it to your airframe's size to study collisions.
    robot_clearance: float = 0.0
    beam_clearance: float = 0.05
    success_position_tolerance: float = 0.02
    success_attitude_tolerance: float = math.radians(5.0)
    slave_knows_target_position: bool = False
    observation_noise: ObservationNoise = field(default_factory=ObservationNoise)

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("target_position", _vector3("task.target_position", self.target_position))
        set_("target_rpy", _vector3("task.target_rpy", self.target_rpy))
        set_("internal_force", _finite("task.internal_force", self.internal_force))
        set_("time_limit", _positive("task.time_limit", self.time_limit))
        set_("physics_step", _positive("task.physics_step", self.physics_step))
        set_("control_period", _positive("task.control_period", self.control_period))
        ratio = self.control_period / self.physics_step
        _require(abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1,
                 f"task.control_period={self.control_period} is not a whole multiple of "
                 f"task.physics_step={self.physics_step} (ratio {ratio:.6g})")
        _require(self.time_limit >= self.control_period,
                 f"task.time_limit={self.time_limit} is shorter than task.control_period={self.control_period}")
        set_("workspace_low", _vector3("task.workspace_low", self.workspace_low))
        set_("workspace_high", _vector3("task.workspace_high", self.workspace_high))
        _require(all(lo < hi for lo, hi in zip(self.workspace_low, self.workspace_high)),
                 f"task.workspace_low={list(self.workspace_low)} must be below "
                 f"task.workspace_high={list(self.workspace_high)} on every axis")
        _require(all(lo < p < hi for lo, p, hi in zip(self.workspace_low, self.target_position, self.workspace_high)),
                 f"task.target_position={list(self.target_position)} is outside the workspace")
        set_("max_speed", _positive("task.max_speed", self.max_speed))
        set_("max_angular_speed", _positive("task.max_angular_speed", self.max_angular_speed))
        set_("robot_clearance", _non_negative("task.robot_clearance", self.robot_clearance))
        set_("beam_clearance", _non_negative("task.beam_clearance", self.beam_clearance))
        for name in ("success_position_tolerance", "success_attitude_tolerance"):
            set_(name, _positive(f"task.{name}", getattr(self, name)))
        _require(isinstance(self.slave_knows_target_position, bool),
                 f"task.slave_knows_target_position={self.slave_knows_target_position!r} must be true or false")
        _require(isinstance(self.initial_state, InitialStateParams), "task.initial_state must be InitialStateParams")
        _require(isinstance(self.observation_noise, ObservationNoise),
                 "task.observation_noise must be ObservationNoise")

    @property
    def frame_skip(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period / self.physics_step))

    @property
    def max_episode_steps(self) -> int:
        """Control steps until the time limit truncates the episode."""
        return int(math.ceil(self.time_limit / self.control_period - 1e-9))


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines a scenario. Per-agent tuples are ordered (master, slave)."""

    load: LoadParams = field(default_factory=LoadParams)
    cables: Tuple[CableParams, CableParams] = (CableParams(), CableParams())
    robots: Tuple[RobotParams, RobotParams] = (RobotParams(mass=1.02), RobotParams(mass=0.993))
    gains: Tuple[AdmittanceGains, AdmittanceGains] = field(default_factory=_default_gains)
    task: TaskParams = field(default_factory=TaskParams)
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        for name, cls in (("cables", CableParams), ("robots", RobotParams), ("gains", AdmittanceGains)):
            value = getattr(self, name)
            _require(isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, cls) for v in value),
                     f"{name} must be a (master, slave) pair of {cls.__name__}")
        master_gains = self.gains[0]
        _require(_min_eigenvalue(master_gains.stiffness) > 0,
                 f"gains.master.stiffness={master_gains.stiffness} must be positive definite "
                 "(the master alone steers the load's position)")

    @property
    def agents(self) -> Tuple[str, ...]:
        """The agent names in robot order; robot 0 is the master (today ``("master", "slave")``)."""
        return AGENTS

    def replace(self, **changes) -> "EnvConfig":
        """A copy with some top-level sections replaced (validated again)."""
        return dataclasses.replace(self, **changes)
