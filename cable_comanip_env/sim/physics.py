"""Named read-outs and state setting on the MuJoCo model of :mod:`cable_comanip_env.sim.scene`.

All ids and addresses are resolved once, by name, at construction. Read-outs return copies,
never views of ``MjData``; the one view is :attr:`CablePhysics.ctrl`, the control input.

Stepping keeps every derived quantity (site positions, tendon lengths, spring forces)
consistent with the *current* state: :meth:`CablePhysics.step` runs ``mj_step2`` (using the
position/velocity stage already computed for this state and the new ``ctrl``), then
``mj_step(nstep - 1)``, then ``mj_step1`` on the final state. That is the same sequence of
physics computations as ``mj_step(nstep)`` followed by the next step's ``mj_step1``, so it costs
no extra physics and reproduces ``mj_step`` bit for bit (a test).
"""

from __future__ import annotations

from typing import List, NamedTuple, Optional

import mujoco
import numpy as np

from cable_comanip_env.sim.scene import build_model
from cable_comanip_env.core.params import AGENTS, EnvConfig


class Snapshot(NamedTuple):
    """The state's read-outs as flat lists of floats ((master, slave) order, world frame)."""

    robot_positions: List[float]        # 6, m
    robot_velocities: List[float]       # 6, m/s
    cable_forces: List[float]           # 6, N, force of each cable on the load
    load_position: List[float]          # 3, m
    load_velocity: List[float]          # 3, m/s
    load_angular_velocity: List[float]  # 3, rad/s, load frame
    load_axis: List[float]              # 3, R_L e1
    anchors: List[float]                # 6, m, b_1 then b_2


