"""A quadrotor: a rigid body on four rotors flown by a geometric (SE(3)) controller tracking an acceleration.

``robot_model = "quadrotor"``. The agents' interface stays that of eq. (2): they command an
acceleration u_Ri [m/s², world frame] divided by ``max_acceleration``. This model realises it
with the airframe of Table I (or another airframe preset) instead of an ideal vehicle.

**Plant.** Each robot is a body on a free joint (position and world-frame linear velocity in
``qpos``/``qvel`` at the joint's addresses, then its attitude quaternion and its body-frame angular
velocity Ω), with the configured mass m_Ri and diagonal inertia J_Ri at the body origin (the CoM,
where the site ``<agent>_attachment`` holds the cable); gravity acts on it (no gravcomp). Its
rotor-level parameters are the robot section's airframe fields
(:attr:`~cable_comanip_env.core.params.RobotParams.rotors`, presets in
:mod:`cable_comanip_env.core.airframes`). Four rotors, robot-major: MuJoCo actuators
``<agent>_rotor_k`` on the sites ``<agent>_rotor_site_k`` at ``arm_length`` from the CoM
(:func:`rotor_positions`, an X or a + layout), gear ``0 0 1 0 0 s_k c``: the rotor's thrust T_k
along body z and its reaction torque s_k c T_k about it (:data:`SPINS`, c the
``torque_coefficient``); the collective thrust and body torques are A T (:func:`allocation_matrix`).
Each rotor's thrust is the actuator's activation (``act``, ``dyntype="integrator"``, ``actearly``),
clamped by MuJoCo to [0, T_max / 4] (``actrange``; T_max = ``thrust_to_weight`` m g, default
:data:`THRUST_TO_WEIGHT`); ``ctrl`` is its rate, which the inner loop sets so that the motor is
first order with the time constant ``motor_time_constant_up`` when it rises and
``motor_time_constant_down`` when it falls (:func:`motor_factor`; 0: instant). The motor state
is in ``MjData.act``, so ``set_state``, ``mj_getState`` and pickling carry it. A body drag
-c_d v (``body_drag``, v world-frame) is written into ``qfrc_applied`` at the free joint's
translational dofs (world frame, at the CoM) before every substep. Its geoms (hub and two crossed
arms in the agent's colour, four translucent rotor discs in it, reaching :data:`QUADROTOR_ARM` +
:data:`QUADROTOR_ROTOR` = 2 ``radius`` from the centre like the ideal robot's rotor disc) are
looks: no mass and no contacts, so the mass and inertia are exactly the configured ones; the
clearance checks use the sphere of ``radius``.

**Inner loop** (Lee, Leok, McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
CDC 2010), run before every physics substep for all robots at once:

* a reference (p_ref, v_ref) integrated from u at the physics rate with MuJoCo's own scheme
  (semi-implicit Euler: v_ref += h u, then p_ref += h v_ref), so the reference *is* the ideal
  robot of eq. (2) under the same commands. It restarts from the robot's state in
  :meth:`QuadrotorRobot.reset` and whenever the clock did not advance by exactly one physics step
  since the last substep (a state was set without the hook);
* the desired force F = m (u + g e3) + k_x (p_ref - p) + k_v (v_ref - v) + f_i, where f_i (the
  cable force on the load, read as -``qfrc_spring`` at the robot's translational dofs, as the
  physics does) cancels the cable's pull -f_i, so that the robot's acceleration is u as for the
  ideal model (dropped with ``cable_feedforward: false``);
* b3_d = F / |F|, b1_d from a fixed heading (yaw 0: b1_c = e1), R_d = [b1_d, b2_d, b3_d];
  e_R = ½ vee(R_dᵀR - RᵀR_d), e_Ω = Ω (Ω_d = 0: the desired attitude changes slowly against the
  attitude loop, whose lag is then the tracking error the position loop absorbs; measured in
  docs/quadrotor.md);
* thrust f = F · (R e3), torque τ = -K_R e_R - K_Ω e_Ω + Ω × JΩ;
* the rotor thrusts M (f, τ), M = A⁻¹ (:func:`mixer_matrix`), each clamped to [0, T_max / 4]
  with roll-pitch before the collective thrust before yaw (:func:`mix_rotors`; none with
  ``rotor_saturation: false``), and each motor's rate towards its rotor's.

**Gains**, per robot and scaled by its mass and inertia so that every robot has the same
closed-loop poles (critically damped, ζ = 1):
position k_x = m ω_x², k_v = 2 m ω_x with ω_x = :data:`POSITION_BANDWIDTH` (6 rad/s: it only takes
back the attitude's lag, as u and the cable force are fed forward, and it is as fast as the
load-cable modes, pendulum ~3 rad/s and cable stretch ~7 rad/s); attitude K_R = J ω_R²,
K_Ω = 2 J ω_R per axis with ω_R = :data:`ATTITUDE_BANDWIDTH` (40 rad/s, well above the position
loop (6.7x) and well inside the 500 Hz physics rate: ω_R h = 0.08 at h = 2 ms, while explicit
stepping needs ω_R h << 1).

**Cost.** The substep is one compiled function, :func:`lee_substep` (numba, cached on disk), with
the mixer, the motors, the drag and the general attitude path (a desired force that vanishes or
points along e1): ids, addresses and gains are resolved once in :meth:`bind` into two arrays, and
MuJoCo's arrays are passed as views fetched once per ``MjData``. The batched env runs the same
function for each of its copies (:mod:`cable_comanip_env.sim.batched_inner_loop`).
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import mujoco
import numpy as np

from numba import njit

from cable_comanip_env.core.airframes import Airframe
from cable_comanip_env.core.params import DEFAULT_THRUST_TO_WEIGHT, GRAVITY, RobotParams
from cable_comanip_env.sim import native
from cable_comanip_env.sim.robots.base import RobotModel

#: Looks: the distance from the centre to a rotor's axis, and a rotor disc's radius, in robot radii.
QUADROTOR_ARM, QUADROTOR_ROTOR = 1.4, 0.6
#: The default thrust limit as a multiple of the robot's weight (the ``paper`` airframe's; the
#: robot's ``thrust_to_weight`` or ``airframe`` sets it per robot): T_max = 4 m g (about 40 N for
#: Table I), each rotor at most m g. A hover at the paper's equilibrium needs 1.4-1.5 m g.
THRUST_TO_WEIGHT = DEFAULT_THRUST_TO_WEIGHT
#: Position-loop natural frequency ω_x [rad/s] (see the module docstring).
POSITION_BANDWIDTH = 6.0
#: Attitude-loop natural frequency ω_R [rad/s] (see the module docstring).
ATTITUDE_BANDWIDTH = 40.0
#: Damping ratio of both loops.
DAMPING_RATIO = 1.0
#: Rotor k's spin: its reaction torque about body z is SPINS[k] torque_coefficient T_k.
SPINS = (1.0, -1.0, 1.0, -1.0)
#: Rotors per robot.
ROTORS = 4
_TINY = 1e-9  # |F| [N] below it: keep the current body z; |b3_d x e1| below it: heading from e2
#: Entries of a robot's row of lee_substep's gains (see QuadrotorRobot.bind).
_GAINS = 34


def rotor_positions(airframe: Airframe) -> np.ndarray:
    """(4, 3) the rotors' positions in the body frame [m]: at ``arm_length`` from the CoM in the
    body's x-y plane, rotor k at the angle 45° + 90° k from body x (layout ``"x"``) or 90° k (``"+"``)."""
    start = math.pi / 4.0 if airframe.layout == "x" else 0.0
    angles = [start + 0.5 * math.pi * k for k in range(ROTORS)]
    return np.array([(airframe.arm_length * math.cos(a), airframe.arm_length * math.sin(a), 0.0) for a in angles])


