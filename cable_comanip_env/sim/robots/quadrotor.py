"""A quadrotor: a rigid body flown by a geometric (SE(3)) controller that tracks the commanded acceleration.

``robot_model = "quadrotor"``. The agents' interface stays that of eq. (2): they command an
acceleration u_Ri [m/s², world frame] divided by ``max_acceleration``. This model realises it
with the airframe of Table I instead of an ideal vehicle.

**Plant.** Each robot is a body on a free joint (position and world-frame linear velocity in
``qpos``/``qvel`` at the joint's addresses, then its attitude quaternion and its body-frame angular
velocity Ω), with the configured mass m_Ri and diagonal inertia J_Ri at the body origin (the CoM,
where the site ``<agent>_attachment`` holds the cable); gravity acts on it (no gravcomp). Four
MuJoCo motors, robot-major in ``ctrl``: the collective thrust f along body z on the site
``<agent>_thrust`` at the CoM (gear ``0 0 1 0 0 0``), ctrl in [0, :data:`THRUST_TO_WEIGHT` m g]
[N], and three torques about the body axes, ctrl in ±τ_max [N m] with τ_max =
:data:`TORQUE_LIMIT_ANGULAR_ACCELERATION` × J_i. The torques act on the free joint's rotational
dofs (gear ``0 0 0 1 0 0`` etc.), which are body-frame: the same torques as on a site at the CoM,
without the per-substep site Jacobian such a transmission costs. Its geoms (hub, two crossed arms,
four rotor discs, inside the sphere of ``radius``) have no mass and no contacts, so the mass and
inertia are exactly the configured ones.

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
  ideal model;
* b3_d = F / |F|, b1_d from a fixed heading (yaw 0: b1_c = e1), R_d = [b1_d, b2_d, b3_d];
  e_R = ½ vee(R_dᵀR - RᵀR_d), e_Ω = Ω (Ω_d = 0: the desired attitude changes slowly against the
  attitude loop, whose lag is then the tracking error the position loop absorbs; measured in
  docs/quadrotor.md);
* thrust f = F · (R e3), clipped to [0, T_max] (so ``ctrl`` holds the applied thrust), torque
  τ = -K_R e_R - K_Ω e_Ω + Ω × JΩ (MuJoCo clips it to ±τ_max).

**Gains**, per robot and scaled by its mass and inertia so that every robot has the same
closed-loop poles (critically damped, ζ = 1):
position k_x = m ω_x², k_v = 2 m ω_x with ω_x = :data:`POSITION_BANDWIDTH` (6 rad/s: it only takes
back the attitude's lag, as u and the cable force are fed forward, and it is as fast as the
load-cable modes, pendulum ~3 rad/s and cable stretch ~7 rad/s); attitude K_R = J ω_R²,
K_Ω = 2 J ω_R per axis with ω_R = :data:`ATTITUDE_BANDWIDTH` (40 rad/s, well above the position
loop (6.7x) and well inside the 500 Hz physics rate: ω_R h = 0.08 at h = 2 ms, while explicit
stepping needs ω_R h << 1).

**Cost.** The substep runs in C (``_lee_loop.c``, built when the package is installed): the same
double operations in the same order as :meth:`QuadrotorRobot.inner_loop`'s Python code, which
stays the specification and runs where the extension is not built, with
``CABLE_COMANIP_PURE_PYTHON=1``, and for the general attitude path (a desired force that vanishes
or points along e1). The Python code is plain floats: ids, addresses and gains are resolved once
in :meth:`bind`, MuJoCo's arrays are read through views fetched once per ``MjData`` (one
``tolist`` each per substep), and ``ctrl`` is written with one ``struct.pack_into`` on its buffer.
"""

from __future__ import annotations

import math
import struct
from typing import Any, Dict, List, Optional, Sequence, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.params import GRAVITY, RobotParams
from cable_comanip_env.sim.compiled import compiled_paths_allowed
from cable_comanip_env.sim.robots.base import RobotModel

try:  # built at install time; optional (inner_loop's Python code is the specification)
    from cable_comanip_env.sim.robots._lee_loop import LeeLoop
except ImportError:  # pragma: no cover - depends on the installation
    LeeLoop = None