class CablePhysics:
    """The simulated system: MuJoCo model and data with named read-outs.

    Frames: positions and linear velocities in the world frame [m, m/s]; the load's angular
    velocity w_L in the load frame [rad/s]; quaternions (w, x, y, z). Arrays with a leading axis
    of 2 are ordered (master, slave). Cable force convention: ``cable_forces()[i]`` is f_i, the
    force of cable i on the load (pointing from anchor i towards robot i); robot i feels -f_i.
    """

    def __init__(self, config: EnvConfig):
        self.config = config
        self.model = build_model(config)
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = mujoco.mj_name2id
        joint = mujoco.mjtObj.mjOBJ_JOINT

        def qpos_slice(joints):
            adr = [int(m.jnt_qposadr[name(m, joint, j)]) for j in joints]
            assert adr == list(range(adr[0], adr[0] + len(adr))), f"joints {joints} are not contiguous"
            return slice(adr[0], adr[0] + len(adr))

        def dof_slice(joints):
            adr = [int(m.jnt_dofadr[name(m, joint, j)]) for j in joints]
            assert adr == list(range(adr[0], adr[0] + len(adr))), f"joints {joints} are not contiguous"
            return slice(adr[0], adr[0] + len(adr))

        robot_joints = [f"{a}_{x}" for a in AGENTS for x in "xyz"]
        self.robot_qpos = qpos_slice(robot_joints)        # (master xyz, slave xyz)
        self.robot_dofs = dof_slice(robot_joints)
        self.load_position_qpos = qpos_slice(["load_x", "load_y", "load_z"])
        self.load_velocity_dofs = dof_slice(["load_x", "load_y", "load_z"])
        rotation_joint = name(m, joint, "load_rotation")
        q0 = int(m.jnt_qposadr[rotation_joint])
        v0 = int(m.jnt_dofadr[rotation_joint])
        self.load_quaternion_qpos = slice(q0, q0 + 4)
        self.load_angular_velocity_dofs = slice(v0, v0 + 3)
        self.load_body = name(m, mujoco.mjtObj.mjOBJ_BODY, "load")
        self.anchor_sites = np.array([name(m, mujoco.mjtObj.mjOBJ_SITE, f"anchor_{a}") for a in AGENTS])
        self.cable_tendons = np.array([name(m, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{a}") for a in AGENTS])
        actuators = [name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{a}_{x}") for a in AGENTS for x in "xyz"]
        assert actuators == list(range(6)), "actuators must be ordered master xyz, slave xyz"

        def sensor_slice(names):
            ids = [name(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in names]
            start = int(m.sensor_adr[ids[0]])
            stop = start + sum(int(m.sensor_dim[i]) for i in ids)
            assert [int(m.sensor_adr[i]) for i in ids] == list(range(start, stop, 3)), f"sensors {names} not contiguous"
            return slice(start, stop)

        self._half_timestep = 0.5 * float(m.opt.timestep)
        self.ctrl = self.data.ctrl  # a view: (master xyz, slave xyz) in [-1, 1]
        self.anchor_sensors = sensor_slice(["anchor_master_position", "anchor_slave_position"])
        self.axis_sensor = sensor_slice(["load_axis"])

    # ----------------------------------------------------------------- stepping
    def forward(self) -> None:
        """Recompute every derived quantity from qpos/qvel (call after setting state)."""
        mujoco.mj_forward(self.model, self.data)

    def step(self, ctrl: Optional[np.ndarray], nstep: int) -> None:
        """Apply `ctrl` (6,) in [-1, 1] (MuJoCo clamps) for `nstep` physics steps.

        ``ctrl=None`` keeps what was written into :attr:`ctrl` (the env's zero-copy path).
        """
        model, data = self.model, self.data
        if ctrl is not None:
            data.ctrl[:] = ctrl
        mujoco.mj_step2(model, data)
        if nstep > 1:
            mujoco.mj_step(model, data, nstep=nstep - 1)
        mujoco.mj_step1(model, data)

    def was_reset(self, expected_time: float) -> bool:
        """True if MuJoCo reset the data during the last steps.

        MuJoCo answers a non-finite or huge (> 1e10) position, velocity or acceleration by
        resetting the data (time back to 0) and carrying on, so a time that is not the
        expected one means the simulation diverged. A non-finite state at the end of a step
        is caught by the env through the storage function, which depends on every state
        variable.
        """
        return abs(self.data.time - expected_time) > self._half_timestep

    def snapshot(self) -> Snapshot:
        """All per-step read-outs in one pass, as Python floats (the env's hot path)."""
        data = self.data
        q = data.qpos.tolist()
        v = data.qvel.tolist()
        spring = data.qfrc_spring[self.robot_dofs].tolist()
        sensors = data.sensordata.tolist()
        return Snapshot(
            q[self.robot_qpos], v[self.robot_dofs], [-x for x in spring],
            q[self.load_position_qpos], v[self.load_velocity_dofs], v[self.load_angular_velocity_dofs],
            sensors[self.axis_sensor], sensors[self.anchor_sensors])

    def __getstate__(self):
        state = self.__dict__.copy()
        del state["ctrl"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.ctrl = self.data.ctrl

    # ----------------------------------------------------------------- read-outs
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    def robot_positions(self) -> np.ndarray:
        """p_Ri, (2, 3) [m], world."""
        return self.data.qpos[self.robot_qpos].reshape(2, 3).copy()

    def robot_velocities(self) -> np.ndarray:
        """dp_Ri/dt, (2, 3) [m/s], world."""
        return self.data.qvel[self.robot_dofs].reshape(2, 3).copy()

    def cable_forces(self) -> np.ndarray:
        """f_i, (2, 3) [N], world: minus the spring force MuJoCo applies to robot i."""
        return -self.data.qfrc_spring[self.robot_dofs].reshape(2, 3)

    def cable_lengths(self) -> np.ndarray:
        """|l_i|, (2,) [m]."""
        return self.data.ten_length[self.cable_tendons].copy()

    def anchor_positions(self) -> np.ndarray:
        """b_i, (2, 3) [m], world."""
        return self.data.site_xpos[self.anchor_sites].copy()

    def load_position(self) -> np.ndarray:
        """p_L, (3,) [m], world."""
        return self.data.qpos[self.load_position_qpos].copy()

    def load_quaternion(self) -> np.ndarray:
        """Attitude of the load, unit quaternion (w, x, y, z), world from load frame."""
        return self.data.qpos[self.load_quaternion_qpos].copy()

    def load_rotation(self) -> np.ndarray:
        """R_L, (3, 3), world from load frame."""
        return self.data.xmat[self.load_body].reshape(3, 3).copy()

    def load_velocity(self) -> np.ndarray:
        """v_L, (3,) [m/s], world."""
        return self.data.qvel[self.load_velocity_dofs].copy()

    def load_angular_velocity(self) -> np.ndarray:
        """w_L, (3,) [rad/s], load frame."""
        return self.data.qvel[self.load_angular_velocity_dofs].copy()

    # ----------------------------------------------------------------- state
    def set_state(self, robot_positions, load_position, load_quaternion, robot_velocities=None,
                  load_velocity=None, load_angular_velocity=None, time: float = 0.0) -> None:
        """Set the full state (velocities default to rest) and recompute derived quantities."""
        data = self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[self.robot_qpos] = np.asarray(robot_positions, dtype=float).reshape(6)
        data.qpos[self.load_position_qpos] = load_position
        quaternion = np.asarray(load_quaternion, dtype=float)
        data.qpos[self.load_quaternion_qpos] = quaternion / np.linalg.norm(quaternion)
        if robot_velocities is not None:
            data.qvel[self.robot_dofs] = np.asarray(robot_velocities, dtype=float).reshape(6)
        if load_velocity is not None:
            data.qvel[self.load_velocity_dofs] = load_velocity
        if load_angular_velocity is not None:
            data.qvel[self.load_angular_velocity_dofs] = load_angular_velocity
        data.time = time
        self.forward()
