"""The paper's maths in plain NumPy (no MuJoCo): frames, Theorem 1, eq. (5), eq. (18).

Conventions (see ``../shared/MODEL.md``): world frame z up, gravity ``-g e3``; load frame F_L
with x_L along the beam; anchors ``Lb_1 = [d, 0, 0]`` (master), ``Lb_2 = -Lb_1`` (slave);
``f_i = t_i n_i`` is the force of cable i on the load (towards robot i), the force on robot i
is ``-f_i``. Rotations ``R = Rz(yaw) Ry(pitch) Rx(roll)``. Arrays with a leading axis of 2 are
ordered (master, slave).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .params import GRAVITY, EnvConfig

E1 = np.array([1.0, 0.0, 0.0])
E3 = np.array([0.0, 0.0, 1.0])


class SingularEquilibriumError(ValueError):
    """Theorem 1 is singular: a desired cable force f̄_i is zero."""


def _cable_constants(config: EnvConfig):
    """(k_i, l0_i) of both cables as arrays of shape (2,) [N/m, m]."""
    return (np.array([c.stiffness for c in config.cables]), np.array([c.rest_length for c in config.cables]))


def _cable_vectors(config: EnvConfig, robot_positions, load_position, load_rotation):
    """l_i = p_Ri - b_i, shape (2, 3) [m], and |l_i|, shape (2,) [m]."""
    anchors = np.asarray(load_position, dtype=float) + config.load.anchors_body @ np.asarray(load_rotation).T
    cables = np.asarray(robot_positions, dtype=float) - anchors
    return cables, np.linalg.norm(cables, axis=1)


def rotation_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) from (roll, pitch, yaw) [rad]."""
    roll, pitch, yaw = rpy
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()


def quaternion_from_rpy(rpy) -> np.ndarray:
    """Unit quaternion (w, x, y, z), MuJoCo's order, of :func:`rotation_from_rpy`."""
    roll, pitch, yaw = rpy
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat(scalar_first=True)


