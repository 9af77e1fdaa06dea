"""The layout of a row of physics read-outs, the one form every env hands the task.

:meth:`CablePhysics.readouts <cable_comanip_env.sim.physics.CablePhysics.readouts>` (one copy, from
its ``MjData``) and :meth:`BatchedPhysics.readouts
<cable_comanip_env.sim.batched_physics.BatchedPhysics.readouts>` (every copy of a batch) both write
(C, K) float64 arrays in this layout, and :mod:`cable_comanip_env.task.kernels` reads them.
World frame unless noted; robots in the config's agent order (robot 0 the master).

| field | numbers | unit |
|---|---|---|
| ``robot_positions`` | 3R | m |
| ``robot_velocities`` | 3R | m/s |
| ``load_position`` | 3 | m |
| ``load_quaternion`` | 4 | (w, x, y, z), world from load |
| ``load_velocity`` | 3 | m/s |
| ``load_angular_velocity`` | 3 | rad/s, load frame |
| ``cable_forces`` | 3R | N, force of each cable on the load |
| ``load_axis`` | 3 | R_L e1 |
| ``anchors`` | 3R | m |
"""

from __future__ import annotations

from typing import Dict

from numba import njit

#: The fields of a row, in order.
READOUT_FIELDS = ("robot_positions", "robot_velocities", "load_position", "load_quaternion", "load_velocity",
                  "load_angular_velocity", "cable_forces", "load_axis", "anchors")


@njit(cache=True, nogil=True)
def readout_offsets(robots):
    """Where each field of :data:`READOUT_FIELDS` starts in a row of `robots` robots, then the
    row's width K = 12 R + 16 (a tuple of 10 ints; callable from Python and from compiled code)."""
    r3 = 3 * robots
    load = 2 * r3
    forces = load + 13
    axis = forces + r3
    anchors = axis + 3
    return 0, r3, load, load + 3, load + 7, load + 10, forces, axis, anchors, anchors + r3


@njit(cache=True, nogil=True)
def gather_readouts(qpos, qvel, spring, sensordata, index, forces_start, forces_stop, out):
    """One read-outs row into out (1, K) from an ``MjData``'s arrays: ``index`` (K,) addresses
    (qpos, qvel, qfrc_spring, sensordata) laid end to end; the spring forces in columns
    [forces_start, forces_stop) are negated into cable forces on the load."""
    nq, nv = qpos.shape[0], qvel.shape[0]
    for j in range(index.shape[0]):
        i = index[j]
        if i < nq:
            value = qpos[i]
        elif i < nq + nv:
            value = qvel[i - nq]
        elif i < nq + 2 * nv:
            value = spring[i - nq - nv]
        else:
            value = sensordata[i - nq - 2 * nv]
        out[0, j] = -value if forces_start <= j < forces_stop else value


def readout_columns(robots: int) -> Dict[str, slice]:
    """Name -> columns of each field in a row of `robots` robots."""
    offsets = readout_offsets(robots)
    return {name: slice(start, stop) for name, start, stop in zip(READOUT_FIELDS, offsets[:-1], offsets[1:])}
