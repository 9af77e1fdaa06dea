"""The env's per-step task quantities in plain Python floats (its hot path).

:mod:`cable_comanip_env.core` (statics, energy, frames) is the readable NumPy reference of the same formulas; a test
checks that both agree to 1e-12 on random states. The split exists for speed only: on 3-vectors
Python float arithmetic is several times faster than NumPy calls.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.energy import alignment_gain, storage_offset
from cable_comanip_env.core.frames import pitch_yaw_of_axis, wrap_angle
from cable_comanip_env.core.statics import Equilibrium
from cable_comanip_env.core.params import EnvConfig


def _diagonal_or_none(matrix) -> Optional[List[float]]:
    array = np.asarray(matrix, dtype=float)
    return np.diag(array).tolist() if np.array_equal(array, np.diag(np.diag(array))) else None


def _quadratic(matrix: np.ndarray, x: Sequence[float]) -> float:
    """x' A x for a full 3x3 A (the slow path of non-diagonal gains)."""
    vector = np.asarray(x, dtype=float)
    return float(vector @ matrix @ vector)


class TaskQuantities:
    """Errors, internal force and storage function of one state w.r.t. an equilibrium.

    Flat inputs, (master, slave) order, world frame unless noted: robot positions (6) [m],
    robot velocities (6) [m/s], cable forces on the load (6) [N], load position (3) [m],
    load velocity (3) [m/s], load angular velocity (3) [rad/s, load frame], beam axis R_L e1
    (3), anchor positions (6) [m].
    """

    def __init__(self, config: EnvConfig, target: Equilibrium):
        self.target_position = target.load_position.tolist()
        self.target_axis = target.load_rotation[:, 0].tolist()
        self.target_pitch, self.target_yaw = pitch_yaw_of_axis(self.target_axis)
        self.target_forces = target.cable_forces.ravel().tolist()
        self.target_robots = target.robot_positions.ravel().tolist()
        self.internal_force = target.internal_force
        self.alignment = alignment_gain(config) * target.internal_force
        self.offset = storage_offset(config, target)
        self.load_mass = config.load.mass
        self.load_inertia = list(config.load.inertia)
        self.inverse_stiffness = [1.0 / c.stiffness for c in config.cables]
        self.gain_inertia = [np.asarray(g.inertia) for g in config.gains]
        self.gain_stiffness = [np.asarray(g.stiffness) for g in config.gains]
        diagonals = [_diagonal_or_none(g) for g in self.gain_inertia + self.gain_stiffness]
        # Diagonal M_A and K_A (the paper's, and the usual case): (M diag (6), K diag (6)) floats.
        self.diagonal_gains = (None if any(d is None for d in diagonals)
                               else (diagonals[0] + diagonals[1], diagonals[2] + diagonals[3]))

    def position_error(self, load_position: Sequence[float]) -> float:
        """|p_L - p̄_L| [m]."""
        return math.dist(load_position, self.target_position)

    def attitude_error(self, axis: Sequence[float]) -> float:
        """Angle between R_L e1 and R̄_L e1 [rad]."""
        t = self.target_axis
        return math.acos(min(1.0, max(-1.0, axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2])))

    def pitch_yaw_error(self, axis: Sequence[float]) -> float:
        """|Δpitch| + |Δyaw| of the beam axis [rad]."""
        pitch, yaw = pitch_yaw_of_axis(axis)
        return abs(wrap_angle(pitch - self.target_pitch)) + abs(wrap_angle(yaw - self.target_yaw))

    def tensions(self, forces: Sequence[float]) -> Tuple[float, float]:
        """|f_1|, |f_2| [N]."""
        return math.hypot(forces[0], forces[1], forces[2]), math.hypot(forces[3], forces[4], forces[5])

    def internal_force_of(self, forces: Sequence[float]) -> float:
        """Eq. (5), t_L = ½ (f_1 - f_2) · R̄_L e1 [N]."""
        t = self.target_axis
        return 0.5 * ((forces[0] - forces[3]) * t[0] + (forces[1] - forces[4]) * t[1] + (forces[2] - forces[5]) * t[2])

    def storage_of(self, snapshot, tensions: Sequence[float]) -> float:
        """:meth:`storage` of a :class:`~cable_comanip_env.sim.physics.Snapshot`."""
        return self.storage(snapshot.robot_positions, snapshot.robot_velocities, tensions, snapshot.load_velocity,
                            snapshot.load_angular_velocity, snapshot.load_axis, snapshot.anchors)

    def storage(self, robot_positions, robot_velocities, tensions, load_velocity, load_angular_velocity,
                axis, anchors) -> float:
        """Eq. (18) (alignment term 2 d t_L, see energy.storage_function), V = 0 at the target [J].

        The spring term uses k δ² = t² / k.
        """
        p, v, b, vl, w = robot_positions, robot_velocities, anchors, load_velocity, load_angular_velocity
        pr = self.target_robots
        if self.diagonal_gains is not None:
            m, k = self.diagonal_gains
            e0, e1, e2, e3, e4, e5 = (pr[0] - p[0], pr[1] - p[1], pr[2] - p[2], pr[3] - p[3], pr[4] - p[4],
                                      pr[5] - p[5])
            twice_kinetic = (m[0] * v[0] * v[0] + m[1] * v[1] * v[1] + m[2] * v[2] * v[2]
                             + m[3] * v[3] * v[3] + m[4] * v[4] * v[4] + m[5] * v[5] * v[5]
                             + k[0] * e0 * e0 + k[1] * e1 * e1 + k[2] * e2 * e2
                             + k[3] * e3 * e3 + k[4] * e4 * e4 + k[5] * e5 * e5)
        else:
            error = [pr[j] - p[j] for j in range(6)]
            twice_kinetic = sum(_quadratic(self.gain_inertia[i], v[3 * i:3 * i + 3])
                                + _quadratic(self.gain_stiffness[i], error[3 * i:3 * i + 3]) for i in range(2))
        inertia = self.load_inertia
        twice_kinetic += (self.load_mass * (vl[0] * vl[0] + vl[1] * vl[1] + vl[2] * vl[2])
                          + inertia[0] * w[0] * w[0] + inertia[1] * w[1] * w[1] + inertia[2] * w[2] * w[2])
        inverse_k = self.inverse_stiffness
        spring = tensions[0] * tensions[0] * inverse_k[0] + tensions[1] * tensions[1] * inverse_k[1]
        f = self.target_forces
        work = ((p[0] - b[0]) * f[0] + (p[1] - b[1]) * f[1] + (p[2] - b[2]) * f[2]
                + (p[3] - b[3]) * f[3] + (p[4] - b[4]) * f[4] + (p[5] - b[5]) * f[5])
        t = self.target_axis
        alignment = self.alignment * (1.0 - (axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2]))
        return 0.5 * (twice_kinetic + spring) - work + alignment + self.offset
