"""Named read-outs and state setting on the MuJoCo model of :mod:`cable_comanip_env.sim.scene`.

All ids and addresses are resolved once, by name, at construction. Read-outs return copies,
never views of ``MjData``; the one view is :attr:`CablePhysics.ctrl`, the control input.

Stepping keeps every derived quantity (site positions, tendon lengths, spring forces)
consistent with the *current* state: :meth:`CablePhysics.step` runs ``mj_step2`` (using the
position/velocity stage already computed for this state and the new ``ctrl``), then
``mj_step(nstep - 1)``, then ``mj_step1`` on the final state (one compiled call,
:func:`cable_comanip_env.sim.native.substeps`). That is the same sequence of
physics computations as ``mj_step(nstep)`` followed by the next step's ``mj_step1``, so it costs
no extra physics and reproduces ``mj_step`` bit for bit (a test).
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Union

import mujoco
import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.sim import native
from cable_comanip_env.sim.readouts import READOUT_FIELDS, gather_readouts, readout_columns
from cable_comanip_env.sim.robots import RobotModel, make_robot_model
from cable_comanip_env.sim.scene import build_model


def _contiguous(addresses: Sequence[int], what: str) -> slice:
    addresses = list(addresses)
    if addresses != list(range(addresses[0], addresses[0] + len(addresses))):
        raise ValueError(f"{what} are not contiguous: {addresses}")
    return slice(addresses[0], addresses[0] + len(addresses))


def _index(addresses: Sequence[int]) -> Union[slice, np.ndarray]:
    """A slice where the addresses are contiguous (the fast path), else an index array."""
    addresses = list(addresses)
    if addresses == list(range(addresses[0], addresses[0] + len(addresses))):
        return slice(addresses[0], addresses[0] + len(addresses))
    return np.array(addresses)


class CablePhysics:
    """The simulated system: MuJoCo model and data with named read-outs.

    Frames: positions and linear velocities in the world frame [m, m/s]; the load's angular
    velocity w_L in the load frame [rad/s]; quaternions (w, x, y, z). Per-robot arrays have a
    leading axis of N robots in the config's agent order (robot 0 the master). Cable force
    convention: ``cable_forces()[i]`` is f_i, the force of cable i on the load (pointing from
    anchor i towards robot i); robot i feels -f_i.

    Args:
        config: the plant.
        robot_model: how robots are built and commanded (default: the double integrator).
    """

    def __init__(self, config: EnvConfig, robot_model: Optional[RobotModel] = None):
        self.config = config
        self.agents = tuple(config.agents)
        self.robot_model = robot_model or make_robot_model()
        self.model = build_model(config, self.robot_model)
        self.data = mujoco.MjData(self.model)
        m = self.model
        n = len(self.agents)
        name = mujoco.mj_name2id
        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.robot_model.bind(m, self.agents, config.robots)
        addresses = [self.robot_model.state_addresses(m, agent) for agent in self.agents]
        # Robot-major 3-blocks: a slice when contiguous across robots (slide joints), else an
        # index array (a free joint's quaternion sits between two robots' positions).
        self.robot_qpos = _index([q + k for q, _ in addresses for k in range(3)])
        self.robot_dofs = _index([d + k for _, d in addresses for k in range(3)])
        self._robot_q_list = [int(q + k) for q, _ in addresses for k in range(3)]
        self._robot_v_list = [int(d + k) for _, d in addresses for k in range(3)]
        self._robot_slices = isinstance(self.robot_qpos, slice) and isinstance(self.robot_dofs, slice)

        def joint_slice(joints, address):
            return _contiguous([int(address[name(m, joint, j)]) for j in joints], f"joints {joints}")

        load_joints = ["load_x", "load_y", "load_z"]
        self.load_position_qpos = joint_slice(load_joints, m.jnt_qposadr)
        self.load_velocity_dofs = joint_slice(load_joints, m.jnt_dofadr)
        rotation_joint = name(m, joint, "load_rotation")
        q0, v0 = int(m.jnt_qposadr[rotation_joint]), int(m.jnt_dofadr[rotation_joint])
        self.load_quaternion_qpos = slice(q0, q0 + 4)
        self.load_angular_velocity_dofs = slice(v0, v0 + 3)
        self.load_body = name(m, mujoco.mjtObj.mjOBJ_BODY, "load")
        self.anchor_sites = np.array([name(m, mujoco.mjtObj.mjOBJ_SITE, f"anchor_{a}") for a in self.agents])

        def sensor_slice(names):
            ids = [name(m, mujoco.mjtObj.mjOBJ_SENSOR, s) for s in names]
            return _contiguous([int(m.sensor_adr[i]) + k for i in ids for k in range(int(m.sensor_dim[i]))],
                               f"sensors {names}")

        self.anchor_sensors = sensor_slice([f"anchor_{a}_position" for a in self.agents])
        self.axis_sensor = sensor_slice(["load_axis"])
        self._shape = (n, 3)
        self._half_timestep = 0.5 * float(m.opt.timestep)
        bad = sorted(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                      mujoco.mjtWarning.mjWARN_BADQACC))
        self._bad_state_warnings = _contiguous(bad, "MuJoCo's bad-state warnings")
        # state_vector(): indices into (qpos, qvel, qfrc_spring) concatenated, and where the
        # spring forces (to be negated into cable forces) land.
        nq, nv = m.nq, m.nv

        def indices(index, base: int) -> List[int]:
            if isinstance(index, slice):
                return [base + k for k in range(index.start, index.stop)]
            return [base + int(k) for k in index]

        spring = indices(self.robot_dofs, nq + nv)
        self._state_index = np.array(
            indices(self.robot_qpos, 0) + indices(self.robot_dofs, nq) + spring
            + indices(self.load_position_qpos, 0) + indices(self.load_quaternion_qpos, 0)
            + indices(self.load_velocity_dofs, nq) + indices(self.load_angular_velocity_dofs, nq))
        self._state_forces = slice(6 * n, 6 * n + len(spring))
        # readouts(): indices into (qpos, qvel, qfrc_spring, sensordata) concatenated, in the
        # layout of sim.readouts; the spring forces are negated into cable forces.
        sensors = nq + 2 * nv
        parts = {"robot_positions": indices(self.robot_qpos, 0), "robot_velocities": indices(self.robot_dofs, nq),
                 "load_position": indices(self.load_position_qpos, 0),
                 "load_quaternion": indices(self.load_quaternion_qpos, 0),
                 "load_velocity": indices(self.load_velocity_dofs, nq),
                 "load_angular_velocity": indices(self.load_angular_velocity_dofs, nq), "cable_forces": spring,
                 "load_axis": indices(self.axis_sensor, sensors), "anchors": indices(self.anchor_sensors, sensors)}
        self._readout_index = np.array([i for field in READOUT_FIELDS for i in parts[field]])
        self._readout_forces = readout_columns(n)["cable_forces"]
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the MjData arrays the hot path reads (fetching one from ``data`` costs a
        binding call each time; the arrays live as long as the MjData)."""
        data = self.data
        self.ctrl = data.ctrl  # a view; written by the robot model
        #: The model's and the data's C addresses, for compiled code (:mod:`cable_comanip_env.sim.native`).
        self.addresses = (self.model._address, data._address)
        self._warning_counts = data.warning.number  # MjData's warning counters
        self._qpos, self._qvel = data.qpos, data.qvel
        self._spring, self._sensordata = data.qfrc_spring, data.sensordata
        forces = self._readout_forces
        #: What ``sim.readouts.gather_readouts`` reads a read-outs row from (views of this MjData).
        self.readout_sources = (self._qpos, self._qvel, self._spring, self._sensordata, self._readout_index,
                                forces.start, forces.stop)

    # ----------------------------------------------------------------- stepping
    def forward(self) -> None:
        """Recompute every derived quantity from qpos/qvel (call after setting state)."""
        mujoco.mj_forward(self.model, self.data)

    def thrusts(self, commands: Optional[np.ndarray] = None,
                cable_forces: Optional[np.ndarray] = None) -> List[float]:
        """Each robot's thrust magnitude [N], agent order (see :meth:`RobotModel.thrusts`); the
        last commands and the cable forces, when the caller has them, save reading them again."""
        return self.robot_model.thrusts(self.model, self.data, commands, cable_forces)

    def write_commands(self, commands: Sequence[float]) -> None:
        """Write the robots' commands (3N floats in [-1, 1], robot-major: the commanded
        accelerations divided by each robot's ``max_acceleration``) through the robot model."""
        self.robot_model.write_commands(self.ctrl, commands)

    def step(self, ctrl: Optional[np.ndarray], nstep: int) -> None:
        """Run `nstep` physics substeps with the controls in :attr:`ctrl`.

        Args:
            ctrl: raw MuJoCo controls to write first (MuJoCo clamps them), or None to keep what
                :meth:`write_commands` wrote (the env's path).
            nstep: physics substeps.

        A robot model with an inner loop runs it before every substep
        (:meth:`RobotModel.run_substeps`, one compiled call for the quadrotor); otherwise the
        substeps run in one compiled call (:func:`cable_comanip_env.sim.native.substeps`).
        """
        model, data = self.model, self.data
        if ctrl is not None:
            data.ctrl[:] = ctrl
        if self.robot_model.has_inner_loop:
            self.robot_model.run_substeps(model, data, self.addresses, nstep)
            return
        native.substeps(*self.addresses, nstep)

    def bad_state_warnings(self) -> int:
        """How many times MuJoCo has flagged a non-finite or huge (> 1e10) position, velocity
        or acceleration since the last :meth:`set_state` (it then resets the data and carries on)."""
        counts = self._warning_counts.tolist()[self._bad_state_warnings]
        return counts[0] + counts[1] + counts[2]

    def was_reset(self, expected_time: float) -> bool:
        """True if MuJoCo reset the data during the last steps (the simulation diverged).

        MuJoCo answers a non-finite or huge position, velocity or acceleration by resetting the
        data and carrying on; its warning counters and the clock both show it (a reset in the
        first substep after :meth:`set_state` leaves the clock almost right, so the counters are
        the reliable sign).
        """
        return abs(self.data.time - expected_time) > self._half_timestep or self.bad_state_warnings() > 0

    def readouts(self) -> np.ndarray:
        """The state's read-outs as one new (1, K) float64 row (:mod:`cable_comanip_env.sim.readouts`):
        the positions, velocities and attitude from qpos/qvel, the cable forces from MuJoCo's spring
        forces, the beam axis and the anchors from its sensors."""
        out = np.empty((1, self._readout_index.size))
        gather_readouts(*self.readout_sources, out)
        return out

    def __getstate__(self):
        state = self.__dict__.copy()
        for view in ("ctrl", "_warning_counts", "_qpos", "_qvel", "_spring", "_sensordata", "readout_sources"):
            del state[view]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_views()

    def state_vector(self) -> np.ndarray:
        """The physical state in one new float64 array: robot positions (3N), robot velocities
        (3N), cable forces f_i (3N), load position (3), load quaternion (4), load velocity (3),
        load angular velocity (3, load frame); the numbers of the read-outs below, in three NumPy
        calls instead of seven."""
        state = np.concatenate((self._qpos, self._qvel, self._spring))[self._state_index]
        np.negative(state[self._state_forces], out=state[self._state_forces])
        return state

    # ----------------------------------------------------------------- read-outs
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    def robot_positions(self) -> np.ndarray:
        """p_Ri, (N, 3) [m], world."""
        return self.data.qpos[self.robot_qpos].reshape(self._shape).copy()

    def robot_velocities(self) -> np.ndarray:
        """dp_Ri/dt, (N, 3) [m/s], world."""
        return self.data.qvel[self.robot_dofs].reshape(self._shape).copy()

    def cable_forces(self) -> np.ndarray:
        """f_i, (N, 3) [N], world: minus the spring force MuJoCo applies to robot i."""
        return -self.data.qfrc_spring[self.robot_dofs].reshape(self._shape)

    def anchor_positions(self) -> np.ndarray:
        """b_i, (N, 3) [m], world."""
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
        data.qpos[self.robot_qpos] = np.asarray(robot_positions, dtype=float).ravel()
        data.qpos[self.load_position_qpos] = load_position
        quaternion = np.asarray(load_quaternion, dtype=float)
        data.qpos[self.load_quaternion_qpos] = quaternion / np.linalg.norm(quaternion)
        if robot_velocities is not None:
            data.qvel[self.robot_dofs] = np.asarray(robot_velocities, dtype=float).ravel()
        if load_velocity is not None:
            data.qvel[self.load_velocity_dofs] = load_velocity
        if load_angular_velocity is not None:
            data.qvel[self.load_angular_velocity_dofs] = load_angular_velocity
        data.time = time
        self.forward()
        self.robot_model.reset(self.model, data)
