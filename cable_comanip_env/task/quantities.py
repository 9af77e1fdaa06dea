"""The env's per-step task quantities in plain Python floats (its hot path).

:mod:`cable_comanip_env.core` (``statics``, ``energy``, ``frames``) is the readable NumPy
specification of the same formulas; a test checks that both agree to 1e-12 on random states.
The split exists for speed only: on 3-vectors, Python float arithmetic is several times faster
than NumPy calls.

Inputs are flat lists, robot-major in the config's agent order, world frame unless noted:
robot positions (3N) [m], robot velocities (3N) [m/s], cable forces on the load (3N) [N], load
position (3) [m], load velocity (3) [m/s], load angular velocity (3) [rad/s, load frame], beam
axis R_L e1 (3), anchor positions (3N) [m].
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.energy import alignment_gain, storage_offset
from cable_comanip_env.core.frames import pitch_yaw_of_axis
from cable_comanip_env.core.params import EnvConfig, SystemModel
from cable_comanip_env.core.statics import Equilibrium
from cable_comanip_env.task.rewards import attitude_error, position_error


_TWO_PI = 2.0 * math.pi


def _diagonal_or_none(matrix) -> Optional[List[float]]:
    array = np.asarray(matrix, dtype=float)
    return np.diag(array).tolist() if np.array_equal(array, np.diag(np.diag(array))) else None


def _quadratic(matrix: np.ndarray, x: Sequence[float]) -> float:
    """x' A x for a full 3x3 A (the slow path of non-diagonal gains)."""
    vector = np.asarray(x, dtype=float)
    return float(vector @ matrix @ vector)