def allocation_matrix(airframe: Airframe) -> np.ndarray:
    """(4, 4) A with (f, τ_x, τ_y, τ_z) = A (T_0, ..., T_3): the collective thrust [N] and the body
    torques [N m] of the rotor thrusts T_k [N] (rotor k at (x_k, y_k): τ = (y_k, -x_k, s_k c) T_k,
    c the torque coefficient, s_k :data:`SPINS`)."""
    positions = rotor_positions(airframe)
    return np.array([np.ones(ROTORS), positions[:, 1], -positions[:, 0],
                     [s * airframe.torque_coefficient for s in SPINS]])


def mixer_matrix(airframe: Airframe) -> np.ndarray:
    """(4, 4) the mixer M = A⁻¹ (:func:`allocation_matrix`): rotor thrusts of (f, τ_x, τ_y, τ_z)."""
    return np.linalg.inv(allocation_matrix(airframe))


class QuadrotorGains:
    """The inner-loop gains and limits of one robot, derived from its mass, inertia and airframe.

    Attributes:
        k_x: position gain [N/m]; k_v: velocity gain [N s/m].
        k_r: attitude gains per body axis [N m/rad]; k_w: angular-rate gains [N m s/rad].
        max_thrust: T_max [N], all rotors together; rotor_limit: T_max / 4, one rotor's [N].
        airframe: the robot's resolved :class:`~cable_comanip_env.core.airframes.Airframe`.
    """

    def __init__(self, robot: RobotParams):
        mass, inertia = robot.mass, robot.inertia
        w_x, w_r, zeta = POSITION_BANDWIDTH, ATTITUDE_BANDWIDTH, DAMPING_RATIO
        self.k_x = mass * w_x * w_x
        self.k_v = 2.0 * zeta * w_x * mass
        self.k_r = tuple(j * w_r * w_r for j in inertia)
        self.k_w = tuple(2.0 * zeta * w_r * j for j in inertia)
        self.airframe = robot.rotors
        self.max_thrust = self.airframe.thrust_to_weight * mass * GRAVITY
        self.rotor_limit = self.max_thrust / ROTORS


