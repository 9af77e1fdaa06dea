"""Many copies of the cable model stepped in one MuJoCo call (``mujoco.batch.Batch``).

:class:`BatchedPhysics` is the batched counterpart of :class:`~cable_comanip_env.sim.physics.CablePhysics`:
the same ``MjModel`` (taken from a template ``CablePhysics``, so both simulate exactly the same
system), ``num_envs`` state rows, and named read-outs as ``(num_envs, ...)`` float64 arrays.
``Batch.step`` runs every copy's ``frame_skip`` substeps on ``num_threads`` threads without
Python in between: the same MuJoCo computations as the single env's ``mj_step2 -> mj_step(n-1) ->
mj_step1`` (MuJoCo documents the batch as bit-identical to a loop over one ``MjData`` per copy),
so each copy's state is the single env's, bit for bit (a test).

The beam axis, the anchors and the cable forces at the new state are computed from the state with
MuJoCo's formulas (see :meth:`BatchedPhysics.readouts`) rather than by an extra MuJoCo stage: that
stage would cost a tenth of a step. The physics itself is MuJoCo's, bit for bit.

Quadrotors (a robot model with an inner loop) step one substep per ``Batch.step`` call: before each,
:class:`~cable_comanip_env.sim.batched_inner_loop.BatchedInnerLoop` runs the single env's Lee law
for every copy and writes the copies' ``ctrl``, as the single env's ``inner_loop -> mj_step2 ->
mj_step1`` does. The law's inputs that MuJoCo derives (each robot's attitude matrix and cable force)
are computed from the state rows by the same formulas as the read-outs, so they equal the single
env's to rounding rather than bit for bit, and so do the copies' trajectories (a test, 1e-9).

Frames and units are those of ``CablePhysics``: world-frame positions [m] and velocities [m/s],
the load's angular velocity in the load frame [rad/s], cable forces f_i on the load [N].
"""

from __future__ import annotations

import os
from typing import Dict, List, NamedTuple, Optional, Sequence

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError
from numba import njit

from cable_comanip_env.sim.batched_inner_loop import BatchedInnerLoop, LoopState
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.readouts import readout_columns, state_readouts
from cable_comanip_env.sim.robots.quadrotor import QuadrotorRobot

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


class CopyState(NamedTuple):
    """What some copies carry from step to step: their integration state rows and, for robots
    with an inner loop, that loop's own state (:meth:`BatchedPhysics.save`)."""

    states: np.ndarray            # (n, nstate)
    loop: Optional[LoopState]


