"""Many copies of the cable model stepped in one MuJoCo call (``mujoco.batch.Batch``).

:class:`BatchedPhysics` is the batched counterpart of :class:`~cable_comanip_env.sim.physics.CablePhysics`:
the same ``MjModel`` (taken from a template ``CablePhysics``, so both simulate exactly the same
system), ``num_envs`` state rows, and named read-outs as ``(num_envs, ...)`` float64 arrays.
``Batch.step`` runs every copy's ``frame_skip`` substeps on ``num_threads`` threads without
Python in between, then computes the position and velocity stages at the new state
(``mjSTAGE_VEL``), exactly as the single env's ``mj_step2 -> mj_step(n-1) -> mj_step1``: MuJoCo
documents the batch as bit-identical to a loop over one ``MjData`` per copy, and a test checks it
against the single env.

Frames and units are those of ``CablePhysics``: world-frame positions [m] and velocities [m/s],
the load's angular velocity in the load frame [rad/s], cable forces f_i on the load [N].
"""

from __future__ import annotations

import os
from typing import Dict, List, NamedTuple, Sequence

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from cable_comanip_env.sim.physics import CablePhysics

#: MuJoCo's full integration state: what one row of the batch holds.
STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


class BatchReadouts(NamedTuple):
    """The per-step read-outs of every copy, float64, world frame (leading axis: copies).

    The fields are views into :attr:`flat`: write into none of them."""

    robot_positions: np.ndarray        # (N, R, 3) m
    robot_velocities: np.ndarray       # (N, R, 3) m/s
    cable_forces: np.ndarray           # (N, R, 3) N, force of each cable on the load
    load_position: np.ndarray          # (N, 3) m
    load_quaternion: np.ndarray        # (N, 4) (w, x, y, z)
    load_velocity: np.ndarray          # (N, 3) m/s
    load_angular_velocity: np.ndarray  # (N, 3) rad/s, load frame
    load_axis: np.ndarray              # (N, 3) R_L e1
    anchors: np.ndarray                # (N, R, 3) m
    #: All of the above are views into this (N, K) array; ``BatchedPhysics.columns`` names its columns.
    flat: np.ndarray