def motor_factor(time_constant: float, h: float) -> float:
    """1 - exp(-h / τ): the fraction of the step to its command a first-order motor of time
    constant τ [s] covers in one physics step h [s] (exact for a command held over the step); 1
    for an instant motor (τ = 0)."""
    return 1.0 if time_constant <= 0.0 else -math.expm1(-h / time_constant)


@njit(cache=True, nogil=True, error_model="numpy")
def desired_attitude(fx, fy, fz, current_b3):
    """R_d of Lee et al. for the desired force F [N] and heading b1_c = e1, row-major (9 floats).

    b3_d = F / |F| (the current body z, a 3-tuple, if |F| vanishes), b2_d = b3_d x e1 / |b3_d x e1|,
    b1_d = b2_d x b3_d; if b3_d is along e1 (the heading is undefined), b1_c = e2 instead.
    """
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > _TINY:
        x, y, z = fx / norm, fy / norm, fz / norm
    else:
        x, y, z = current_b3[0], current_b3[1], current_b3[2]
    n = math.sqrt(y * y + z * z)
    if n > _TINY:  # b2 = b3 x e1 / n = (0, z, -y) / n; b1 = b2 x b3
        b10, b11, b12 = n, -x * y / n, -x * z / n
        b20, b21, b22 = 0.0, z / n, -y / n
    else:  # b3 = +-e1: b1_c = e2, b2 = b3 x e2 / |.| = (-z, 0, x) / m, b1 = b2 x b3
        m = math.sqrt(x * x + z * z)
        b20, b21, b22 = -z / m, 0.0, x / m
        b10, b11, b12 = b21 * z - b22 * y, b22 * x - b20 * z, b20 * y - b21 * x
    return (b10, b20, x, b11, b21, y, b12, b22, z)


@njit(cache=True, nogil=True, error_model="numpy")
def _attitude_error(d, r):
    """e_R = ½ vee(R_dᵀR - RᵀR_d) for row-major 3x3 matrices given as 9-tuples (the general path)."""
    e21 = d[2] * r[1] + d[5] * r[4] + d[8] * r[7]  # (R_dᵀ R)_ij = column i of R_d . column j of R
    e12 = d[1] * r[2] + d[4] * r[5] + d[7] * r[8]
    e02 = d[0] * r[2] + d[3] * r[5] + d[6] * r[8]
    e20 = d[2] * r[0] + d[5] * r[3] + d[8] * r[6]
    e10 = d[1] * r[0] + d[4] * r[3] + d[7] * r[6]
    e01 = d[0] * r[1] + d[3] * r[4] + d[6] * r[7]
    return 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)