def default_threads(num_envs: int) -> int:
    """The batch's threads when the caller gives none: one per 4 copies, at most the CPUs this process
    may use. Measured on a 2-core machine (random actions, physics only): two threads step 8 copies
    in 20 µs per copy against 30 µs on one, 32 copies in 16 µs against 30 µs."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, num_envs // 4))


class BatchedPhysics:
    """``num_envs`` copies of a template's model in one ``mujoco.batch.Batch``.

    Args:
        template: a :class:`CablePhysics` of the scenario (its model, addresses and robot model
            are reused).
        num_envs: copies (>= 1).
        num_threads: the batch's threads (>= 1).

    A robot model with an inner loop (the quadrotor) runs it for every copy before every substep
    (:class:`~cable_comanip_env.sim.batched_inner_loop.BatchedInnerLoop`), one ``Batch.step``
    call per substep; otherwise the ``frame_skip`` substeps run in one call.

    Raises:
        ValueError: a robot model with an inner loop other than the quadrotor's.
    """

    def __init__(self, template: CablePhysics, num_envs: int, num_threads: int):
        robot_model = template.robot_model
        if robot_model.has_inner_loop and not isinstance(robot_model, QuadrotorRobot):
            raise ValueError(f"robot model {robot_model.name!r} runs an inner loop that the batch does not run")
        self.template = template
        self.model = template.model
        self.num_envs = num_envs
        self.num_threads = num_threads
        self.batch = Batch(self.model, nsim=num_envs, nthread=num_threads)
        self.robots = len(template.agents)
        # State fields are live views of the rows; outputs are refreshed after every call.
        self.qpos, self.qvel, self.ctrl = self.batch.bind("qpos"), self.batch.bind("qvel"), self.batch.bind("ctrl")
        self.time = self.batch.bind("time")
        self._robot_q = np.asarray(template._robot_q_list)
        self._robot_v = np.asarray(template._robot_v_list)
        bad = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                mujoco.mjtWarning.mjWARN_BADQACC)]
        self._bad_warnings = np.asarray(bad)
        self._half_timestep = 0.5 * float(self.model.opt.timestep)
        self._layout()
        #: What the read-outs are computed from, as :func:`derived_readouts` takes it: (the batch's
        #: state rows (N, nstate), live; state_columns; anchors_body; stiffness; rest_length).
        self.state_sources = (self.batch.state, self._state_columns, self._anchors_body, self._stiffness,
                              self._rest_length)
        #: What the divergence check reads, as :func:`diverged_copies` takes it around its
        #: expected times and errors: (clocks (N,), half a timestep [s], warning counters (N, W, 2),
        #: the bad-state warnings' indices), the arrays live.
        self.divergence_sources = (self.time, self._half_timestep, self.batch.warning, self._bad_warnings)
        #: The robots' inner loop over the copies (None for robots without one).
        self.inner_loop: Optional[BatchedInnerLoop] = self.make_inner_loop(self.batch)
        if self.inner_loop is None:
            self._ctrl_columns = _ctrl_columns(robot_model, self.model, 3 * self.robots)

    def make_inner_loop(self, batch: Batch) -> Optional[BatchedInnerLoop]:
        """The robots' inner loop over the copies of `batch` (a batch of this model: this one's, or a
        benchmark's bare one), or None for robots without an inner loop."""
        robot_model = self.template.robot_model
        if not isinstance(robot_model, QuadrotorRobot):
            return None
        return BatchedInnerLoop(robot_model, batch, self._state_columns, self._anchors_body, self._stiffness,
                                self._rest_length)

    # ----------------------------------------------------------------- state
    def state_of(self, data: mujoco.MjData) -> np.ndarray:
        """The integration state of an ``MjData`` of the same model (e.g. the template's after its
        ``set_state``): one row of the batch."""
        row = np.empty(self.batch.nstate)
        mujoco.mj_getState(self.model, data, row, STATE_SPEC)
        return row

    def load_states(self, rows: Sequence[int], states: np.ndarray) -> None:
        """Start copies `rows` from integration states (one row each, see :meth:`state_of`): a
        reset (warning counters zeroed), then the state (the next step computes everything from it)."""
        ids = [int(i) for i in rows]
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        self.batch.state[ids] = states
        if self.inner_loop is not None:
            self.inner_loop.restart(ids)

    def save(self, rows: Sequence[int]) -> CopyState:
        """Everything copies `rows` carry from step to step (for :meth:`restore`)."""
        ids = [int(i) for i in rows]
        loop = None if self.inner_loop is None else self.inner_loop.save(ids)
        return CopyState(np.array(self.batch.state[ids], copy=True), loop)

    def restore(self, rows: Sequence[int], saved: CopyState) -> None:
        """Put copies `rows` back where :meth:`save` found them (their integration states and the
        inner loop's references), as if they had not stepped since."""
        ids = [int(i) for i in rows]
        self.load_states(ids, saved.states)
        if self.inner_loop is not None and saved.loop is not None:
            self.inner_loop.load(ids, saved.loop)

    # ----------------------------------------------------------------- stepping
    def write_commands(self, commands: np.ndarray) -> None:
        """The robots' normalised commands, (N, 3R) robot-major in [-1, 1]: into ``ctrl`` (the
        double integrator's ``ctrl`` is the command itself), or to the inner loop."""
        if self.inner_loop is not None:
            self.inner_loop.write_commands(commands)
        else:
            self.ctrl[:, self._ctrl_columns] = commands

    def step(self, nstep: int) -> np.ndarray:
        """Run `nstep` substeps of every copy (``mj_step`` each; no stage beyond them), the inner
        loop of every copy before each substep if the robots have one.

        Returns:
            (N,) bool: copies in which MuJoCo raised an error (they keep their state before the
            call; the others ran). Such a copy has diverged.
        """
        failed = np.zeros(self.num_envs, bool)
        batch, inner_loop = self.batch, self.inner_loop
        if inner_loop is None:
            calls, substeps = 1, nstep
        else:
            calls, substeps = nstep, 1
        for _ in range(calls):
            if inner_loop is not None:
                inner_loop.substep(batch.state)
            try:
                batch.step(nstep=substeps)
            except SimulationError as error:
                failed[np.asarray(error.ids, dtype=int)] = True
        return failed

    def thrusts(self) -> Optional[np.ndarray]:
        """(N, R) each robot's own thrust [N] (the quadrotor's, as its last substep applied it), or
        None for ideal robots (the task computes the thrust they need)."""
        return None if self.inner_loop is None else self.inner_loop.thrusts(self.batch.state)

    # ----------------------------------------------------------------- read-outs
    def flat_readouts(self) -> np.ndarray:
        """Every copy's read-outs row, one new (N, K) float64 array (the columns of
        ``sim.readouts.readout_columns``; :meth:`readouts` names its parts)."""
        flat = self.empty_readouts()
        self.readouts_into(flat, 0, self.num_envs)
        return flat

    def empty_readouts(self) -> np.ndarray:
        """A new (N, K) float64 array for :meth:`readouts_into`."""
        return np.empty((self.num_envs, self._width))

    def readouts_into(self, flat: np.ndarray, start: int, stop: int) -> None:
        """The read-outs rows of copies ``start:stop`` into the same rows of `flat` (N, K) (a
        compiled call that releases the GIL: row ranges may run on different threads)."""
        derived_readouts(self.batch.state[start:stop], self._state_columns, self._anchors_body, self._stiffness,
                         self._rest_length, flat[start:stop])

    def readouts(self) -> BatchReadouts:
        """Every copy's read-outs: views into one new (N, K) float64 array (:attr:`BatchReadouts.flat`).

        Positions, velocities and the load's attitude are the state rows' numbers. The beam axis, the
        anchors and the cable forces are computed from them (:func:`derived_readouts`), with MuJoCo's
        own formulas on the model's own constants (``mju_normalize4``, ``mju_quat2Mat``, the site
        transform, the dead-band tendon spring of eq. (1): f_i = k_i max(|l_i| - l0_i, 0) l_i / |l_i|,
        l_i from the anchor to the robot), so that a step needs no MuJoCo stage beyond the substeps
        themselves; they agree with MuJoCo's ``sensordata`` and ``qfrc_spring`` to rounding (a test: 1e-12).
        """
        flat = self.flat_readouts()
        c = self.columns
        n, r = flat.shape[0], self.robots
        return BatchReadouts(
            robot_positions=flat[:, c["robot_positions"]].reshape(n, r, 3),
            robot_velocities=flat[:, c["robot_velocities"]].reshape(n, r, 3),
            cable_forces=flat[:, c["cable_forces"]].reshape(n, r, 3),
            load_position=flat[:, c["load_position"]], load_quaternion=flat[:, c["load_quaternion"]],
            load_velocity=flat[:, c["load_velocity"]], load_angular_velocity=flat[:, c["load_angular_velocity"]],
            load_axis=flat[:, c["load_axis"]], anchors=flat[:, c["anchors"]].reshape(n, r, 3), flat=flat)

    def _layout(self) -> None:
        """The columns of :attr:`BatchReadouts.flat`, where the state's are read from, and the
        model's constants of the anchors and the cables."""
        t, m = self.template, self.model
        qpos0 = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)  # a state row: time, qpos, qvel, ...
        qvel0 = qpos0 + m.nq
        #: Where qpos and qvel start in a row of ``batch.state``.
        self.state_qpos_column, self.state_qvel_column = qpos0, qvel0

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
        for name, size in (("cable_forces", r3), ("load_axis", 3), ("anchors", r3)):
            self.columns[name] = slice(start, start + size)
            start += size
        self._width = start
        if self.columns != readout_columns(self.robots):  # the one layout the task reads
            raise ValueError(f"the batched read-outs' columns {self.columns} are not sim.readouts'")
        load = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "load")
        if np.any(m.body_pos[load] != 0.0) or np.any(m.body_quat[load] != [1.0, 0.0, 0.0, 0.0]):
            raise ValueError("the load body must sit at the world origin (its joints carry its pose)")
        self._anchors_body = m.site_pos[t.anchor_sites].copy()            # (R, 3), load frame
        tendons = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{a}") for a in t.agents]
        self._stiffness = m.tendon_stiffness[tendons].copy()              # (R,) N/m
        self._rest_length = m.tendon_lengthspring[tendons, 1].copy()      # (R,) m: the dead band's top


