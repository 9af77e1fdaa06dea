"""Typed, frozen parameters of the system and the task.

Every physical object has one dataclass: the load, a cable, a robot, the admittance gains of a
robot; plus the task (target, internal force, timing, limits) and the reward weights.
`EnvConfig` bundles them. Defaults are Table I of Tognon, Gabellieri, Pallottino, Franchi,
"Aerial Co-Manipulation with Cables: The Role of Internal Force for Equilibria, Stability, and
Passivity", IEEE RA-L 3(3), 2018. All quantities are SI: m, kg, s, N, rad.

Agents are named in robot order by :attr:`EnvConfig.agents`: robot 0 is ``"master"`` (robot 1
of the paper), robot 1 is ``"slave"`` (robot 2); a team of N >= 3 (``num_robots``) is
``"master", "slave_1", ..., "slave_{N-1}"``. Per-agent parameters are stored as tuples in that
order.

The dataclasses validate themselves in ``__post_init__`` (rules in
:mod:`cable_comanip_env.core.validation`: real numbers only, no bools, finite); YAML loading,
strict key checking and overrides live in :mod:`cable_comanip_env.core.config`.

Every quantity is bounded so that no product in the model, its MuJoCo simulation or the
admittance law eq. (3) overflows for anything accepted: magnitudes at most 1e9 (SI) unless a
tighter bound below applies (positions 1e4 m, lengths 1e6 m, episodes 1e6 s, gains 1e6), a few
quantities that divide have a lower bound (the physics step, a cable's stiffness, a robot's
acceleration limit, the virtual inertia's eigenvalues), and the physics step must be within the
cables' stability limit (:func:`max_stable_physics_step`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.airframes import (
    AIRFRAMES,
    DEFAULT_AIRFRAME,
    LAYOUTS,
    ROTOR_FIELDS,
    Airframe,
    resolve_airframe,
)
from cable_comanip_env.core.constants import GRAVITY
from cable_comanip_env.core.reward_weights import RewardWeights
from cable_comanip_env.core.scenario_sections import (
    AGENT_NAMES,
    ControllerCable,
    ControllerModel,
    ControllerRobot,
    DisturbanceParams,
    RandomizationParams,
    agent_names,
    anchor_mapping,
    check_agent_keys,
    check_num_robots,
    unset_per_agent,
)
from cable_comanip_env.core.frames import rotation_from_rpy
from cable_comanip_env.core.team_statics import (SHAPES, SlackCableError, TeamGeometryError, check_geometry, check_taut,
                                                 desired_cable_forces, regular_polygon_anchors)
from cable_comanip_env.core.validation import (
    MAX_QUANTITY,
    ConfigError,  # noqa: F401  (re-exported: `from cable_comanip_env.core.params import ConfigError`)
    _finite,
    _non_negative,
    _positive,
    _real_array,
    _require,
    quote,
)

#: The agents of the default (the paper's) two-robot team.
AGENTS: Tuple[str, str] = AGENT_NAMES

#: Largest coordinate of a position, target or workspace bound [m].
MAX_POSITION = 1e4
#: Largest length [m]: rest lengths, the anchor offset, radii, clearances and a cable's reach at
#: breaking (rest length + breaking tension / stiffness). With :data:`MAX_POSITION` this keeps
#: every body far inside MuJoCo's bound of 1e10 on positions (beyond it MuJoCo resets the state).
MAX_LENGTH = 1e6
#: Largest magnitude of an angle or an angle range [rad] (anything beyond is a unit mistake).
MAX_ANGLE = 1e3
#: Longest episode [s].
MAX_TIME_LIMIT = 1e6
#: Longest episode in control steps.
MAX_EPISODE_STEPS = 10**8
#: Longest physics step with quadrotor robots [s]: half the inverse bandwidth of their attitude
#: loop (40 rad/s, :data:`cable_comanip_env.sim.robots.quadrotor.ATTITUDE_BANDWIDTH`), which runs
#: explicitly once per physics step and loses stability near 25 ms.
QUADROTOR_MAX_PHYSICS_STEP = 0.0125
#: Smallest physics step [s].
MIN_PHYSICS_STEP = 1e-6
#: Most physics steps per control period.
MAX_FRAME_SKIP = 100_000
#: Largest magnitude of an admittance gain entry (M_A, B_A, K_A) [SI].
MAX_GAIN = 1e6
#: Smallest eigenvalue of the virtual inertia M_A [kg]: bounds |M_A^-1| by 1e6.
MIN_VIRTUAL_INERTIA = 1e-6
#: Smallest cable stiffness [N/m]: bounds the stretch at breaking tension (and the observation space).
MIN_CABLE_STIFFNESS = 1e-3
#: Smallest acceleration limit of a robot [m/s^2]: the action is the acceleration divided by it.
MIN_ACCELERATION_LIMIT = 1e-3
#: Fraction of semi-implicit Euler's stability limit 2/omega that a physics step may use.
STABILITY_SAFETY_FACTOR = 0.5

Vector3 = Tuple[float, float, float]
Matrix3 = Tuple[Vector3, Vector3, Vector3]


def _vector3(name: str, value: Any, limit: float = MAX_QUANTITY) -> Vector3:
    """Three finite numbers, each at most `limit` in magnitude."""
    array = _real_array(name, value, "a list of 3 numbers", max_size=3, max_depth=1)
    if not (array.shape == (3,)):
        raise ConfigError(f"{name}={quote(value)} must be a list of 3 numbers")
    if not (bool(np.all(np.abs(array) <= limit))):
        raise ConfigError(f"{name}={quote(value)} is too large (at most {limit:g} per axis)")
    return (float(array[0]), float(array[1]), float(array[2]))


def _positive_vector3(name: str, value: Any) -> Vector3:
    vector = _vector3(name, value)
    _require(all(x > 0 for x in vector), f"{name}={list(vector)} must be > 0 on every axis")
    return vector


def _matrix3(name: str, value: Any) -> Matrix3:
    """A 3x3 gain from a scalar (times identity), a 3-vector (diagonal) or a 3x3 nested list."""
    expected = "a scalar, 3 numbers or a 3x3 matrix"
    array = _real_array(name, value, expected, max_size=3, max_depth=2)
    if array.ndim == 0:
        array = float(array) * np.eye(3)
    elif array.shape == (3,):
        array = np.diag(array)
    if not (array.shape == (3, 3)):
        raise ConfigError(f"{name}={quote(value)} must be {expected}")
    _require(bool(np.all(np.abs(array) <= MAX_GAIN)),
             f"{name}={quote(value)} is too large (entries at most {MAX_GAIN:g})")
    if not (np.allclose(array, array.T, rtol=0.0, atol=1e-12)):
        raise ConfigError(f"{name}={quote(array.tolist())} must be symmetric")
    rows = [(float(r[0]), float(r[1]), float(r[2])) for r in array]
    return (rows[0], rows[1], rows[2])


def _min_eigenvalue(matrix: Matrix3) -> float:
    return float(np.linalg.eigvalsh(np.asarray(matrix)).min())


@dataclass(frozen=True)
class LoadParams:
    """The load the cables carry: the paper's beam (the default), a plate or a point mass.

    Attributes:
        shape: ``"beam"`` (a rigid beam with its anchors on its axis, x_L; the paper's load),
            ``"plate"`` (a rigid body with N >= 3 anchors not on one line; full 6-DoF attitude)
            or ``"point"`` (a point mass, every cable attached at its centre; no attitude terms).
        mass: m_L [kg].
        inertia: diagonal of J_L in the load frame F_L [kg m^2]; None: the shape's default
            (:func:`default_load_inertia`: Table I's beam, a uniform disc plate of radius
            ``anchor_offset`` and thickness 2 ``radius``, a uniform sphere of ``radius``).
        anchor_offset: d [m]. Beam: the anchors are at Lb_1 = [d, 0, 0] (master) and
            Lb_2 = [-d, 0, 0] (slave) in F_L (Assumption 1: CoM at the midpoint), N >= 3 anchors
            evenly spaced from +d e1 to -d e1. Plate: the circumradius of the regular polygon of
            anchors in its top face (z_L = ``radius``), robot 0 on +x_L. Unused by a point.
        anchors: the anchors in F_L relative to the CoM, ``{agent: [x, y, z]}`` [m], for 3-D
            anchors or a CoM offset (for the two-robot beam Assumption 1 then does not hold);
            None: the shape's default above.
        angular_damping: B_L [N m s/rad], isotropic viscous torque -B_L w_L on the load.
        radius: the beam's radius, the plate's half-thickness or the point load's radius [m],
            drawn and used for the robot-load clearance.
    """

    mass: float = 0.900
    inertia: Vector3 = None  # type: ignore[assignment]  # None: the shape's default, resolved on construction
    anchor_offset: float = 0.433
    # B_L is not given in the paper. A small value keeps the roll motion (never controllable,
    # Theorem 2) from ringing forever while leaving the pitch/yaw dynamics essentially the
    # paper's: 0.01 N m s/rad against J_L,yy = 5.681 kg m^2 is a decay time of ~570 s.
    angular_damping: float = 0.01
    radius: float = 0.02
    anchors: Optional[Dict[str, Vector3]] = None
    shape: str = "beam"

    def __post_init__(self):
        _require(isinstance(self.shape, str) and self.shape in SHAPES,
                 f"load.shape={quote(self.shape)} must be one of {list(SHAPES)}")
        object.__setattr__(self, "mass", _positive("load.mass", self.mass))
        object.__setattr__(self, "anchors", anchor_mapping("load.anchors", self.anchors))
        object.__setattr__(self, "anchor_offset",
                           _positive("load.anchor_offset", self.anchor_offset, maximum=MAX_LENGTH))
        object.__setattr__(self, "radius", _positive("load.radius", self.radius, maximum=MAX_LENGTH))
        if self.inertia is None:
            object.__setattr__(self, "inertia", default_load_inertia(self.shape, self.mass, self.anchor_offset,
                                                                     self.radius))
        inertia = _positive_vector3("load.inertia", self.inertia)
        a, b, c = inertia
        _require(a + b >= c and b + c >= a and a + c >= b,
                 f"load.inertia={quote(list(inertia))} violates the triangle inequality of a rigid body")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "angular_damping", _non_negative("load.angular_damping", self.angular_damping))

    def anchors_for(self, agents: Sequence[str]) -> np.ndarray:
        """Anchor positions Lb_i in F_L relative to the CoM, shape (N, 3) [m], rows in the order of
        `agents` (the team's; ``EnvConfig.anchors_body`` is this for the config's agents)."""
        if self.anchors is not None:
            return np.array([self.anchors[agent] for agent in agents], dtype=float)
        return default_anchors(self.shape, len(agents), self.anchor_offset, self.radius)


#: Table I's beam inertia [kg m^2] (x_L along the beam).
BEAM_INERTIA: Vector3 = (0.112, 5.681, 5.681)


def default_load_inertia(shape: str, mass: float, anchor_offset: float, radius: float) -> Vector3:
    """The diagonal of J_L [kg m^2] a load of `shape` gets unless ``load.inertia`` is given: the
    beam's of Table I; a plate's of a uniform disc of radius `anchor_offset` [m] and thickness
    2 `radius` [m] (J_xx = J_yy = m (3 r^2 + t^2) / 12, J_zz = m r^2 / 2); a point's of a uniform
    sphere of `radius` (2/5 m r^2 per axis; it only keeps the free joint's rotation well posed)."""
    if shape == "beam":
        return BEAM_INERTIA
    if shape == "plate":
        side = mass * (3.0 * anchor_offset ** 2 + (2.0 * radius) ** 2) / 12.0
        return (side, side, 0.5 * mass * anchor_offset ** 2)
    sphere = 0.4 * mass * radius ** 2
    return (sphere, sphere, sphere)


def default_anchors(shape: str, count: int, anchor_offset: float, radius: float) -> np.ndarray:
    """The default anchors of `count` cables on a load of `shape`, (N, 3) [m], load frame: a beam's
    evenly spaced from +d e1 to -d e1 (the paper's +-d e1 for two, exactly), a plate's at the
    vertices of a regular polygon of circumradius d in its top face z = `radius`
    (:func:`~cable_comanip_env.core.team_statics.regular_polygon_anchors`), a point's all zero."""
    d = anchor_offset
    if shape == "beam":
        if count == 2:
            return np.array([[d, 0.0, 0.0], [-d, 0.0, 0.0]])
        return np.stack([np.linspace(d, -d, count), np.zeros(count), np.zeros(count)], axis=1)
    if shape == "plate":
        return regular_polygon_anchors(count, d, radius)
    return np.zeros((count, 3))


@dataclass(frozen=True)
class CableParams:
    """One massless unilateral elastic cable, eq. (1).

    Attributes:
        stiffness: k_i [N/m], at least 1e-3 (see also :func:`max_stable_physics_step`).
        rest_length: l0_i [m].
        breaking_tension: tension above which the episode terminates [N].

    Lengths are at most 1e6 m, and so is the reach ``rest_length + breaking_tension / stiffness``.
    """

    stiffness: float = 20.0
    rest_length: float = 1.0
    breaking_tension: float = 40.0

    def __post_init__(self):
        object.__setattr__(self, "stiffness",
                           _positive("cable.stiffness", self.stiffness, minimum=MIN_CABLE_STIFFNESS))
        object.__setattr__(self, "rest_length", _positive("cable.rest_length", self.rest_length, maximum=MAX_LENGTH))
        object.__setattr__(self, "breaking_tension", _positive("cable.breaking_tension", self.breaking_tension))
        _require(self.reach <= MAX_LENGTH,
                 f"cable reach rest_length + breaking_tension / stiffness = {self.reach:.3g} m is too long "
                 f"(at most {MAX_LENGTH:g} m)")

    @property
    def reach(self) -> float:
        """How far the robot can be from its anchor before the cable breaks [m]."""
        return self.rest_length + self.breaking_tension / self.stiffness


#: The quadrotor's default thrust limit as a multiple of its weight, the default airframe's
#: (T_max = 4 m g, about 40 N for Table I, each rotor m g): a hover at the paper's equilibrium
#: needs 1.4-1.5 m g, and 4 m g leaves room for the accelerations the admittance baseline commands.
DEFAULT_THRUST_TO_WEIGHT = AIRFRAMES[DEFAULT_AIRFRAME].thrust_to_weight
#: The largest thrust-to-weight ratio a robot may have.
MAX_THRUST_TO_WEIGHT = 100.0
#: The longest motor time constant [s] (a motor slower than the 40 rad/s attitude loop cannot fly it).
MAX_MOTOR_TIME_CONSTANT = 1.0


@dataclass(frozen=True)
class RobotParams:
    """One aerial robot.

    In the default (ideal position-controlled) model the robot is the double integrator of
    eq. (2); `mass` and `inertia` are the airframe's and are kept for the quadrotor model, and so
    are the rotor-level fields from `airframe` on (:mod:`cable_comanip_env.core.airframes`).

    Attributes:
        mass: m_Ri [kg] (Table I), not used by the double-integrator model.
        inertia: diagonal of J_Ri [kg m^2], not used by the double-integrator model.
        max_acceleration: commanded-acceleration limit per axis [m/s^2], at least 1e-3; an
            action of +-1 commands +-max_acceleration.
        radius: robot radius for clearances and drawing [m].
        airframe: the quadrotor's preset (:data:`~cable_comanip_env.core.airframes.AIRFRAMES`:
            ``"paper"``, ``"paper_fig8"``, ``"hummingbird"``); the rotor fields below left at None
            take its values (:attr:`rotors` resolves them).
        thrust_to_weight: the quadrotor's thrust limit T_max = thrust_to_weight m_Ri g, all four
            rotors together, each rotor clamped to [0, T_max / 4] (>= 1: it must hover; at most
            100); lower values make the thrust limit part of the experiment
            (:mod:`cable_comanip_env.core.thrust_limits`).
        layout: ``"x"`` or ``"+"``. arm_length: a rotor's distance from the CoM [m].
        torque_coefficient: reaction torque about body z per newton of rotor thrust [m] (> 0).
        motor_time_constant_up, motor_time_constant_down: first-order motor time constants for a
            rising and a falling rotor thrust [s] (0: instant, at most 1 s).
        body_drag: c_d [N s/m] of the linear drag force -c_d v on the robot (v world-frame).
        rotor_saturation: clamp each rotor to [0, T_max / 4] with the mixer's priorities (false:
            no limit at all, the rotors may pull; for comparisons with an unlimited airframe).
        cable_feedforward: the inner loop feeds the measured cable force forward (false: the
            position loop alone takes the cable's pull).
    """

    mass: float = 1.0
    inertia: Vector3 = (0.015, 0.015, 0.015)
    max_acceleration: float = 10.0
    radius: float = 0.05
    airframe: str = DEFAULT_AIRFRAME
    thrust_to_weight: Optional[float] = None
    layout: Optional[str] = None
    arm_length: Optional[float] = None
    torque_coefficient: Optional[float] = None
    motor_time_constant_up: Optional[float] = None
    motor_time_constant_down: Optional[float] = None
    body_drag: Optional[float] = None
    rotor_saturation: bool = True
    cable_feedforward: bool = True

    def __post_init__(self):
        object.__setattr__(self, "mass", _positive("robot.mass", self.mass))
        object.__setattr__(self, "inertia", _positive_vector3("robot.inertia", self.inertia))
        object.__setattr__(self, "max_acceleration", _positive("robot.max_acceleration", self.max_acceleration,
                                                               minimum=MIN_ACCELERATION_LIMIT))
        object.__setattr__(self, "radius", _positive("robot.radius", self.radius, maximum=MAX_LENGTH))
        _require(isinstance(self.airframe, str) and self.airframe in AIRFRAMES,
                 f"robot.airframe={quote(self.airframe)} must be one of {sorted(AIRFRAMES)}")
        checks = {"thrust_to_weight": lambda name, v: _positive(name, v, minimum=1.0, maximum=MAX_THRUST_TO_WEIGHT),
                  "arm_length": lambda name, v: _positive(name, v, maximum=MAX_LENGTH),
                  "torque_coefficient": lambda name, v: _positive(name, v, maximum=MAX_LENGTH),
                  "motor_time_constant_up": lambda name, v: _non_negative(name, v, maximum=MAX_MOTOR_TIME_CONSTANT),
                  "motor_time_constant_down": lambda name, v: _non_negative(name, v,
                                                                            maximum=MAX_MOTOR_TIME_CONSTANT),
                  "body_drag": lambda name, v: _non_negative(name, v)}
        for key, check in checks.items():
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, check(f"robot.{key}", value))
        _require(self.layout is None or self.layout in LAYOUTS,
                 f"robot.layout={quote(self.layout)} must be one of {list(LAYOUTS)} (or null: the airframe's)")
        for key in ("rotor_saturation", "cable_feedforward"):
            value = getattr(self, key)
            _require(isinstance(value, (bool, np.bool_)), f"robot.{key}={quote(value)} must be true or false")
            object.__setattr__(self, key, bool(value))

    @property
    def rotors(self) -> Airframe:
        """The quadrotor's rotor-level parameters: the airframe preset with this section's fields
        that are not None (:func:`~cable_comanip_env.core.airframes.resolve_airframe`)."""
        return resolve_airframe(self.airframe, {key: getattr(self, key) for key in ROTOR_FIELDS})


@dataclass(frozen=True)
class AdmittanceGains:
    """Gains of one robot's admittance controller, eq. (3).

    Each gain may be given as a scalar (times I3), three numbers (diagonal) or a 3x3 matrix;
    it is stored as a symmetric 3x3 tuple. Entries are at most 1e6 in magnitude and the smallest
    eigenvalue of M_Ai is at least 1e-6, so |M_Ai^-1| <= 1e6 and u of eq. (3) stays finite for
    every observation inside the observation space.

    Attributes:
        inertia: M_Ai, virtual inertia [kg], positive definite (smallest eigenvalue >= 1e-6).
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
        smallest = _min_eigenvalue(self.inertia)
        if not (smallest > 0):
            raise ConfigError(f"gains.inertia={quote(self.inertia)} is not positive definite")
        _require(smallest >= MIN_VIRTUAL_INERTIA,
                 f"gains.inertia={quote(self.inertia)} has smallest eigenvalue {smallest:.3g} kg; it must be "
                 f">= {MIN_VIRTUAL_INERTIA:g} kg (M_A^-1 of eq. (3) would exceed {1 / MIN_VIRTUAL_INERTIA:g})")
        if not (_min_eigenvalue(self.damping) > 0):
            raise ConfigError(f"gains.damping={quote(self.damping)} is not positive definite")
        _require(_min_eigenvalue(self.stiffness) >= 0,
                 f"gains.stiffness={quote(self.stiffness)} is not positive semi-definite")

    @property
    def is_zero_stiffness(self) -> bool:
        return not np.any(np.asarray(self.stiffness))


def _times_identity(value: float) -> Matrix3:
    return ((value, 0.0, 0.0), (0.0, value, 0.0), (0.0, 0.0, value))


def _default_gains() -> Tuple[AdmittanceGains, AdmittanceGains]:
    """Table I: M_A1 = 3, B_A1 = 18, K_A1 = 15; M_A2 = 0.5, B_A2 = 1.3, K_A2 = 0 (times I3)."""
    return (AdmittanceGains(inertia=_times_identity(3.0), damping=_times_identity(18.0),
                            stiffness=_times_identity(15.0)),
            AdmittanceGains(inertia=_times_identity(0.5), damping=_times_identity(1.3),
                            stiffness=_times_identity(0.0)))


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
        position_range = _vector3("task.initial_state.position_range", self.position_range, MAX_POSITION)
        _require(all(r >= 0 for r in position_range),
                 f"task.initial_state.position_range={list(position_range)} must be >= 0")
        object.__setattr__(self, "position_range", position_range)
        for name in ("roll_range", "pitch_range", "yaw_range"):
            object.__setattr__(self, name, _non_negative(f"task.initial_state.{name}", getattr(self, name),
                                                         maximum=MAX_ANGLE))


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


class ReferenceFeedforward(str, Enum):
    """The feed-forward of a moving reference in the master's forcing input."""

    NONE = "none"
    ADMITTANCE = "admittance"


class RobotModelName(str, Enum):
    """``robot_model``: how the robots fly (see :mod:`cable_comanip_env.sim.robots`)."""

    DOUBLE_INTEGRATOR = "double_integrator"
    QUADROTOR = "quadrotor"


@dataclass(frozen=True)
class TaskParams:
    """The regulation task, its timing and its safety limits.

    Attributes:
        target_position: p̄_L, desired load CoM position, world frame [m], |coordinates| <= 1e4.
        target_rpy: desired load roll, pitch, yaw [rad]; R̄_L = Rz(yaw) Ry(pitch) Rx(roll).
        internal_force: t_L of eq. (5) [N]; > 0 tension, < 0 compression.
        initial_state: distribution of the initial state.
        time_limit: episode length [s], at most 1e6 s and 1e8 control steps; reaching it
            truncates the episode.
        physics_step: MuJoCo time step [s], at least 1e-6 s and within the cables' stability
            limit (see :func:`max_stable_physics_step`, checked by :class:`EnvConfig`).
        control_period: time between two actions [s]; a whole multiple of physics_step, at most
            100000 physics steps.
        workspace_low, workspace_high: box the load CoM must stay in, world frame [m],
            |coordinates| <= 1e4.
        max_speed: a robot or the load faster than this terminates the episode [m/s].
        max_angular_speed: the load turning faster than this terminates the episode [rad/s].
        robot_clearance: minimum gap between the two robots' spheres (centre distance minus both
            radii) [m].
        beam_clearance: minimum gap between a robot's sphere and the beam's surface [m].
        success_position_tolerance: load position error counted as success [m].
        success_attitude_tolerance: controllable attitude error counted as success [rad].
        slave_knows_target_position: if true, the slave's pre-mission command also holds its
            own equilibrium position p̄_R2 (the paper's slave does not know it).
        observation_noise: measurement noise on the local observations (standard deviations).
        start_position, start_rpy: a fixed start pose of the load [m, rad] (both or neither):
            episodes then start at rest at the plant's Theorem-1 equilibrium of this pose instead
            of a draw from ``initial_state``.
        transport_duration: 0 (regulation: the commands are constant) or the duration [s] of a
            transport: the reference load pose moves from the start pose to the target along a
            5th-order rest-to-rest polynomial (zero velocity and acceleration at both ends), and
            the master's pre-mission command follows it. Needs the start pose.
        reference_feedforward: ``none`` (the paper: pi_A1(t) = K_A1 p̄_R1(t) + f̄_1(t)) or
            ``admittance`` (adds M_A1 p̈̄_R1 + B_A1 ṗ̄_R1, which makes the reference an exact
            trajectory of the master's admittance when the cable force matches).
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
    start_position: Optional[Vector3] = None
    start_rpy: Optional[Vector3] = None
    transport_duration: float = 0.0
    reference_feedforward: ReferenceFeedforward = ReferenceFeedforward.NONE

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("target_position", _vector3("task.target_position", self.target_position, MAX_POSITION))
        set_("target_rpy", _vector3("task.target_rpy", self.target_rpy, MAX_ANGLE))
        set_("internal_force", _finite("task.internal_force", self.internal_force))
        set_("time_limit", _positive("task.time_limit", self.time_limit, maximum=MAX_TIME_LIMIT))
        set_("physics_step", _positive("task.physics_step", self.physics_step, minimum=MIN_PHYSICS_STEP))
        set_("control_period", _positive("task.control_period", self.control_period, maximum=MAX_TIME_LIMIT))
        ratio = self.control_period / self.physics_step
        _require(abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1,
                 f"task.control_period={self.control_period} is not a whole multiple of "
                 f"task.physics_step={self.physics_step} (ratio {ratio:.6g})")
        _require(round(ratio) <= MAX_FRAME_SKIP,
                 f"task.control_period={self.control_period} s is {round(ratio)} physics steps of "
                 f"task.physics_step={self.physics_step} s; at most {MAX_FRAME_SKIP} per control period")
        _require(self.time_limit >= self.control_period,
                 f"task.time_limit={self.time_limit} is shorter than task.control_period={self.control_period}")
        _require(self.max_episode_steps <= MAX_EPISODE_STEPS,
                 f"task.time_limit={self.time_limit:g} s is {self.max_episode_steps:.3g} control steps of "
                 f"task.control_period={self.control_period:g} s; at most {MAX_EPISODE_STEPS:.0e}")
        set_("workspace_low", _vector3("task.workspace_low", self.workspace_low, MAX_POSITION))
        set_("workspace_high", _vector3("task.workspace_high", self.workspace_high, MAX_POSITION))
        _require(all(lo < hi for lo, hi in zip(self.workspace_low, self.workspace_high)),
                 f"task.workspace_low={list(self.workspace_low)} must be below "
                 f"task.workspace_high={list(self.workspace_high)} on every axis")
        _require(all(lo < p < hi for lo, p, hi in zip(self.workspace_low, self.target_position, self.workspace_high)),
                 f"task.target_position={list(self.target_position)} is outside the workspace")
        set_("max_speed", _positive("task.max_speed", self.max_speed))
        set_("max_angular_speed", _positive("task.max_angular_speed", self.max_angular_speed))
        set_("robot_clearance", _non_negative("task.robot_clearance", self.robot_clearance, maximum=MAX_LENGTH))
        set_("beam_clearance", _non_negative("task.beam_clearance", self.beam_clearance, maximum=MAX_LENGTH))
        set_("success_position_tolerance", _positive("task.success_position_tolerance",
                                                     self.success_position_tolerance, maximum=MAX_LENGTH))
        set_("success_attitude_tolerance", _positive("task.success_attitude_tolerance",
                                                     self.success_attitude_tolerance, maximum=MAX_ANGLE))
        knows = self.slave_knows_target_position
        _require(isinstance(knows, (bool, np.bool_)),
                 f"task.slave_knows_target_position={quote(knows)} must be true or false")
        set_("slave_knows_target_position", bool(knows))
        _require(isinstance(self.initial_state, InitialStateParams), "task.initial_state must be InitialStateParams")
        _require(isinstance(self.observation_noise, ObservationNoise),
                 "task.observation_noise must be ObservationNoise")
        _require((self.start_position is None) == (self.start_rpy is None),
                 "task.start_position and task.start_rpy go together: give both or neither")
        if self.start_position is not None:
            set_("start_position", _vector3("task.start_position", self.start_position, MAX_POSITION))
            set_("start_rpy", _vector3("task.start_rpy", self.start_rpy, MAX_ANGLE))
            _require(all(lo < p < hi for lo, p, hi in zip(self.workspace_low, self.start_position,
                                                          self.workspace_high)),
                     f"task.start_position={list(self.start_position)} is outside the workspace")
        set_("transport_duration", _non_negative("task.transport_duration", self.transport_duration,
                                                 maximum=MAX_TIME_LIMIT))
        _require(self.transport_duration == 0.0 or self.start_position is not None,
                 f"task.transport_duration={self.transport_duration:g} s needs task.start_position and "
                 "task.start_rpy (where the transport starts)")
        try:
            set_("reference_feedforward", ReferenceFeedforward(self.reference_feedforward))
        except ValueError:
            raise ConfigError(f"task.reference_feedforward={quote(self.reference_feedforward)} must be one of "
                              f"{[f.value for f in ReferenceFeedforward]}") from None

    @property
    def frame_skip(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period / self.physics_step))

    @property
    def max_episode_steps(self) -> int:
        """Control steps until the time limit truncates the episode."""
        return int(math.ceil(self.time_limit / self.control_period - 1e-9))


def max_stable_physics_step(load: LoadParams, cables: Sequence[CableParams], anchors=None) -> float:
    """The largest physics step [s] that the cables on the load allow.

    MuJoCo's Euler integrator treats the tendon springs explicitly (semi-implicit Euler; only
    joint damping is implicit), and semi-implicit Euler on a spring of stiffness k acting on a
    mass m is stable only for dt < 2/omega, omega = sqrt(k/m). The load is the light body the
    cables pull on (the robots are the double integrators of eq. (2), realised with a huge
    virtual mass, so the springs barely move them). Cable i, of stiffness k_i, acts
    at the anchor Lb_i = [+-d, 0, 0] along its direction n_i: on the load's translation (mass
    m_L, both cables in parallel: sum k_i) and on its rotation about an axis normal to the beam
    (k_i d^2 against the smaller of J_y, J_z; the cables have no lever arm about the beam's own
    axis). The bound takes

        omega^2 = (sum_i k_i) (1 / m_L + d^2 / min(J_y, J_z)),

    the sum of both modes, which bounds the largest eigenvalue of the coupled
    translation-rotation stiffness for any cable directions (each cable's generalised direction
    has mass-weighted squared norm at most 1/m_L + d^2/J_perp). A safety factor of
    :data:`STABILITY_SAFETY_FACTOR` = 0.5 covers what the bound leaves out (the taut cables'
    geometric stiffness, the load's rotation), so the result is 0.5 * 2 / omega = 1 / omega.
    Table I gives about 0.148 s, far above the default 2 ms. For other loads d is the reach
    max_i |Lb_i| of the anchors and J_perp the smallest inertia about an axis the cables can turn
    the load about (a plate's every axis; a point load, whose cables have no lever arm, has
    translation only).

    Args:
        load: the load (m_L [kg], J_L [kg m^2], d [m], its shape).
        cables: the cables on the load (k_i [N/m]).
        anchors: Lb_i, (N, 3) [m] (default: the load's default anchors for ``len(cables)`` cables).

    Returns:
        The largest accepted ``task.physics_step`` [s] (0 if omega overflows).
    """
    stiffness = math.fsum(c.stiffness for c in cables)
    if anchors is None:
        anchors = default_anchors(load.shape, len(cables), load.anchor_offset, load.radius)
    omega_squared = stiffness * (1.0 / load.mass + anchor_reach(anchors) ** 2 / turning_inertia(load))  # [1/s^2]
    if not math.isfinite(omega_squared):
        return 0.0
    return STABILITY_SAFETY_FACTOR * 2.0 / math.sqrt(omega_squared)


def anchor_reach(anchors) -> float:
    """max_i |Lb_i| [m], the farthest anchor from the CoM (d for the paper's anchors)."""
    return float(np.linalg.norm(np.asarray(anchors, dtype=float), axis=1).max(initial=0.0))


def turning_inertia(load: LoadParams) -> float:
    """The smallest inertia [kg m^2] about an axis the cables can turn the load about: a beam's
    J_y, J_z (none has a lever arm about its own axis), a plate's or a point's smallest."""
    return min(load.inertia[1:]) if load.shape == "beam" else min(load.inertia)


def _default_robots(count: int) -> Tuple["RobotParams", ...]:
    """Table I's robots: the master 1.02 kg, every slave 0.993 kg."""
    return (RobotParams(mass=1.02),) + tuple(RobotParams(mass=0.993) for _ in range(count - 1))


def _default_team_gains(count: int) -> Tuple["AdmittanceGains", ...]:
    """Table I's gains: the master's, and the slave's (zero stiffness) for every slave."""
    master, slave = _default_gains()
    return (master,) + tuple(slave for _ in range(count - 1))


def default_per_agent(name: str, count: int) -> tuple:
    """The default entries of a per-agent section (``cables``, ``robots``, ``gains``) for a team of `count`."""
    if name == "cables":
        return tuple(CableParams() for _ in range(count))
    if name == "robots":
        return _default_robots(count)
    return _default_team_gains(count)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines a scenario. Per-agent tuples are in the order of :attr:`agents`.

    ``num_robots`` (2 to :data:`~cable_comanip_env.core.scenario_sections.MAX_ROBOTS`) sets the
    team: the per-agent sections hold one entry per agent (None: Table I's values for every
    robot, the slave's for every slave). Besides each section's own checks, the whole config
    needs anchors that fit the load's shape (``core.team_statics.check_geometry``; the
    two-robot beam only needs two different anchors), a positive definite master stiffness K_A1,
    a physics step within :func:`max_stable_physics_step`, a start stretch of the cables of at
    most 1e6 m, and accelerations that keep every body inside MuJoCo's range over one control
    period. A transport and randomised anchors are the two-robot beam's features (refused for
    other teams); the ``controller``'s believed anchors must fit the shape as the plant's do.
    """

    num_robots: int = 2
    load: LoadParams = field(default_factory=LoadParams)
    cables: Tuple[CableParams, ...] = None  # type: ignore[assignment]  # None: the defaults for num_robots
    robots: Tuple[RobotParams, ...] = None  # type: ignore[assignment]
    gains: Tuple[AdmittanceGains, ...] = None  # type: ignore[assignment]
    task: TaskParams = field(default_factory=TaskParams)
    reward: RewardWeights = field(default_factory=RewardWeights)
    robot_model: RobotModelName = RobotModelName.DOUBLE_INTEGRATOR
    controller: ControllerModel = field(default_factory=ControllerModel)
    disturbances: DisturbanceParams = field(default_factory=DisturbanceParams)
    randomization: RandomizationParams = field(default_factory=RandomizationParams)

    def __post_init__(self):
        count = check_num_robots(self.num_robots)
        object.__setattr__(self, "num_robots", count)
        for name in ("cables", "robots", "gains"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default_per_agent(name, count))
        if isinstance(self.controller, ControllerModel) and len(self.controller.cables) != count \
                and self.controller.is_plant:
            object.__setattr__(self, "controller", ControllerModel(
                load=self.controller.load, cables=unset_per_agent(ControllerCable, count),
                robots=unset_per_agent(ControllerRobot, count)))
        agents = self.agents
        try:
            object.__setattr__(self, "robot_model", RobotModelName(self.robot_model))
        except ValueError:
            raise ConfigError(f"robot_model={quote(self.robot_model)} must be one of "
                              f"{[m.value for m in RobotModelName]}") from None
        sections: Tuple[Tuple[str, type], ...] = (("controller", ControllerModel), ("disturbances", DisturbanceParams),
                                                  ("randomization", RandomizationParams))
        for section, kind in sections:
            _require(isinstance(getattr(self, section), kind), f"{section} must be {kind.__name__}")
        for name in ("force_delay", "observation_delay"):
            self.disturbances.delay_steps(name, self.task.control_period)
        if self.robot_model is RobotModelName.QUADROTOR:
            _require(self.task.physics_step <= QUADROTOR_MAX_PHYSICS_STEP,
                     f"task.physics_step={self.task.physics_step:g} s is too long for the quadrotors' attitude loop "
                     f"(an explicit controller at 40 rad/s): at most {QUADROTOR_MAX_PHYSICS_STEP:g} s")
        for name, cls in (("cables", CableParams), ("robots", RobotParams), ("gains", AdmittanceGains)):
            value = getattr(self, name)
            _require(isinstance(value, tuple) and len(value) == len(agents) and all(isinstance(v, cls) for v in value),
                     f"{name} must be a tuple of {cls.__name__}, one per agent {agents}")
        for name in ("cables", "robots"):
            _require(len(getattr(self.controller, name)) == len(agents),
                     f"controller.{name} must hold one entry per agent {list(agents)}")
        for section, kind in (("load", LoadParams), ("task", TaskParams), ("reward", RewardWeights)):
            _require(isinstance(getattr(self, section), kind), f"{section} must be {kind.__name__}")
        self._check_team()
        master, master_gains = agents[0], self.gains[0]
        _require(_min_eigenvalue(master_gains.stiffness) > 0,
                 f"gains.{master}.stiffness={quote(master_gains.stiffness)} must be positive definite "
                 "(the master alone steers the load's position)")
        limit = max_stable_physics_step(self.load, self.cables, self.anchors_body)
        _require(self.task.physics_step <= limit,
                 f"task.physics_step={self.task.physics_step:g} s is beyond the stability limit of the cables: "
                 f"stiffness {' + '.join(f'{c.stiffness:g}' for c in self.cables)} N/m on the load "
                 f"(m_L={self.load.mass:g} kg, reach={self.anchor_reach:g} m, "
                 f"J_perp={turning_inertia(self.load):g} kg m^2) needs physics_step <= {limit:.3g} s")
        self._check_start_stretch()
        self._check_motion_per_control_period()

    @property
    def is_paper_team(self) -> bool:
        """Two robots under a beam: the paper's system (its features: transport, Fig. 9's anchors)."""
        return self.num_robots == 2 and self.load.shape == "beam"

    def _check_team(self) -> None:
        """The anchors fit the team and the shape; the two-robot beam's features only on it."""
        agents, load = self.agents, self.load
        check_agent_keys("load.anchors", load.anchors, agents)
        check_agent_keys("controller.load.anchors", self.controller.load.anchors, agents)
        for name, anchors in (("load.anchors", self.anchors_body), ("controller.load.anchors",
                                                                     self.controller_anchors_body)):
            if self.is_paper_team:
                _require(not np.array_equal(anchors[0], anchors[1]), f"{name}: the two anchors must differ")
                continue
            try:
                check_geometry(anchors, load.shape)
            except TeamGeometryError as error:
                raise ConfigError(f"{name} (load.shape={load.shape!r}, num_robots={self.num_robots}): "
                                  f"{error}") from None
        if not self.is_paper_team:
            team = f"num_robots={self.num_robots} with load.shape={load.shape!r}"
            _require(self.task.transport_duration == 0.0 and self.task.start_position is None,
                     f"task.transport_duration and task.start_position are the two-robot beam's (a transport's "
                     f"reference is Theorem 1 of the beam); not with {team}")
            believed = self.load.mass if self.controller.load.mass is None else self.controller.load.mass
            try:
                check_taut(desired_cable_forces(self.controller_anchors_body, rotation_from_rpy(self.task.target_rpy),
                                                believed, load.shape, internal_force=self.task.internal_force))
            except SlackCableError as error:
                raise ConfigError(f"task.internal_force={self.task.internal_force:g} N at the target attitude "
                                  f"({team}): {error}") from None
            _require(self.randomization.anchors == 0.0,
                     f"randomization.anchors is the two-robot beam's (random offsets break the shape's anchor "
                     f"geometry); not with {team}")

    @property
    def anchors_body(self) -> np.ndarray:
        """The plant's anchors Lb_i in F_L relative to the CoM, (N, 3) [m], rows in agent order."""
        return self.load.anchors_for(self.agents)

    @property
    def controller_anchors_body(self) -> np.ndarray:
        """The anchors the controller believes, (N, 3) [m] (the plant's unless ``controller.load.anchors``)."""
        belief = self.controller.load.anchors
        return self.anchors_body if belief is None else np.array([belief[a] for a in self.agents], dtype=float)

    @property
    def anchor_reach(self) -> float:
        """max_i |Lb_i| [m], the farthest anchor from the CoM (d for the paper's anchors)."""
        return anchor_reach(self.anchors_body)

    def _check_start_stretch(self) -> None:
        """The robots start at the equilibrium of Theorem 1, cable i stretched by |f̄_i| / k_i with
        |f̄_i| = |m_L g e3 / 2 +- t_L R_L e1| <= m_L g / 2 + |t_L| for any attitude: that stretch
        must be at most :data:`MAX_LENGTH` (else the robots would start beyond MuJoCo's range).
        For other teams the estimate is m_L g + 2 |t_L| (the whole weight on one cable, and the
        tension of the two polygon edges that meet at its anchor)."""
        if self.is_paper_team:
            tension = 0.5 * self.load.mass * GRAVITY + abs(self.task.internal_force)
        else:
            tension = self.load.mass * GRAVITY + 2.0 * abs(self.task.internal_force)
        for agent, cable in zip(self.agents, self.cables):
            stretch = tension / cable.stiffness
            _require(stretch <= MAX_LENGTH,
                     f"cables.{agent}: the start tension (up to m_L g / 2 + |t_L| = {tension:.3g} N) stretches "
                     f"cable.stiffness={cable.stiffness:g} N/m by up to {stretch:.3g} m (at most {MAX_LENGTH:g} m)")

    def _check_motion_per_control_period(self) -> None:
        """No body can leave MuJoCo's range (1e10 on accelerations, velocities and positions;
        beyond it MuJoCo resets the state) within one control period T, with a margin of 10.

        A robot accelerates at most at its limit; the load at most by both cables at breaking
        tension plus gravity (a cable pulling harder breaks, which ends the episode at the end of
        the period), linearly ``sum(t_break) / m_L + g`` and in rotation
        ``sum(t_break) d / min(J_y, J_z)``. Each such acceleration a needs a <= 1e9, a T <= 1e9
        and (for translations) a T^2 / 2 <= 1e9.
        """
        period = self.task.control_period
        breaking = math.fsum(c.breaking_tension for c in self.cables)
        bodies = [(f"robots.{agent}.max_acceleration", robot.max_acceleration, "m/s^2", True)
                  for agent, robot in zip(self.agents, self.robots)]
        bodies.append((f"the load pulled by its cables at breaking tension ({breaking:g} N, m_L={self.load.mass:g} kg)",
                       breaking / self.load.mass + GRAVITY, "m/s^2", True))
        bodies.append((f"the load turned by its cables at breaking tension ({breaking:g} N, "
                       f"reach={self.anchor_reach:g} m, J_perp={turning_inertia(self.load):g} kg m^2)",
                       breaking * self.anchor_reach / turning_inertia(self.load), "rad/s^2", False))
        for what, acceleration, unit, moves in bodies:
            gained = acceleration * period
            travel = 0.5 * acceleration * period ** 2 if moves else 0.0
            _require(acceleration <= MAX_QUANTITY and gained <= MAX_QUANTITY and travel <= MAX_QUANTITY,
                     f"{what}: an acceleration of {acceleration:.3g} {unit} gains {gained:.3g} "
                     f"{unit.replace('^2', '')} in one task.control_period={period:g} s"
                     + (f" and travels {travel:.3g} m" if moves else "")
                     + f"; each must be at most {MAX_QUANTITY:g} (MuJoCo resets a state beyond 1e10)")

    @property
    def agents(self) -> Tuple[str, ...]:
        """The agent names in robot order; robot 0 is the master (``("master", "slave")`` for two
        robots, ``("master", "slave_1", ..., "slave_{N-1}")`` for N >= 3)."""
        return agent_names(self.num_robots)

    def plant_model(self) -> "SystemModel":
        """The system as it is (what the physics simulates)."""
        return SystemModel(
            agents=self.agents, load_mass=self.load.mass,
            anchors=tuple(tuple(float(x) for x in row) for row in self.anchors_body),  # type: ignore[misc]
            stiffness=tuple(c.stiffness for c in self.cables), rest_length=tuple(c.rest_length for c in self.cables),
            robot_masses=tuple(r.mass for r in self.robots))

    def controller_model(self) -> "SystemModel":
        """The system as the controller believes it to be: the ``controller`` section over the plant."""
        plant, belief = self.plant_model(), self.controller
        anchors = plant.anchors
        if belief.load.anchors is not None:
            anchors = tuple(belief.load.anchors[agent] for agent in self.agents)
        return SystemModel(
            agents=self.agents,
            load_mass=plant.load_mass if belief.load.mass is None else belief.load.mass,
            anchors=anchors,
            stiffness=tuple(k if c.stiffness is None else c.stiffness for k, c in zip(plant.stiffness, belief.cables)),
            rest_length=tuple(l0 if c.rest_length is None else c.rest_length
                              for l0, c in zip(plant.rest_length, belief.cables)),
            robot_masses=tuple(m if r.mass is None else r.mass for m, r in zip(plant.robot_masses, belief.robots)))

    def replace(self, **changes) -> "EnvConfig":
        """A copy with some top-level sections replaced (validated again)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class SystemModel:
    """The physical parameters the statics (Theorem 1) need: the plant's, or the controller's beliefs.

    Attributes:
        agents: the agent names in robot order.
        load_mass: m_L [kg].
        anchors: Lb_i in the load frame relative to the CoM, one (x, y, z) per robot [m].
        stiffness, rest_length: k_i [N/m] and l0_i [m] per cable.
        robot_masses: m_Ri [kg] per robot.
    """

    agents: Tuple[str, ...]
    load_mass: float
    anchors: Tuple[Vector3, ...]
    stiffness: Tuple[float, ...]
    rest_length: Tuple[float, ...]
    robot_masses: Tuple[float, ...]

    @property
    def anchors_body(self) -> np.ndarray:
        """Lb_i as an (N, 3) array [m]."""
        return np.array(self.anchors, dtype=float)