def rpy_from_rotation(rotation) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of a rotation matrix, the inverse of :func:`rotation_from_rpy`."""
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


@dataclass(frozen=True)
class Equilibrium:
    """The equilibrium of Theorem 1 for one desired load pose and internal force.

    Attributes:
        load_position: p̄_L [m], world.
        load_rotation: R̄_L, world from load frame.
        internal_force: t_L [N].
        cable_forces: f̄_i, shape (2, 3) [N], world; force of cable i on the load.
        robot_positions: p̄_Ri, shape (2, 3) [m], world.
        forcing_inputs: pi_Ai = K_Ai p̄_Ri + f̄_i, shape (2, 3) [N].
        cable_lengths: |l̄_i| = |f̄_i| / k_i + l0_i, shape (2,) [m].
    """

    load_position: np.ndarray
    load_rotation: np.ndarray
    internal_force: float
    cable_forces: np.ndarray
    robot_positions: np.ndarray
    forcing_inputs: np.ndarray
    cable_lengths: np.ndarray


def equilibrium(config: EnvConfig, load_position=None, load_rotation=None, internal_force=None) -> Equilibrium:
    """Theorem 1 (inverse problem), eqs. (6)-(8).

    Args:
        config: the system parameters.
        load_position: p̄_L [m]; default the task's target.
        load_rotation: R̄_L (3x3); default the task's target attitude.
        internal_force: t_L [N]; default the task's.

    Raises:
        SingularEquilibriumError: if some f̄_i is zero (only possible when m_L g / 2 = 0
            and t_L = 0, or for a vertical beam with t_L = +-m_L g / 2).
    """
    task = config.task
    p_load = np.asarray(task.target_position if load_position is None else load_position, dtype=float)
    rotation = rotation_from_rpy(task.target_rpy) if load_rotation is None else np.asarray(load_rotation, dtype=float)
    t_l = task.internal_force if internal_force is None else float(internal_force)
    axis = rotation[:, 0]
    weight_share = 0.5 * config.load.mass * GRAVITY * E3
    forces = np.stack([weight_share + t_l * axis, weight_share - t_l * axis])
    norms = np.linalg.norm(forces, axis=1)
    for i, agent in enumerate(("master", "slave")):
        if norms[i] < 1e-9:
            raise SingularEquilibriumError(
                f"internal_force={t_l} makes the cable force of the {agent} zero at this attitude; choose another")
    stiffness, rest = _cable_constants(config)
    lengths = norms / stiffness + rest
    anchors = p_load + config.load.anchors_body @ rotation.T
    robots = anchors + (lengths / norms)[:, None] * forces
    gains_k = [np.asarray(g.stiffness) for g in config.gains]
    inputs = np.stack([gains_k[i] @ robots[i] + forces[i] for i in range(2)])
    return Equilibrium(p_load, rotation, t_l, forces, robots, inputs, lengths)


def cable_forces(config: EnvConfig, robot_positions, load_position, load_rotation) -> np.ndarray:
    """Eq. (1): f_i = k_i (|l_i| - l0_i)^+ n_i with l_i = p_Ri - b_i; shape (2, 3) [N]."""
    cables, lengths = _cable_vectors(config, robot_positions, load_position, load_rotation)
    stiffness, rest = _cable_constants(config)
    tension = stiffness * np.maximum(lengths - rest, 0.0)
    return (tension / lengths)[:, None] * cables


def internal_force(forces, target_rotation) -> float:
    """Eq. (5): t_L = ½ (f_1 - f_2) · (R̄_L e1) [N]; > 0 tension, < 0 compression."""
    forces = np.asarray(forces)
    return 0.5 * float(np.dot(forces[0] - forces[1], np.asarray(target_rotation)[:, 0]))


def storage_function(config: EnvConfig, eq: Equilibrium, robot_positions, robot_velocities,
                     load_position, load_rotation, load_velocity, load_angular_velocity) -> float:
    """The storage function V of eq. (18), with the alignment term corrected, and V = 0 at `eq`.

    ``V = ½ (Σ v_Ri' M_Ai v_Ri + Σ e_Ri' K_Ai e_Ri + m_L |v_L|² + w_L' J_L w_L
    + Σ k_i ((|l_i| - l0_i)^+)²) - Σ l_i' f̄_i + 2 d t_L (1 - (R̄_L e1)'(R_L e1)) + V0``
    with ``e_Ri = p̄_Ri - p_Ri``; the slave's K_A2 = 0 reduces the K sum to the paper's.

    The paper prints the alignment term as ``t_L (1 - (R̄_L e1)'(R_L e1))``. Differentiating
    along eqs. (1)-(3), the work of the constant f̄_i at the anchors contributes
    ``2 d t_L w_L · (e1 × R_L' R̄_L e1)``, which the alignment term cancels only with the
    coefficient ``2 d t_L = t_L |Lb_1 - Lb_2|``; the two agree for d = 0.5 m (Table I has
    d = 0.433 m). With the corrected coefficient ``dV/dt = -v_R' B_A v_R - w_L' B_L w_L``
    holds exactly (tests/test_theory.py checks it by finite differences); the conclusions of
    Theorem 3 are unchanged, and at the reversed equilibrium Q- V = 4 d t_L.

    Args:
        robot_positions, robot_velocities: shape (2, 3) [m, m/s], world.
        load_position, load_velocity: [m, m/s], world. load_rotation: R_L.
        load_angular_velocity: w_L [rad/s], load (body) frame.

    Returns:
        V [J].
    """
    p_r = np.asarray(robot_positions, dtype=float)
    v_r = np.asarray(robot_velocities, dtype=float)
    rotation = np.asarray(load_rotation, dtype=float)
    w = np.asarray(load_angular_velocity, dtype=float)
    v_l = np.asarray(load_velocity, dtype=float)
    kinetic = 0.0
    for i, gains in enumerate(config.gains):
        error = eq.robot_positions[i] - p_r[i]
        kinetic += v_r[i] @ np.asarray(gains.inertia) @ v_r[i] + error @ np.asarray(gains.stiffness) @ error
    kinetic += config.load.mass * float(v_l @ v_l) + float(w @ (np.asarray(config.load.inertia) * w))
    cables, lengths = _cable_vectors(config, p_r, load_position, rotation)
    stiffness, rest = _cable_constants(config)
    spring = float(np.sum(stiffness * np.maximum(lengths - rest, 0.0) ** 2))
    work = float(np.sum(cables * eq.cable_forces))
    alignment = (alignment_gain(config) * eq.internal_force
                 * (1.0 - float(eq.load_rotation[:, 0] @ rotation[:, 0])))
    return float(0.5 * (kinetic + spring) - work + alignment + storage_offset(config, eq))


def alignment_gain(config: EnvConfig) -> float:
    """|Lb_1 - Lb_2| = 2 d [m], the coefficient of t_L in the alignment term of V."""
    return 2.0 * config.load.anchor_offset


def storage_offset(config: EnvConfig, eq: Equilibrium) -> float:
    """V0 of eq. (18) that makes V = 0 at `eq`: Σ_i (½ |f̄_i|² / k_i + l0_i |f̄_i|) [J]."""
    norms = np.linalg.norm(eq.cable_forces, axis=1)
    stiffness, rest = _cable_constants(config)
    return float(np.sum(0.5 * norms ** 2 / stiffness + rest * norms))


def point_segment_distance(point, start, end) -> float:
    """Distance [m] from a point to the segment [start, end]."""
    point, start, end = (np.asarray(x, dtype=float) for x in (point, start, end))
    direction = end - start
    denominator = float(direction @ direction)
    s = 0.0 if denominator == 0.0 else min(1.0, max(0.0, float((point - start) @ direction) / denominator))
    return float(np.linalg.norm(point - (start + s * direction)))