#: Thrust limit as a multiple of the robot's weight: T_max = 4 m g (about 40 N for Table I). A
#: hover at the paper's equilibrium needs 1.4-1.5 m g; 4 m g leaves room for the commanded
#: accelerations the admittance baseline asks for. Only extreme commands saturate it.
THRUST_TO_WEIGHT = 4.0
#: Torque limit per axis as an angular acceleration [rad/s²]: τ_max,i = 200 J_i (3 N m for
#: J = 0.015 kg m²), about what four rotors of a ~1 kg quadrotor on 0.2 m arms give.
TORQUE_LIMIT_ANGULAR_ACCELERATION = 200.0
#: Position-loop natural frequency ω_x [rad/s] (see the module docstring).
POSITION_BANDWIDTH = 6.0
#: Attitude-loop natural frequency ω_R [rad/s] (see the module docstring).
ATTITUDE_BANDWIDTH = 40.0
#: Damping ratio of both loops.
DAMPING_RATIO = 1.0
_ACTUATORS = (("thrust", "site", "0 0 1 0 0 0"), ("torque_x", "joint", "0 0 0 1 0 0"),
              ("torque_y", "joint", "0 0 0 0 1 0"), ("torque_z", "joint", "0 0 0 0 0 1"))
_TINY = 1e-9  # |F| [N] below it: keep the current body z; |b3_d x e1| below it: heading from e2


class QuadrotorGains:
    """The inner-loop gains and limits of one robot, derived from its mass and inertia.

    Attributes:
        k_x: position gain [N/m]; k_v: velocity gain [N s/m].
        k_r: attitude gains per body axis [N m/rad]; k_w: angular-rate gains [N m s/rad].
        max_thrust: T_max [N]; max_torque: τ_max per body axis [N m].
    """

    def __init__(self, robot: RobotParams):
        mass, inertia = robot.mass, robot.inertia
        w_x, w_r, zeta = POSITION_BANDWIDTH, ATTITUDE_BANDWIDTH, DAMPING_RATIO
        self.k_x = mass * w_x * w_x
        self.k_v = 2.0 * zeta * w_x * mass
        self.k_r = tuple(j * w_r * w_r for j in inertia)
        self.k_w = tuple(2.0 * zeta * w_r * j for j in inertia)
        self.max_thrust = THRUST_TO_WEIGHT * mass * GRAVITY
        self.max_torque = tuple(TORQUE_LIMIT_ANGULAR_ACCELERATION * j for j in inertia)