@njit(cache=True, nogil=True, error_model="numpy")
def mix_rotors(f, tx, ty, tz, k, out):
    """The rotor thrusts [N] of the collective thrust f [N] and body torques τ [N m] into ``out``
    (4,): the mixer M (``k[18:34]``, row k of rotor k) and, when ``k[13]`` (saturation) is set,
    each rotor in [0, T_r] (T_r = ``k[12]``) with the priorities roll-pitch, collective, yaw:

    1. the roll-pitch part d_k = M_k1 τ_x + M_k2 τ_y: if its spread max d - min d exceeds T_r it is
       scaled down to T_r (direction kept), the collective set to fill [0, T_r], yaw dropped;
    2. otherwise the collective part c = f / 4 is moved into [-min d, T_r - max d] (the thrust
       gives way to the attitude);
    3. the yaw part y_k = M_k3 τ_z is scaled by the largest λ in [0, 1] that keeps every rotor in
       [0, T_r].

    Below saturation (every M (f, τ) in [0, T_r]) this is M (f, τ) exactly: c, d and λ = 1 unchanged.
    """
    if k[13] == 0.0:
        for r in range(4):
            m = 18 + 4 * r
            out[r] = k[m] * f + k[m + 1] * tx + k[m + 2] * ty + k[m + 3] * tz
        return
    limit = k[12]
    d0 = k[19] * tx + k[20] * ty
    d1 = k[23] * tx + k[24] * ty
    d2 = k[27] * tx + k[28] * ty
    d3 = k[31] * tx + k[32] * ty
    low, high = min(min(d0, d1), min(d2, d3)), max(max(d0, d1), max(d2, d3))
    spread = high - low
    lam = 1.0
    if spread > limit:
        scale = limit / spread
        d0, d1, d2, d3 = d0 * scale, d1 * scale, d2 * scale, d3 * scale
        c = -low * scale
        lam = 0.0
    else:
        c = k[18] * f
        c = -low if c < -low else limit - high if c > limit - high else c
    y0, y1, y2, y3 = k[21] * tz, k[25] * tz, k[29] * tz, k[33] * tz
    for d, y in ((d0, y0), (d1, y1), (d2, y2), (d3, y3)):
        if y > 0.0:
            room = (limit - c - d) / y
            lam = room if room < lam else lam
        elif y < 0.0:
            room = (c + d) / -y
            lam = room if room < lam else lam
    lam = 0.0 if lam < 0.0 else lam
    for r, (d, y) in enumerate(((d0, y0), (d1, y1), (d2, y2), (d3, y3))):
        t = c + d + lam * y
        out[r] = 0.0 if t < 0.0 else limit if t > limit else t


@njit(cache=True, nogil=True, error_model="numpy")
def lee_substep(qpos, qvel, xmat, spring, act, applied, ctrl, ctrl_start, addresses, gains, commands, references,
                h, g):
    """Lee's controller, the mixer and the motors of every robot of one ``MjData`` before a physics
    substep (the module docstring): writes each robot's four rotor rates into ``ctrl`` from
    ``ctrl_start``, its body drag into ``applied``, and advances its reference (p_ref, v_ref) by
    one step of MuJoCo's semi-implicit Euler.

    Args:
        qpos, qvel, spring, act, applied: the MjData's qpos, qvel, qfrc_spring, act and
            qfrc_applied. xmat: the robots' rows of ``xmat``, flat. addresses: (R, 12) int64 per
            robot: qpos x y z, dofs x y z and the three rotational ones, its first and last+1 entry
            of ``xmat``, its first rotor's entry of ``act``. gains: (R, 34) per robot: mass [kg],
            k_x, k_v, half the attitude gains, minus the rate gains, the gyroscopic coefficients
            J3 - J2, J1 - J3, J2 - J1, one rotor's limit T_r [N], the saturation flag (1/0), the
            cable feed-forward flag (1/0), the body drag c_d [N s/m], the motor factors
            (:func:`motor_factor`) rising and falling, the mixer M (4x4 row-major, rotor-major).
            commands: (R, 3) accelerations u [m/s²]. references: (R, 6), updated in place.
            h: the physics step [s]. g: gravity [m/s²].
    """
    for i in range(addresses.shape[0]):
        a, k, ref = addresses[i], gains[i], references[i]
        q0, q1, q2, d0, d1, d2, d3, d4, d5, x0 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9]
        m, k_x, k_v, ff = k[0], k[1], k[2], k[14]
        ux, uy, uz = commands[i, 0], commands[i, 1], commands[i, 2]
        rpx, rpy, rpz, rvx, rvy, rvz = ref[0], ref[1], ref[2], ref[3], ref[4], ref[5]
        # Desired force: feedforward, reference tracking, and the cable's pull (s) cancelled.
        fx = m * ux + k_x * (rpx - qpos[q0]) + k_v * (rvx - qvel[d0]) - ff * spring[d0]
        fy = m * uy + k_x * (rpy - qpos[q1]) + k_v * (rvy - qvel[d1]) - ff * spring[d1]
        fz = m * (uz + g) + k_x * (rpz - qpos[q2]) + k_v * (rvz - qvel[d2]) - ff * spring[d2]
        r00, r01, r02 = xmat[x0], xmat[x0 + 1], xmat[x0 + 2]
        r10, r11, r12 = xmat[x0 + 3], xmat[x0 + 4], xmat[x0 + 5]
        r20, r21, r22 = xmat[x0 + 6], xmat[x0 + 7], xmat[x0 + 8]
        thrust = fx * r02 + fy * r12 + fz * r22  # F . (R e3)
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        n = 0.0
        x = y = z = 0.0
        if norm > _TINY:
            inv = 1.0 / norm
            x, y, z = fx * inv, fy * inv, fz * inv
            n = math.sqrt(y * y + z * z)
        if n > _TINY:
            # R_d = [b1, b2, b3] with b3 = (x, y, z), b2 = (0, z, -y) / n, b1 = (n, -x y, -x z) / n
            # (yaw 0); 2 e_R = vee(R_d'R - R'R_d) = (b3.r2 - b2.r3, b1.r3 - b3.r1, b2.r1 - b1.r2).
            inv = 1.0 / n
            yz2, yz1 = (y * r12 + z * r22) * inv, (y * r11 + z * r21) * inv
            e1 = x * r01 + y * r11 + z * r21 - (z * r12 - y * r22) * inv
            e2 = n * r02 - x * yz2 - x * r00 - y * r10 - z * r20
            e3 = (z * r10 - y * r20) * inv - n * r01 + x * yz1
        else:  # F vanishes or points along e1: the general path
            half = _attitude_error(desired_attitude(fx, fy, fz, (r02, r12, r22)),
                                   (r00, r01, r02, r10, r11, r12, r20, r21, r22))
            e1, e2, e3 = 2.0 * half[0], 2.0 * half[1], 2.0 * half[2]
        w1, w2, w3 = qvel[d3], qvel[d4], qvel[d5]
        # tau = -K_R e_R - K_W W + W x J W, then the rotor thrusts (mixer and clamp) into ctrl ...
        c, first = ctrl_start + 4 * i, a[11]
        mix_rotors(thrust, k[6] * w1 - k[3] * e1 + k[9] * w2 * w3, k[7] * w2 - k[4] * e2 + k[10] * w3 * w1,
                   k[8] * w3 - k[5] * e3 + k[11] * w1 * w2, k, ctrl[c:c + 4])
        # ... and the motors: act (the rotor thrust) += h ctrl reaches act + (T - act)(1 - e^{-h/tau}).
        inv_h = 1.0 / h
        for r in range(4):
            now = act[first + r]
            target = ctrl[c + r]
            ctrl[c + r] = (target - now) * (k[16] if target > now else k[17]) * inv_h
        drag = k[15]
        if drag != 0.0:  # body drag -c_d v, world frame, at the CoM
            applied[d0], applied[d1], applied[d2] = -drag * qvel[d0], -drag * qvel[d1], -drag * qvel[d2]
        # Advance the reference as MuJoCo advances the ideal robot (semi-implicit Euler).
        rvx += h * ux
        rvy += h * uy
        rvz += h * uz
        ref[0], ref[1], ref[2] = rpx + h * rvx, rpy + h * rvy, rpz + h * rvz
        ref[3], ref[4], ref[5] = rvx, rvy, rvz