class TaskQuantities:
    """Errors, tensions, internal force and storage function of one state w.r.t. an equilibrium."""

    def __init__(self, config: EnvConfig, target: Equilibrium):
        self.robots = len(config.robots)
        self._starts = range(0, 3 * self.robots, 3)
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
        # Diagonal M_A and K_A (the paper's, and the usual case): flat (3N) floats each.
        n = self.robots
        self.diagonal_gains: Optional[Tuple[List[float], List[float]]] = None
        if all(d is not None for d in diagonals):
            flat = [x for d in diagonals if d is not None for x in d]
            self.diagonal_gains = (flat[:3 * n], flat[3 * n:])

    def use_plant(self, plant: SystemModel, load_inertia: Optional[Sequence[float]] = None) -> None:
        """Evaluate V on this episode's plant (a randomised load mass, inertia and stiffnesses);
        the equilibrium it is measured from (the commands') stays. No-op for the configured plant."""
        self.load_mass = plant.load_mass
        if load_inertia is not None:
            self.load_inertia = [float(x) for x in load_inertia]
        self.inverse_stiffness = [1.0 / k for k in plant.stiffness]

    def position_error(self, load_position: Sequence[float]) -> float:
        """|p_L - p̄_L| [m] (:func:`cable_comanip_env.task.rewards.position_error`)."""
        return position_error(load_position, self.target_position)

    def attitude_error(self, axis: Sequence[float]) -> float:
        """Angle between R_L e1 and R̄_L e1 [rad] (:func:`cable_comanip_env.task.rewards.attitude_error`)."""
        return attitude_error(axis, self.target_axis)

    def pitch_yaw_error(self, axis: Sequence[float]) -> float:
        """|Δpitch| + |Δyaw| of the beam axis [rad]."""
        # pitch_yaw_of_axis and wrap_angle of core.frames, inlined (the same operations: bit-equal).
        x, y, z = axis
        pi = math.pi
        pitch_error = (math.atan2(-z, math.hypot(x, y)) - self.target_pitch + pi) % _TWO_PI - pi
        yaw_error = (math.atan2(y, x) - self.target_yaw + pi) % _TWO_PI - pi
        return abs(pitch_error) + abs(yaw_error)

    def tensions(self, forces: Sequence[float]) -> List[float]:
        """|f_i| of every cable [N]."""
        hypot = math.hypot
        starts = self._starts if len(forces) == 3 * self.robots else range(0, len(forces), 3)
        return [hypot(forces[j], forces[j + 1], forces[j + 2]) for j in starts]

    def internal_force_of(self, forces: Sequence[float]) -> float:
        """Eq. (5), t_L = ½ (f_1 - f_2) · R̄_L e1 [N], of the master's (1) and the first slave's (2) cables."""
        t = self.target_axis
        return 0.5 * ((forces[0] - forces[3]) * t[0] + (forces[1] - forces[4]) * t[1] + (forces[2] - forces[5]) * t[2])

    def storage_of(self, snapshot, tensions: Sequence[float]) -> float:
        """:meth:`storage` of a :class:`~cable_comanip_env.sim.physics.Snapshot`."""
        return self.storage(snapshot.robot_positions, snapshot.robot_velocities, tensions, snapshot.load_velocity,
                            snapshot.load_angular_velocity, snapshot.load_axis, snapshot.anchors)

    def storage(self, robot_positions, robot_velocities, tensions, load_velocity, load_angular_velocity,
                axis, anchors) -> float:
        """Eq. (18) (alignment term 2 d t_L, see :func:`cable_comanip_env.core.energy.storage_function`),
        V = 0 at the target [J]. The spring term uses k δ² = t² / k.
        """
        p, v, b, vl, w = robot_positions, robot_velocities, anchors, load_velocity, load_angular_velocity
        pr, f = self.target_robots, self.target_forces
        twice_kinetic = 0.0
        work = 0.0
        if self.diagonal_gains is not None and self.robots == 2:
            # The loop below unrolled for the env's two robots: the same sums in the same order.
            (m0, m1, m2, m3, m4, m5), (k0, k1, k2, k3, k4, k5) = self.diagonal_gains
            p0, p1, p2, p3, p4, p5 = p
            v0, v1, v2, v3, v4, v5 = v
            e0, e1, e2, e3, e4, e5 = pr[0] - p0, pr[1] - p1, pr[2] - p2, pr[3] - p3, pr[4] - p4, pr[5] - p5
            twice_kinetic = (0.0 + (m0 * v0 * v0 + k0 * e0 * e0) + (m1 * v1 * v1 + k1 * e1 * e1)
                             + (m2 * v2 * v2 + k2 * e2 * e2) + (m3 * v3 * v3 + k3 * e3 * e3)
                             + (m4 * v4 * v4 + k4 * e4 * e4) + (m5 * v5 * v5 + k5 * e5 * e5))
            work = (0.0 + (p0 - b[0]) * f[0] + (p1 - b[1]) * f[1] + (p2 - b[2]) * f[2] + (p3 - b[3]) * f[3]
                    + (p4 - b[4]) * f[4] + (p5 - b[5]) * f[5])
        elif self.diagonal_gains is not None:
            m, k = self.diagonal_gains
            for target_j, p_j, v_j, b_j, f_j, m_j, k_j in zip(pr, p, v, b, f, m, k):
                e = target_j - p_j
                twice_kinetic += m_j * v_j * v_j + k_j * e * e
                work += (p_j - b_j) * f_j
        else:
            for i in range(self.robots):
                s = slice(3 * i, 3 * i + 3)
                error = [pr[j] - p[j] for j in range(s.start, s.stop)]
                twice_kinetic += _quadratic(self.gain_inertia[i], v[s]) + _quadratic(self.gain_stiffness[i], error)
            work = sum((p[j] - b[j]) * f[j] for j in range(3 * self.robots))
        inertia = self.load_inertia
        twice_kinetic += (self.load_mass * (vl[0] * vl[0] + vl[1] * vl[1] + vl[2] * vl[2])
                          + inertia[0] * w[0] * w[0] + inertia[1] * w[1] * w[1] + inertia[2] * w[2] * w[2])
        spring = 0.0
        if self.robots == 2:
            (t0, t1), (i0, i1) = tensions, self.inverse_stiffness
            spring = 0.0 + t0 * t0 * i0 + t1 * t1 * i1
        else:
            for tension, inverse_k in zip(tensions, self.inverse_stiffness):
                spring += tension * tension * inverse_k
        t = self.target_axis
        alignment = self.alignment * (1.0 - (axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2]))
        return 0.5 * (twice_kinetic + spring) - work + alignment + self.offset