def desired_attitude(fx: float, fy: float, fz: float, current_b3: Sequence[float]) -> Tuple[float, ...]:
    """R_d of Lee et al. for the desired force F and heading b1_c = e1, row-major (9 floats).

    b3_d = F / |F| (the current body z if |F| vanishes), b2_d = b3_d x e1 / |b3_d x e1|,
    b1_d = b2_d x b3_d; if b3_d is along e1 (the heading is undefined), b1_c = e2 instead.
    """
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > _TINY:
        x, y, z = fx / norm, fy / norm, fz / norm
    else:
        x, y, z = current_b3
    n = math.sqrt(y * y + z * z)
    if n > _TINY:  # b2 = b3 x e1 / n = (0, z, -y) / n; b1 = b2 x b3
        b1 = (n, -x * y / n, -x * z / n)
        b2 = (0.0, z / n, -y / n)
    else:  # b3 = +-e1: b1_c = e2, b2 = b3 x e2 / |.| = (-z, 0, x) / m, b1 = b2 x b3
        m = math.sqrt(x * x + z * z)
        b2 = (-z / m, 0.0, x / m)
        b1 = (b2[1] * z - b2[2] * y, b2[2] * x - b2[0] * z, b2[0] * y - b2[1] * x)
    return (b1[0], b2[0], x, b1[1], b2[1], y, b1[2], b2[2], z)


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
        # Per robot: (qpos address, dof address, xmat offset, thrust ctrl id) resolved in bind.
        self._addresses: List[Tuple[int, int, int, int]] = []
        self._ctrl_slice: Optional[slice] = None
        self._bodies = slice(0, 0)
        self._pack: Any = None
        self._ctrl_offset = 0
        self._commands: List[Tuple[float, float, float]] = []  # u per robot [m/s^2], world
        self._references: List[List[float]] = []  # per robot [p_ref (3), v_ref (3)]
        self._plan: List[Tuple[Any, ...]] = []  # see bind
        self._compiled: Any = None  # the inner loop in C on the attached MjData, or None (see _attach)
        self._views: Optional[Tuple[Any, ...]] = None
        self._data: Optional[mujoco.MjData] = None
        self._next_time: Optional[float] = None  # data.time expected at the next substep [s]
        self._unpickled = False

    # ------------------------------------------------------------------ MJCF
    def body_xml(self, agent: str, robot: RobotParams, rgba: str) -> str:
        r = robot.radius
        arm, rotor, hub = 0.7 * r, 0.28 * r, 0.25 * r  # everything inside the sphere of `radius`
        d = arm / math.sqrt(2.0)
        mass = 'contype="0" conaffinity="0" mass="0"'
        rotors = "".join(
            f'\n      <geom name="{agent}_rotor_{k}" type="cylinder" '
            f'pos="{sx * d:.17g} {sy * d:.17g} {0.3 * hub:.17g}" '
            f'size="{rotor:.17g} {0.03 * r:.17g}" rgba="0.1 0.1 0.1 0.5" {mass}/>'
            for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))))
        jx, jy, jz = robot.inertia
        return f"""
    <body name="{agent}">
      <freejoint name="{agent}_free"/>
      <inertial pos="0 0 0" mass="{robot.mass:.17g}" diaginertia="{jx:.17g} {jy:.17g} {jz:.17g}"/>
      <geom name="{agent}_body" type="box" size="{hub:.17g} {hub:.17g} {0.4 * hub:.17g}" rgba="{rgba}" {mass}/>
      <geom name="{agent}_arm_a" type="capsule" fromto="{-d:.17g} {-d:.17g} 0 {d:.17g} {d:.17g} 0"
            size="{0.06 * r:.17g}" rgba="0.3 0.3 0.3 1" {mass}/>
      <geom name="{agent}_arm_b" type="capsule" fromto="{-d:.17g} {d:.17g} 0 {d:.17g} {-d:.17g} 0"
            size="{0.06 * r:.17g}" rgba="0.3 0.3 0.3 1" {mass}/>{rotors}
      <site name="{agent}_attachment" size="0.01"/>
      <site name="{agent}_thrust" size="0.005"/>
    </body>"""

    def actuator_xml(self, agent: str, robot: RobotParams) -> str:
        gains = QuadrotorGains(robot)
        ranges = [(0.0, gains.max_thrust)] + [(-t, t) for t in gains.max_torque]
        targets = {"site": f'site="{agent}_thrust"', "joint": f'joint="{agent}_free"'}
        return "\n".join(f'<motor name="{agent}_{what}" {targets[kind]} gear="{gear}" '
                         f'ctrllimited="true" ctrlrange="{lo:.17g} {hi:.17g}"/>'
                         for (what, kind, gear), (lo, hi) in zip(_ACTUATORS, ranges))

    # ------------------------------------------------------------------ binding
    def state_addresses(self, model: mujoco.MjModel, agent: str) -> Tuple[int, int]:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{agent}_free")
        if joint < 0 or int(model.jnt_type[joint]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ValueError(f"the model has no free joint {agent + '_free'!r}")
        return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])

    def bind(self, model: mujoco.MjModel, agents: Sequence[str], robots: Sequence[RobotParams]) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{agent}_{what}")
               for agent in agents for what, _, _ in _ACTUATORS]
        if min(ids) < 0 or ids != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError("the robots' actuators must be contiguous, robot-major: thrust, torque x y z")
        self._ctrl_slice = slice(ids[0], ids[0] + len(ids))
        self._timestep = float(model.opt.timestep)
        self._gains = [QuadrotorGains(robot) for robot in robots]
        self._limits = [robot.max_acceleration for robot in robots]
        bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, agent) for agent in agents]
        # Only the robots' rows of xmat are read: bodies first..last, offsets relative to the first.
        self._bodies = slice(min(bodies), max(bodies) + 1)
        self._addresses = []
        for i, (agent, body) in enumerate(zip(agents, bodies)):
            qpos, dof = self.state_addresses(model, agent)
            self._addresses.append((qpos, dof, 9 * (body - min(bodies)), ids[4 * i]))
        # ctrl is written as raw doubles into its buffer (a third of numpy's list assignment).
        self._pack = struct.Struct(f"={len(ids)}d").pack_into
        self._ctrl_offset = 8 * ids[0]
        self._commands = [(0.0, 0.0, 0.0) for _ in agents]
        self._references = [[0.0] * 6 for _ in agents]
        # The inner loop's constants per robot, unpacked in one go (see inner_loop): addresses,
        # mass, position gains, half the attitude gains (e_R's 1/2 folded in), minus the rate
        # gains, the gyroscopic coefficients J3 - J2, J1 - J3, J2 - J1, the thrust limit.
        self._plan = []
        for (qpos, dof, xmat, _), gains, robot in zip(self._addresses, self._gains, robots):
            jx, jy, jz = robot.inertia
            self._plan.append((qpos, qpos + 1, qpos + 2, dof, dof + 1, dof + 2, dof + 3, dof + 4, dof + 5,
                               xmat, xmat + 9, robot.mass, gains.k_x, gains.k_v,
                               *(0.5 * k for k in gains.k_r), *(-k for k in gains.k_w),
                               jz - jy, jx - jz, jy - jx, gains.max_thrust))
        self._data, self._views, self._next_time, self._unpickled = None, None, None, False
        self._compiled = None

    # ------------------------------------------------------------------ commands and state
    def write_commands(self, ctrl: np.ndarray, commands: Sequence[float]) -> None:
        # Kept for the inner loop, which writes ctrl (thrust and torques) every substep.
        values = [float(c) for c in commands]
        self._commands = [(values[3 * i] * limit, values[3 * i + 1] * limit, values[3 * i + 2] * limit)
                          for i, limit in enumerate(self._limits)]

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """The state was set: start every robot in trim and restart the references from its state.

        Trim: the attitude R_d of the desired force with u = 0 (hover against gravity and the
        cable's current pull, yaw 0) and zero body rates, so that a robot set at rest at an
        equilibrium starts in equilibrium; then the derived quantities are recomputed. The
        commands are cleared (u = 0 until the next :meth:`write_commands`), and the thrust control
        holds the trim thrust |F| (what :meth:`thrusts` reports until the first substep).
        """
        spring = data.qfrc_spring.tolist()
        quaternion = np.empty(4)
        for (qpos, dof, _, thrust), plan in zip(self._addresses, self._plan):
            mass = plan[11]
            fx, fy, fz = -spring[dof], -spring[dof + 1], mass * GRAVITY - spring[dof + 2]
            rotation = np.array(desired_attitude(fx, fy, fz, (0.0, 0.0, 1.0)))
            mujoco.mju_mat2Quat(quaternion, rotation)
            data.qpos[qpos + 3:qpos + 7] = quaternion
            data.qvel[dof + 3:dof + 6] = 0.0
            low, high = model.actuator_ctrlrange[thrust]
            data.ctrl[thrust] = min(max(math.sqrt(fx * fx + fy * fy + fz * fz), low), high)
        mujoco.mj_forward(model, data)
        self._commands = [(0.0, 0.0, 0.0) for _ in self._commands]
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
                               memoryview(data.ctrl).cast("B"))
        self._compiled = None
        if LeeLoop is not None and compiled_paths_allowed():
            assert self._ctrl_slice is not None
            self._compiled = LeeLoop(self._plan, data.qpos, data.qvel, views[2], data.qfrc_spring, data.ctrl,
                                     self._ctrl_slice.start, self._timestep, GRAVITY, _TINY)
        return views

    def _anchor(self, data: mujoco.MjData) -> None:
        """Restart the references from the robots' state in ``data``."""
        q, v = data.qpos.tolist(), data.qvel.tolist()
        for (qpos, dof, _, _), reference in zip(self._addresses, self._references):
            reference[:] = q[qpos:qpos + 3] + v[dof:dof + 3]
        self._next_time = float(data.time)

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        # Views of an MjData do not survive pickling (nor does a struct method): the next inner
        # loop fetches them again from the unpickled MjData, and the references carry on.
        state["_views"] = state["_data"] = state["_pack"] = state["_compiled"] = None
        state["_unpickled"] = True
        return state

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._ctrl_slice is not None:
            self._pack = struct.Struct(f"={self._ctrl_slice.stop - self._ctrl_slice.start}d").pack_into

    # ------------------------------------------------------------------ the inner loop
    def inner_loop(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Lee's controller for every robot (see the module docstring); writes ``ctrl``."""
        time = data.time
        views = self._views
        if views is None or data is not self._data:
            views = self._attach(data)
        if time != self._next_time:  # the state was set since the last substep
            self._anchor(data)
        compiled = self._compiled
        if compiled is not None and compiled.run(self._commands, self._references):
            self._next_time = time + self._timestep  # the same substep in C (_lee_loop.c), bit for bit
            return
        qpos, qvel, xmat, spring, ctrl = views
        q, v, xm, s = qpos.tolist(), qvel.tolist(), xmat.tolist(), spring.tolist()
        h, g = self._timestep, GRAVITY
        out: List[float] = []
        for plan, (ux, uy, uz), ref in zip(self._plan, self._commands, self._references):
            (q0, q1, q2, d0, d1, d2, d3, d4, d5, x0, x9, m, k_x, k_v,
             kr1, kr2, kr3, kw1, kw2, kw3, c1, c2, c3, t_max) = plan
            rpx, rpy, rpz, rvx, rvy, rvz = ref
            # Desired force: feedforward, reference tracking, and the cable's pull (s) cancelled.
            fx = m * ux + k_x * (rpx - q[q0]) + k_v * (rvx - v[d0]) - s[d0]
            fy = m * uy + k_x * (rpy - q[q1]) + k_v * (rvy - v[d1]) - s[d1]
            fz = m * (uz + g) + k_x * (rpz - q[q2]) + k_v * (rvz - v[d2]) - s[d2]
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = xm[x0:x9]
            thrust = fx * r02 + fy * r12 + fz * r22  # F . (R e3)
            thrust = 0.0 if thrust < 0.0 else t_max if thrust > t_max else thrust
            norm = math.sqrt(fx * fx + fy * fy + fz * fz)
            n = 0.0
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
            else:
                e1, e2, e3 = (2.0 * e for e in _attitude_error(
                    desired_attitude(fx, fy, fz, (r02, r12, r22)), (r00, r01, r02, r10, r11, r12, r20, r21, r22)))
            w1, w2, w3 = v[d3], v[d4], v[d5]
            # tau = -K_R e_R - K_W W + W x J W; MuJoCo clamps the torques to their ctrlrange.
            out += (thrust, kw1 * w1 - kr1 * e1 + c1 * w2 * w3, kw2 * w2 - kr2 * e2 + c2 * w3 * w1,
                    kw3 * w3 - kr3 * e3 + c3 * w1 * w2)
            # Advance the reference as MuJoCo advances the ideal robot (semi-implicit Euler).
            rvx += h * ux
            rvy += h * uy
            rvz += h * uz
            ref[:] = (rpx + h * rvx, rpy + h * rvy, rpz + h * rvz, rvx, rvy, rvz)
        self._pack(ctrl, self._ctrl_offset, *out)
        self._next_time = time + h

    # ------------------------------------------------------------------ read-outs
    def thrusts(self, model: mujoco.MjModel, data: mujoco.MjData, commands: Optional[np.ndarray] = None,
                cable_forces: Optional[np.ndarray] = None) -> List[float]:
        """The collective thrust [N] each robot commanded in the last substep (as applied, within
        [0, T_max]); the trim thrust after a state was set (see :meth:`reset`)."""
        ctrl = data.ctrl.tolist()
        return [ctrl[thrust] for _, _, _, thrust in self._addresses]

    def references(self) -> List[List[float]]:
        """(p_ref [m], v_ref [m/s]) of every robot, world frame: the ideal robot the loop tracks."""
        return [list(reference) for reference in self._references]


def _attitude_error(desired: Sequence[float], rotation: Sequence[float]) -> Tuple[float, float, float]:
    """e_R = ½ vee(R_dᵀR - RᵀR_d) for row-major 3x3 matrices (the slow, general path)."""
    d, r = desired, rotation

    def dot(i: int, j: int) -> float:  # (R_dᵀ R)_ij = column i of R_d . column j of R
        return d[i] * r[j] + d[3 + i] * r[3 + j] + d[6 + i] * r[6 + j]

    return 0.5 * (dot(2, 1) - dot(1, 2)), 0.5 * (dot(0, 2) - dot(2, 0)), 0.5 * (dot(1, 0) - dot(0, 1))