@njit(cache=True, nogil=True, error_model="numpy")
def lee_substeps(model, data, nstep, qpos, qvel, xmat, spring, act, applied, ctrl, ctrl_start, addresses, gains,
                 commands, references, h, g):
    """`nstep` physics substeps of the ``MjData`` at address `data` (model at `model`), each after
    :func:`lee_substep` wrote the controls (the arrays are that ``MjData``'s views): the single
    env's inner loop and physics in one compiled call (``mj_step2`` then ``mj_step1`` per substep,
    :mod:`cable_comanip_env.sim.native`)."""
    for _ in range(nstep):
        lee_substep(qpos, qvel, xmat, spring, act, applied, ctrl, ctrl_start, addresses, gains, commands, references,
                    h, g)
        native.mj_step2(model, data)
        native.mj_step1(model, data)


@njit(cache=True, nogil=True)
def anchor_references(qpos, qvel, addresses, references):
    """Restart every robot's reference (p_ref, v_ref) from its state: ``references`` (R, 6) from
    the positions and world-frame velocities in ``qpos``/``qvel`` at the addresses of
    :func:`lee_substep`."""
    for i in range(addresses.shape[0]):
        a = addresses[i]
        for k in range(3):
            references[i, k] = qpos[a[k]]
            references[i, 3 + k] = qvel[a[3 + k]]