@njit(cache=True, nogil=True)
def derived_readouts(state, state_columns, anchors_body, stiffness, rest_length, out):
    """Every copy's read-outs row (``sim.readouts``) into out (N, K) from its integration state row
    (:func:`~cable_comanip_env.sim.readouts.state_readouts` of each copy).

    Args:
        state: (N, nstate) MuJoCo integration states. state_columns: (S,) where the row's first S
            numbers are read from. anchors_body: (R, 3) anchors in the load frame [m].
        stiffness, rest_length: (R,) each cable's k_i [N/m] and l0_i [m].
    """
    for c in range(state.shape[0]):
        state_readouts(state[c], state_columns, anchors_body, stiffness, rest_length, out[c])


@njit(cache=True, nogil=True)
def diverged_copies(time, expected_time, half_timestep, warning, bad_warnings, failed, storage, out):
    """out (N,) bool: the copies that diverged in the last batch call: MuJoCo reset them (a
    non-finite or huge state; see ``CablePhysics.was_reset``), so that each one's clock `time` is
    off `expected_time` [s] by more than `half_timestep` or a `bad_warnings` counter of its `warning`
    (N, W, 2) rows is set; or the call's error `failed` (N,) bool; or its V `storage` (N,) [J] is
    not finite. Returns how many copies diverged. (``BatchedPhysics.divergence_sources`` holds
    the first arguments; the batched task calls this with the task's numbers of each row range.)"""
    count = 0
    for c in range(time.shape[0]):
        flag = failed[c] or abs(time[c] - expected_time[c]) > half_timestep or not np.isfinite(storage[c])
        for w in bad_warnings:
            flag = flag or warning[c, w, 0] != 0
        out[c] = flag
        count += flag
    return count


def _ctrl_columns(robot_model, model: mujoco.MjModel, size: int) -> slice:
    """The robots' ``ctrl`` columns (robot-major, x y z), found by writing through the robot model."""
    probe = np.zeros(model.nu)
    robot_model.write_commands(probe, np.arange(1.0, 1.0 + size))
    columns = np.flatnonzero(probe)
    if columns.size == 0 or not np.array_equal(columns, np.arange(columns[0], columns[0] + columns.size)):
        raise ValueError("the robots' controls are not contiguous in ctrl")
    return slice(int(columns[0]), int(columns[0]) + columns.size)
