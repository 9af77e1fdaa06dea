"""The quadrotor's inner loop for every copy of a ``mujoco.batch.Batch``.

:class:`BatchedInnerLoop` is the batched counterpart of
:meth:`QuadrotorRobot.inner_loop <cable_comanip_env.sim.robots.quadrotor.QuadrotorRobot.inner_loop>`:
before every physics substep, :func:`lee_copies` runs the one implementation of Lee's law,
:func:`~cable_comanip_env.sim.robots.quadrotor.lee_substep`, once per copy, on that copy's state
row, and writes the copy's ``ctrl`` (four rotor thrust rates [N/s] per robot) and the robots' body
drag (``qfrc_applied``) into the row; the rotor thrusts are the row's ``act``.

What the law reads, and where it comes from here (the single env reads them from its ``MjData``):

* positions [m], world-frame linear velocities [m/s] and body-frame angular velocities [rad/s]:
  the row's ``qpos`` and ``qvel``, the same numbers;
* each robot's attitude R (world from body): :func:`~cable_comanip_env.sim.readouts.quaternion_rotation`
  of its free joint's quaternion, MuJoCo's ``mju_normalize4`` and ``mju_quat2Mat`` (the single env
  reads MuJoCo's ``xmat``);
* each cable's force on the load f_i [N, world]: :func:`~cable_comanip_env.sim.readouts.state_readouts`,
  the batched env's read-outs of the state (the single env reads -``qfrc_spring`` at the robot's
  translational dofs, which is the same force to rounding).

So the copies' inputs equal the single env's to rounding (~1e-16 relative), not bit for bit,
and their trajectories follow the single env's to a tolerance (1e-9 in the tests, see
docs/batched.md) rather than exactly. Computing R and f_i from the state costs a few arithmetic
operations; asking MuJoCo for ``xmat`` and ``qfrc_spring`` at the new state would cost a
position-velocity stage per substep (``Batch.step(stage=mjSTAGE_VEL)``, ~70 % of a substep).

The per-copy state :class:`QuadrotorRobot` keeps for its one ``MjData`` is kept here per copy: the
commanded accelerations u (C, R, 3) [m/s²], the references (p_ref, v_ref) (C, R, 6) and the clock
expected at the next substep (C,) [s]. As in the single env, a copy whose clock did not advance by
exactly one physics step since its last substep (a new episode's state, or MuJoCo's reset of a
diverged copy) restarts its references from its state first
(:func:`~cable_comanip_env.sim.robots.quadrotor.anchor_references`, the single env's function).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
from mujoco.batch import Batch
from numba import njit

from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.readouts import quaternion_rotation, readout_offsets, state_readouts
from cable_comanip_env.sim.robots.quadrotor import ROTORS, QuadrotorRobot, anchor_references, lee_substep


class LoopState(NamedTuple):
    """The inner loop's own state of some copies (rows of :class:`BatchedInnerLoop`'s arrays)."""

    commands: np.ndarray    # (n, R, 3) u [m/s²], world
    references: np.ndarray  # (n, R, 6) p_ref [m], v_ref [m/s], world
    next_time: np.ndarray   # (n,) the clock expected at the next substep [s]


@njit(cache=True, nogil=True, error_model="numpy")
def lee_copies(state, qpos0, nq, qvel0, nv, ctrl0, nu, act0, na, applied0, state_columns, anchors_body, stiffness,
               rest_length, readouts, xmat, spring, ctrl_start, addresses, gains, commands, references, next_time, h,
               g):
    """Lee's controller of every copy before a physics substep: ``lee_substep`` on each state row.

    Args:
        state: (N, nstate) the batch's integration states (time first); each row's ``ctrl`` is written.
        qpos0, nq, qvel0, nv, ctrl0, nu, act0, na, applied0: where ``qpos``, ``qvel``, ``ctrl``, ``act``
            and ``qfrc_applied`` start in a row, and their sizes (``qfrc_applied``'s is nv).
        state_columns, anchors_body, stiffness, rest_length: ``state_readouts``'s constants.
        readouts: (K,), xmat: (9 B,) and spring: (nv,) scratch (one copy's read-outs row, the robots'
            rotations at the offsets of ``addresses`` and minus the cable forces at the robots' dofs).
        ctrl_start, addresses, gains, h, g: ``lee_substep``'s. commands: (N, R, 3), references: (N, R, 6)
            each copy's; next_time: (N,) each copy's expected clock [s]; both updated in place.
    """
    robots = addresses.shape[0]
    forces = readout_offsets(robots)[6]
    for c in range(state.shape[0]):
        row = state[c]
        qpos, qvel = row[qpos0:qpos0 + nq], row[qvel0:qvel0 + nv]
        state_readouts(row, state_columns, anchors_body, stiffness, rest_length, readouts)
        for i in range(robots):
            a = addresses[i]
            q = a[0] + 3  # the free joint's quaternion follows its position
            rotation = quaternion_rotation(qpos[q], qpos[q + 1], qpos[q + 2], qpos[q + 3])
            for k in range(9):
                xmat[a[9] + k] = rotation[k]
            for k in range(3):
                spring[a[3 + k]] = -readouts[forces + 3 * i + k]
        time = row[0]
        if time != next_time[c]:  # the state was set since the last substep
            anchor_references(qpos, qvel, addresses, references[c])
        lee_substep(qpos, qvel, xmat, spring, row[act0:act0 + na], row[applied0:applied0 + nv], row[ctrl0:ctrl0 + nu],
                    ctrl_start, addresses, gains, commands[c], references[c], h, g)
        next_time[c] = time + h


class BatchedInnerLoop:
    """The quadrotors' inner loop of every copy of a batch (see the module docstring).

    Args:
        robot: the template's bound :class:`QuadrotorRobot` (its addresses, gains and limits).
        batch: the copies. state_columns, anchors_body, stiffness, rest_length: the read-outs'
            constants of :class:`~cable_comanip_env.sim.batched_physics.BatchedPhysics`.
    """

    def __init__(self, robot: QuadrotorRobot, batch: Batch, state_columns: np.ndarray, anchors_body: np.ndarray,
                 stiffness: np.ndarray, rest_length: np.ndarray):
        if robot._ctrl_slice is None:
            raise ValueError("the quadrotor robot model is not bound to a model")
        model, num_envs = batch.model, batch.nsim
        self.robot = robot
        robots = robot._plan_addresses.shape[0]
        self.commands = np.zeros((num_envs, robots, 3))
        self.references = np.zeros((num_envs, robots, 6))
        self.next_time = np.full(num_envs, np.nan)  # NaN: every copy restarts its references first
        columns = {name: _state_column(batch, name) for name in ("time", "qpos", "qvel", "ctrl", "act", "qfrc_applied")}
        if columns["time"] != 0:
            raise ValueError("the clock must open the batch's state rows")
        self._layout = (columns["qpos"], model.nq, columns["qvel"], model.nv, columns["ctrl"], model.nu,
                        columns["act"], model.na, columns["qfrc_applied"])
        first = columns["act"] + np.array(robot.thrust_activations, dtype=np.int64)
        self._rotor_columns = first[:, None] + np.arange(ROTORS)  # (R, 4)
        width = int(robot._plan_addresses[:, 10].max())
        self._constants = (state_columns, anchors_body, stiffness, rest_length,
                           np.empty(readout_offsets(robots)[-1]), np.zeros(width), np.zeros(model.nv),
                           robot._ctrl_slice.start, robot._plan_addresses, robot._plan_gains)
        self._timestep = float(model.opt.timestep)

    def write_commands(self, commands: np.ndarray) -> None:
        """Every copy's normalised commands, (N, 3R) robot-major in [-1, 1], for the next control period."""
        self.commands = self.robot.accelerations(commands.reshape(self.commands.shape))

    def substep(self, state: np.ndarray) -> None:
        """Every copy's controls for its next physics substep, written into the state rows (N, nstate)."""
        lee_copies(state, *self._layout, *self._constants, self.commands, self.references, self.next_time,
                   self._timestep, GRAVITY)

    def restart(self, rows: Sequence[int]) -> None:
        """Copies `rows` got a new state (an episode's start): their references restart from it at
        the next substep and their commands are zero, as :meth:`QuadrotorRobot.reset` leaves them."""
        self.next_time[rows] = np.nan
        self.commands[rows] = 0.0

    def save(self, rows: Sequence[int]) -> LoopState:
        """A copy of the loop's state of copies `rows` (for :meth:`load`)."""
        return LoopState(self.commands[rows].copy(), self.references[rows].copy(), self.next_time[rows].copy())

    def load(self, rows: Sequence[int], saved: LoopState) -> None:
        """Put back the loop's state of copies `rows` that :meth:`save` took."""
        self.commands[rows], self.references[rows], self.next_time[rows] = saved

    def thrusts(self, state: np.ndarray) -> np.ndarray:
        """(N, R) each robot's collective thrust [N] as the last substep applied it (the sum of its
        rotors' activations), as :meth:`QuadrotorRobot.thrusts` reports it."""
        return state[:, self._rotor_columns].sum(axis=2)


def _state_column(batch: Batch, name: str) -> int:
    """Where the state field `name` (``time``, ``qpos``, ...) starts in a row of ``batch.state``."""
    view = batch.bind(name)
    return (view.ctypes.data - batch.state.ctypes.data) // batch.state.itemsize
