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

import math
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


@njit(cache=True, nogil=True, inline="always")  # per copy in loops: see task.kernels._inline
def quaternion_rotation(w, x, y, z):
    """R (row-major 9-tuple, world from body) of the quaternion (w, x, y, z) after normalising it:
    MuJoCo's ``mju_normalize4`` then ``mju_quat2Mat``, term for term (MuJoCo skips the scaling when
    the norm is within 1e-15 of 1, so the two agree to rounding)."""
    scale = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * scale, x * scale, y * scale, z * scale
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return (ww + xx - yy - zz, 2.0 * (xy - wz), 2.0 * (xz + wy),
            2.0 * (xy + wz), ww - xx + yy - zz, 2.0 * (yz - wx),
            2.0 * (xz - wy), 2.0 * (yz + wx), ww - xx - yy + zz)


@njit(cache=True, nogil=True, inline="always")  # per copy in loops: see task.kernels._inline
def state_readouts(state, state_columns, anchors_body, stiffness, rest_length, row):
    """One read-outs row (K,) from one MuJoCo integration state row, without a MuJoCo stage: the
    state's columns copied, then the beam axis R_L e1 and the anchors p_L + R_L b_i
    (:func:`quaternion_rotation` of the load's quaternion) and the cable forces on the load
    f_i = k_i max(|l_i| - l0_i, 0) l_i / |l_i|, l_i = p_Ri - b_i (the dead-band tendon spring of
    eq. (1)): MuJoCo's formulas on the model's constants, equal to its sensors and spring forces to
    rounding.

    Args:
        state: (nstate,) the integration state. state_columns: (S,) where the row's first S numbers
            (positions, velocities, the load's pose and twist, in this module's layout) are read from.
        anchors_body: (R, 3) anchors in the load frame [m]. stiffness, rest_length: (R,) each
            cable's k_i [N/m] and l0_i [m]. row: (K,) written.
    """
    robots = anchors_body.shape[0]
    o = readout_offsets(robots)
    for j in range(state_columns.shape[0]):
        row[j] = state[state_columns[j]]
    q = o[3]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quaternion_rotation(row[q], row[q + 1], row[q + 2], row[q + 3])
    row[o[7]], row[o[7] + 1], row[o[7] + 2] = r00, r10, r20
    px, py, pz = row[o[2]], row[o[2] + 1], row[o[2] + 2]
    for i in range(robots):
        b0, b1, b2 = anchors_body[i, 0], anchors_body[i, 1], anchors_body[i, 2]
        a = o[8] + 3 * i
        row[a] = (r00 * b0 + r01 * b1 + r02 * b2) + px
        row[a + 1] = (r10 * b0 + r11 * b1 + r12 * b2) + py
        row[a + 2] = (r20 * b0 + r21 * b1 + r22 * b2) + pz
        p = o[0] + 3 * i
        l0, l1, l2 = row[p] - row[a], row[p + 1] - row[a + 1], row[p + 2] - row[a + 2]
        length = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        pull = stiffness[i] * max(length - rest_length[i], 0.0) / length
        f = o[6] + 3 * i
        row[f], row[f + 1], row[f + 2] = l0 * pull, l1 * pull, l2 * pull
