"""Frames and attitudes: rotations from roll-pitch-yaw, attitude errors.

Conventions: world frame z up; load frame F_L with x_L along the beam; rotations
``R = Rz(yaw) Ry(pitch) Rx(roll)``; quaternions (w, x, y, z), MuJoCo's order.

The rotations of a start pose are MuJoCo's own (``mju_euler2Quat``, ``mju_quat2Mat``): MuJoCo is
loaded anyway, and SciPy's rotations would add about half a second to every import of the
package. SciPy is imported only by :func:`rpy_from_rotation`, which no step or reset calls.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

E1 = np.array([1.0, 0.0, 0.0])
E3 = np.array([0.0, 0.0, 1.0])


def rotation_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) from (roll, pitch, yaw) [rad]."""
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, quaternion_from_rpy(rpy))
    return matrix.reshape(3, 3)


def quaternion_from_rpy(rpy) -> np.ndarray:
    """Unit quaternion (w, x, y, z), MuJoCo's order, of :func:`rotation_from_rpy`.

    MuJoCo's sequence ``"XYZ"`` (upper case: about the fixed axes, x first) on (roll, pitch, yaw)
    is ``Rz(yaw) Ry(pitch) Rx(roll)``.
    """
    roll, pitch, yaw = (float(angle) for angle in rpy)
    quaternion = np.empty(4)
    mujoco.mju_euler2Quat(quaternion, np.array([roll, pitch, yaw]), "XYZ")
    return quaternion


def rpy_from_rotation(rotation) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of a rotation matrix, the inverse of :func:`rotation_from_rpy`."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415 - off the import path (see the module)

    yaw, pitch, roll = Rotation.from_matrix(rotation).as_euler("ZYX")
    return np.array([roll, pitch, yaw])


def attitude_error(rotation, target_rotation) -> float:
    """The controllable attitude error [rad]: the angle between R_L e1 and R̄_L e1.

    Roll about x_L is never controllable (Theorem 2), so it is not part of this error.
    """
    c = float(np.dot(np.asarray(rotation)[:, 0], np.asarray(target_rotation)[:, 0]))
    return math.acos(min(1.0, max(-1.0, c)))


def wrap_angle(angle: float) -> float:
    """The angle in [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def pitch_yaw_of_axis(axis) -> tuple:
    """Pitch and yaw [rad] of the beam axis R_L e1 (independent of roll for R = Rz Ry Rx)."""
    x, y, z = axis
    return math.atan2(-z, math.hypot(x, y)), math.atan2(y, x)


def pitch_yaw_error(rotation, target_rotation) -> float:
    """|pitch - pitch̄| + |yaw - yaw̄| [rad], the attitude error of the paper's figures."""
    pitch, yaw = pitch_yaw_of_axis(np.asarray(rotation)[:, 0])
    target_pitch, target_yaw = pitch_yaw_of_axis(np.asarray(target_rotation)[:, 0])
    return abs(wrap_angle(pitch - target_pitch)) + abs(wrap_angle(yaw - target_yaw))