def default_threads(num_envs: int) -> int:
    """The batch's threads when the caller gives none: the CPUs this process may use, at most one
    per copy."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, num_envs))


class BatchedPhysics:
    """``num_envs`` copies of a template's model in one ``mujoco.batch.Batch``.

    Args:
        template: a :class:`CablePhysics` of the scenario (its model, addresses and robot model
            are reused).
        num_envs: copies (>= 1).
        num_threads: the batch's threads (>= 1).

    Raises:
        ValueError: the robot model runs a Python inner loop at every substep (the quadrotor),
            which one batched call cannot run.
    """

    def __init__(self, template: CablePhysics, num_envs: int, num_threads: int):
        if template.robot_model.has_inner_loop:
            raise ValueError(f"robot model {template.robot_model.name!r} runs an inner loop at every physics step; "
                             "a mujoco.batch call cannot run it")
        self.template = template
        self.model = template.model
        self.num_envs = num_envs
        self.num_threads = num_threads
        self.batch = Batch(self.model, nsim=num_envs, nthread=num_threads, persistent=True)
        self.robots = len(template.agents)
        # State fields are live views of the rows; outputs are refreshed after every call.
        self.qpos, self.qvel, self.ctrl = self.batch.bind("qpos"), self.batch.bind("qvel"), self.batch.bind("ctrl")
        self.time = self.batch.bind("time")
        self._spring = self.batch.bind("qfrc_spring")
        self._sensors = self.batch.bind("sensordata")
        self._robot_q = np.asarray(template._robot_q_list)
        self._robot_v = np.asarray(template._robot_v_list)
        self._ctrl_columns = _ctrl_columns(template.robot_model, self.model, 3 * self.robots)
        bad = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                mujoco.mjtWarning.mjWARN_BADQACC)]
        self._bad_warnings = np.asarray(bad)
        self._half_timestep = 0.5 * float(self.model.opt.timestep)
        self._layout()

    # ----------------------------------------------------------------- state
    def state_of(self, data: mujoco.MjData) -> np.ndarray:
        """The integration state of an ``MjData`` of the same model (e.g. the template's after its
        ``set_state``): one row of the batch."""
        row = np.empty(self.batch.nstate)
        mujoco.mj_getState(self.model, data, row, STATE_SPEC)
        return row

    def load_states(self, rows: Sequence[int], states: np.ndarray) -> None:
        """Start copies `rows` from integration states (one row each, see :meth:`state_of`): a
        reset (warning counters zeroed), the state, then the position and velocity stages."""
        ids = [int(i) for i in rows]
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        self.batch.state[ids] = states
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL.value)

    # ----------------------------------------------------------------- stepping
    def write_commands(self, commands: np.ndarray) -> None:
        """The robots' normalised commands, (N, 3R) robot-major in [-1, 1], into ``ctrl`` (the
        double integrator's ``ctrl`` is the command itself)."""
        self.ctrl[:, self._ctrl_columns] = commands

    def step(self, nstep: int) -> np.ndarray:
        """Run `nstep` substeps of every copy, then the position/velocity stages.

        Returns:
            (N,) bool: copies in which MuJoCo raised an error (they keep their state before the
            call; the others ran). Such a copy has diverged.
        """
        failed = np.zeros(self.num_envs, bool)
        try:
            self.batch.step(nstep=nstep, stage=mujoco.mjtStage.mjSTAGE_VEL.value)
        except SimulationError as error:
            failed[np.asarray(error.ids, dtype=int)] = True
        return failed

    def diverged(self, expected_time: np.ndarray) -> np.ndarray:
        """(N,) bool: copies MuJoCo reset during the last call (a non-finite or huge state), read
        from their bad-state warning counters and their clocks (see ``CablePhysics.was_reset``)."""
        warnings = self.batch.warning[:, self._bad_warnings, 0].sum(axis=1)
        return (warnings > 0) | (np.abs(self.time - expected_time) > self._half_timestep)

    # ----------------------------------------------------------------- read-outs
    def readouts(self) -> BatchReadouts:
        """Every copy's read-outs: views into one new (N, K) float64 array (:attr:`BatchReadouts.flat`),
        gathered from the state rows, the spring forces and the sensors in three calls."""
        flat = np.concatenate((self.batch.state[:, self._state_columns], self._spring[:, self._robot_v],
                               self._sensors[:, self._sensor_columns]), axis=1)
        forces = flat[:, self._force_columns]
        np.negative(forces, out=forces)  # the cable's pull on the robot is -f_i
        n, r = flat.shape[0], self.robots
        c = self.columns
        return BatchReadouts(
            robot_positions=flat[:, c["robot_positions"]].reshape(n, r, 3),
            robot_velocities=flat[:, c["robot_velocities"]].reshape(n, r, 3),
            cable_forces=forces.reshape(n, r, 3),
            load_position=flat[:, c["load_position"]], load_quaternion=flat[:, c["load_quaternion"]],
            load_velocity=flat[:, c["load_velocity"]], load_angular_velocity=flat[:, c["load_angular_velocity"]],
            load_axis=flat[:, c["load_axis"]], anchors=flat[:, c["anchors"]].reshape(n, r, 3), flat=flat)

    def _layout(self) -> None:
        """The columns of :attr:`BatchReadouts.flat` and where each is read from."""
        t, m = self.template, self.model
        qpos0 = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)  # a state row: time, qpos, qvel, ...
        qvel0 = qpos0 + m.nq

        def of(part: slice) -> List[int]:
            return list(range(part.start, part.stop))

        r3 = 3 * self.robots
        state_parts = [("robot_positions", [qpos0 + i for i in t._robot_q_list]),
                       ("robot_velocities", [qvel0 + i for i in t._robot_v_list]),
                       ("load_position", [qpos0 + i for i in of(t.load_position_qpos)]),
                       ("load_quaternion", [qpos0 + i for i in of(t.load_quaternion_qpos)]),
                       ("load_velocity", [qvel0 + i for i in of(t.load_velocity_dofs)]),
                       ("load_angular_velocity", [qvel0 + i for i in of(t.load_angular_velocity_dofs)])]
        self.columns: Dict[str, slice] = {}
        start = 0
        for name, indices in state_parts:
            self.columns[name] = slice(start, start + len(indices))
            start += len(indices)
        self._state_columns = np.array([i for _, indices in state_parts for i in indices])
        self.columns["cable_forces"] = self._force_columns = slice(start, start + r3)
        start += r3
        self._sensor_columns = np.array(of(t.axis_sensor) + of(t.anchor_sensors))
        self.columns["load_axis"] = slice(start, start + 3)
        self.columns["anchors"] = slice(start + 3, start + 3 + r3)


def _ctrl_columns(robot_model, model: mujoco.MjModel, size: int) -> slice:
    """The robots' ``ctrl`` columns (robot-major, x y z), found by writing through the robot model."""
    probe = np.zeros(model.nu)
    robot_model.write_commands(probe, np.arange(1.0, 1.0 + size))
    columns = np.flatnonzero(probe)
    if columns.size == 0 or not np.array_equal(columns, np.arange(columns[0], columns[0] + columns.size)):
        raise ValueError("the robots' controls are not contiguous in ctrl")
    return slice(int(columns[0]), int(columns[0]) + columns.size)