class QuadrotorRobot(RobotModel):
    """``robot_model = "quadrotor"``: Table I's airframes flown by Lee's geometric controller.

    One instance serves the robots of one ``MjData`` (it keeps their references); a new
    ``MjData`` handed to :meth:`inner_loop` restarts them from its state.
    """

    name = "quadrotor"
    has_inner_loop = True

    def __init__(self) -> None:
        self._timestep = 0.0
        self._gains: List[QuadrotorGains] = []
        self._limits: List[float] = []           # max_acceleration per robot [m/s^2]
        self._limit_array = np.zeros(0)          # the same, as an (R,) array
        # Per robot: (qpos address, dof address, xmat offset, thrust ctrl id) resolved in bind.
        self._addresses: List[Tuple[int, int, int, int]] = []
        self._ctrl_slice: Optional[slice] = None
        self._bodies = slice(0, 0)
        self._commands = np.zeros((0, 3))    # u per robot [m/s^2], world
        self._references = np.zeros((0, 6))  # per robot [p_ref (3), v_ref (3)]
        # lee_substep's per-robot addresses (R, 11) and gains (R, 13), see bind
        self._plan_addresses = np.zeros((0, 11), np.int64)
        self._plan_gains = np.zeros((0, 13))
        self._views: Optional[Tuple[Any, ...]] = None
        self._data: Optional[mujoco.MjData] = None
        self._next_time: Optional[float] = None  # data.time expected at the next substep [s]
        self._unpickled = False

    # ------------------------------------------------------------------ MJCF
    def body_xml(self, agent: str, robot: RobotParams, rgba: str) -> str:
        # Looks only (no mass, no contacts): the ideal robot's span (its rotor disc reaches 2 radius) in
        # the agent's colour, so that a quadrotor reads as that robot in a frame; the clearance checks
        # still use the sphere of `radius`.
        r = robot.radius
        arm, rotor, hub = QUADROTOR_ARM * r, QUADROTOR_ROTOR * r, 0.45 * r
        d = arm / math.sqrt(2.0)
        mass = 'contype="0" conaffinity="0" mass="0"'
        rotor_rgba = " ".join(rgba.split()[:3] + ["0.45"])  # the agent's colour, translucent
        rotors = "".join(
            f'\n      <geom name="{agent}_rotor_{k}" type="cylinder" '
            f'pos="{sx * d:.17g} {sy * d:.17g} {0.3 * hub:.17g}" '
            f'size="{rotor:.17g} {0.04 * r:.17g}" rgba="{rotor_rgba}" {mass}/>'
            for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))))
        # The rotors' thrust sites, where the airframe puts them (the looks above keep the robot's span).
        sites = "".join(f'\n      <site name="{agent}_rotor_site_{k}" pos="{x:.17g} {y:.17g} 0" size="0.005"/>'
                        for k, (x, y, _) in enumerate(rotor_positions(robot.rotors)))
        jx, jy, jz = robot.inertia
        return f"""
    <body name="{agent}">
      <freejoint name="{agent}_free"/>
      <inertial pos="0 0 0" mass="{robot.mass:.17g}" diaginertia="{jx:.17g} {jy:.17g} {jz:.17g}"/>
      <geom name="{agent}_body" type="box" size="{hub:.17g} {hub:.17g} {0.7 * hub:.17g}" rgba="{rgba}" {mass}/>
      <geom name="{agent}_arm_a" type="capsule" fromto="{-d:.17g} {-d:.17g} 0 {d:.17g} {d:.17g} 0"
            size="{0.12 * r:.17g}" rgba="{rgba}" {mass}/>
      <geom name="{agent}_arm_b" type="capsule" fromto="{-d:.17g} {d:.17g} 0 {d:.17g} {-d:.17g} 0"
            size="{0.12 * r:.17g}" rgba="{rgba}" {mass}/>{rotors}
      <site name="{agent}_attachment" size="0.01"/>{sites}
    </body>"""

    def actuator_xml(self, agent: str, robot: RobotParams) -> str:
        # Rotor k: its thrust (the activation, a rotor's state) along body z at its site and its
        # reaction torque about body z (gear); ctrl is the thrust's rate, which the inner loop sets so
        # that the motor follows its first-order law; actearly: the force is the activation after the step.
        gains = QuadrotorGains(robot)
        c = gains.airframe.torque_coefficient
        limits = (f'actlimited="true" actrange="0 {gains.rotor_limit:.17g}"' if robot.rotor_saturation
                  else 'actlimited="false"')
        return "\n".join(f'<general name="{agent}_rotor_{k}" site="{agent}_rotor_site_{k}" '
                          f'gear="0 0 1 0 0 {spin * c:.17g}" dyntype="integrator" gaintype="fixed" gainprm="1" '
                          f'biastype="none" actearly="true" ctrllimited="false" {limits}/>'
                          for k, spin in enumerate(SPINS))

    # ------------------------------------------------------------------ binding
    def state_addresses(self, model: mujoco.MjModel, agent: str) -> Tuple[int, int]:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{agent}_free")
        if joint < 0 or int(model.jnt_type[joint]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ValueError(f"the model has no free joint {agent + '_free'!r}")
        return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])

    def bind(self, model: mujoco.MjModel, agents: Sequence[str], robots: Sequence[RobotParams]) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{agent}_rotor_{k}")
               for agent in agents for k in range(ROTORS)]
        if min(ids) < 0 or ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError("the robots' rotor actuators must be contiguous, robot-major, rotors 0-3")
        acts = [int(model.actuator_actadr[i]) for i in ids]
        if min(acts) < 0 or acts != list(range(acts[0], acts[0] + len(acts))):
            raise ValueError("the robots' rotor activations must be contiguous, robot-major")
        self._ctrl_slice = slice(ids[0], ids[0] + len(ids))
        self._timestep = h = float(model.opt.timestep)
        self._gains = [QuadrotorGains(robot) for robot in robots]
        self._limits = [robot.max_acceleration for robot in robots]
        self._limit_array = np.array(self._limits, dtype=np.float64)
        bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, agent) for agent in agents]
        # Only the robots' rows of xmat are read: bodies first..last, offsets relative to the first.
        self._bodies = slice(min(bodies), max(bodies) + 1)
        self._addresses = []
        for i, (agent, body) in enumerate(zip(agents, bodies)):
            qpos, dof = self.state_addresses(model, agent)
            self._addresses.append((qpos, dof, 9 * (body - min(bodies)), acts[ROTORS * i]))
        self._commands = np.zeros((len(agents), 3))
        self._references = np.zeros((len(agents), 6))
        # The inner loop's constants per robot (lee_substep): addresses, then mass, position gains,
        # half the attitude gains (e_R's 1/2 folded in), minus the rate gains, the gyroscopic
        # coefficients J3 - J2, J1 - J3, J2 - J1, a rotor's limit, the flags, the drag, the motor
        # factors and the mixer.
        addresses, constants = [], []
        for (qpos, dof, xmat, act), gains, robot in zip(self._addresses, self._gains, robots):
            jx, jy, jz = robot.inertia
            airframe = gains.airframe
            mixer = mixer_matrix(airframe)
            if not np.allclose(mixer[:, 0], 0.25, rtol=0.0, atol=1e-12):
                raise ValueError("the mixer must share the collective thrust equally between the rotors")
            addresses.append((qpos, qpos + 1, qpos + 2, dof, dof + 1, dof + 2, dof + 3, dof + 4, dof + 5,
                              xmat, xmat + 9, act))
            constants.append((robot.mass, gains.k_x, gains.k_v, *(0.5 * k for k in gains.k_r),
                              *(-k for k in gains.k_w), jz - jy, jx - jz, jy - jx, gains.rotor_limit,
                              float(robot.rotor_saturation), float(robot.cable_feedforward), airframe.body_drag,
                              motor_factor(airframe.motor_time_constant_up, h),
                              motor_factor(airframe.motor_time_constant_down, h), *mixer.ravel()))
        self._plan_addresses = np.array(addresses, dtype=np.int64).reshape(-1, 12)
        self._plan_gains = np.array(constants, dtype=np.float64).reshape(-1, _GAINS)
        self._data, self._views, self._next_time, self._unpickled = None, None, None, False

    # ------------------------------------------------------------------ commands and state
    def write_commands(self, ctrl: np.ndarray, commands: Sequence[float]) -> None:
        # Kept for the inner loop, which writes ctrl (thrust and torques) every substep.
        self._commands = self.accelerations(np.asarray(commands, dtype=np.float64).reshape(1, -1, 3))[0]

    def accelerations(self, commands: np.ndarray) -> np.ndarray:
        """The commanded accelerations u [m/s², world] of normalised commands: (C, R, 3) commands
        (robot-major, in [-1, 1]) times each robot's ``max_acceleration``, a new (C, R, 3) array."""
        return commands * self._limit_array[:, None]

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """The state was set: start every robot in trim and restart the references from its state.

        Trim: the attitude R_d of the desired force with u = 0 (hover against gravity and the
        cable's current pull, yaw 0), zero body rates, and every rotor at a quarter of the hover
        thrust |F| (clamped to its range; its rate control zero), so that a robot set at rest at an
        equilibrium starts in equilibrium; then the derived quantities are recomputed. The
        commands are cleared (u = 0 until the next :meth:`write_commands`).
        """
        spring = data.qfrc_spring.tolist()
        quaternion = np.empty(4)
        for (qpos, dof, _, act), row in zip(self._addresses, self._plan_gains.tolist()):
            mass, limit, saturation = row[0], row[12], row[13]
            fx, fy, fz = -spring[dof], -spring[dof + 1], mass * GRAVITY - spring[dof + 2]
            rotation = np.array(desired_attitude(fx, fy, fz, (0.0, 0.0, 1.0)))
            mujoco.mju_mat2Quat(quaternion, rotation)
            data.qpos[qpos + 3:qpos + 7] = quaternion
            data.qvel[dof + 3:dof + 6] = 0.0
            rotor = math.sqrt(fx * fx + fy * fy + fz * fz) / ROTORS
            data.act[act:act + ROTORS] = min(rotor, limit) if saturation else rotor
        assert self._ctrl_slice is not None
        data.ctrl[self._ctrl_slice] = 0.0
        mujoco.mj_forward(model, data)
        self._commands = np.zeros_like(self._commands)
        self._attach(data)
        self._anchor(data)

    def _attach(self, data: mujoco.MjData) -> Tuple[Any, ...]:
        """Fetch the views of ``data`` once; a different ``MjData`` than before (not this one
        unpickled) restarts the references at the next substep."""
        if not self._unpickled:
            self._next_time = None
        self._unpickled = False
        self._data = data
        views = self._views = (data.qpos, data.qvel, data.xmat[self._bodies].reshape(-1), data.qfrc_spring,
                               data.act, data.qfrc_applied, data.ctrl)
        return views

    def _anchor(self, data: mujoco.MjData) -> None:
        """Restart the references from the robots' state in ``data``."""
        anchor_references(data.qpos, data.qvel, self._plan_addresses, self._references)
        self._next_time = float(data.time)

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        # Views of an MjData do not survive pickling: the next inner loop fetches them again from
        # the unpickled MjData, and the references carry on.
        state["_views"] = state["_data"] = None
        state["_unpickled"] = True
        state["_references"] = self._references.copy()
        return state

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__dict__.update(state)

    # ------------------------------------------------------------------ the inner loop
    def inner_loop(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Lee's controller for every robot (see the module docstring, :func:`lee_substep`); writes ``ctrl``."""
        time = data.time
        lee_substep(*self._law_arguments(data))
        self._next_time = time + self._timestep

    def run_substeps(self, model: mujoco.MjModel, data: mujoco.MjData, addresses: Tuple[int, int],
                     nstep: int) -> None:
        """:meth:`inner_loop` and a physics substep, `nstep` times, in one compiled call
        (:func:`lee_substeps`). The clock check of :meth:`inner_loop` runs once, before the first
        substep (the substeps then follow one another)."""
        lee_substeps(addresses[0], addresses[1], nstep, *self._law_arguments(data))
        self._next_time = data.time  # MuJoCo's time + h per substep, as inner_loop's bookkeeping adds it

    def _law_arguments(self, data: mujoco.MjData) -> Tuple[Any, ...]:
        """:func:`lee_substep`'s arguments for `data`: its views (fetched once per ``MjData``) and
        the model's arrays, the references first restarted from the state if it was set since the
        last substep (the clock is not where the last substep left it)."""
        views = self._views
        if views is None or data is not self._data:
            views = self._attach(data)
        if data.time != self._next_time:  # the state was set since the last substep
            self._anchor(data)
        assert self._ctrl_slice is not None
        return (*views, self._ctrl_slice.start, self._plan_addresses, self._plan_gains, self._commands,
                self._references, self._timestep, GRAVITY)

    # ------------------------------------------------------------------ read-outs
    def thrusts(self, model: mujoco.MjModel, data: mujoco.MjData, commands: Optional[np.ndarray] = None,
                cable_forces: Optional[np.ndarray] = None) -> List[float]:
        """The collective thrust [N] of each robot's rotors as the last substep applied it (the sum
        of their activations, within [0, T_max] with the clamps on); the trim thrust after a state
        was set (see :meth:`reset`)."""
        act = data.act.tolist()
        return [sum(act[first:first + ROTORS]) for first in self.thrust_activations]

    def rotor_thrusts(self, data: mujoco.MjData) -> np.ndarray:
        """(R, 4) each robot's rotor thrusts T_k [N] as the last substep applied them, agent order."""
        return np.array([data.act[first:first + ROTORS] for first in self.thrust_activations])

    @property
    def thrust_activations(self) -> List[int]:
        """Each robot's first rotor's index in ``act`` (its four rotors follow), agent order."""
        return [act for _, _, _, act in self._addresses]

    def references(self) -> List[List[float]]:
        """(p_ref [m], v_ref [m/s]) of every robot, world frame: the ideal robot the loop tracks."""
        return self._references.tolist()
