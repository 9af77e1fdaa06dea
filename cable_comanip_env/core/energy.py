"""The storage function V of eq. (18) (with the corrected alignment term) in plain NumPy."""

from __future__ import annotations

import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.statics import Equilibrium, cable_constants, cable_vectors


def storage_function(config: EnvConfig, eq: Equilibrium, robot_positions, robot_velocities,
                     load_position, load_rotation, load_velocity, load_angular_velocity) -> float:
    """The storage function V of eq. (18), with the alignment term corrected, and V = 0 at `eq`.

    ``V = ½ (Σ v_Ri' M_Ai v_Ri + Σ e_Ri' K_Ai e_Ri + m_L |v_L|² + w_L' J_L w_L
    + Σ k_i ((|l_i| - l0_i)^+)²) - Σ l_i' f̄_i + U(R_L) - U(R̄_L) + V0``
    with ``e_Ri = p̄_Ri - p_Ri`` and the anchors' potential ``U(R) = -Σ_i f̄_i' R Lb_i``
    (:func:`anchor_potential`), which for the paper's anchors ±d e1 is the alignment term
    ``2 d t_L (1 - (R̄_L e1)'(R_L e1))``; the slave's K_A2 = 0 reduces the K sum to the paper's.

    The paper prints the alignment term as ``t_L (1 - (R̄_L e1)'(R_L e1))``. Differentiating
    along eqs. (1)-(3), the work of the constant f̄_i at the anchors contributes
    ``2 d t_L w_L · (e1 × R_L' R̄_L e1)``, which the alignment term cancels only with the
    coefficient ``2 d t_L = t_L |Lb_1 - Lb_2|``; the two agree for d = 0.5 m (Table I has
    d = 0.433 m). With the corrected coefficient ``dV/dt = -v_R' B_A v_R - w_L' B_L w_L``
    holds exactly (tests/test_theory.py checks it by finite differences); the conclusions of
    Theorem 3 are unchanged, and at the reversed equilibrium Q- V = 4 d t_L. The same holds for N
    robots and any anchors with U (docs/model.md, "N robots: statics and stability").

    Args:
        robot_positions, robot_velocities: shape (N, 3) [m, m/s], world.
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
    cables, lengths = cable_vectors(config, p_r, load_position, rotation)
    stiffness, rest = cable_constants(config)
    spring = float(np.sum(stiffness * np.maximum(lengths - rest, 0.0) ** 2))
    work = float(np.sum(cables * eq.cable_forces))
    anchors = config.anchors_body
    alignment = (anchor_potential(eq.cable_forces, anchors, rotation)
                 - anchor_potential(eq.cable_forces, anchors, eq.load_rotation))
    return float(0.5 * (kinetic + spring) - work + alignment + storage_offset(config, eq))


def anchor_potential(forces, anchors, rotation) -> float:
    """U(R) = -Σ_i f̄_i · R Lb_i [J]: the potential of constant forces f̄_i (N, 3) [N], world frame,
    at the anchors Lb_i (N, 3) [m], load frame, turned by R (world from load frame); for the
    paper's beam ``-2 d t_L (R̄_L e1) · (R e1)``."""
    return -float(np.sum(np.asarray(forces, dtype=float) * (np.asarray(anchors, dtype=float)
                                                            @ np.asarray(rotation, dtype=float).T)))


def storage_offset(config: EnvConfig, eq: Equilibrium) -> float:
    """V0 of eq. (18) that makes V = 0 at `eq`: Σ_i (½ |f̄_i|² / k_i + l0_i |f̄_i|) [J]."""
    norms = np.linalg.norm(eq.cable_forces, axis=1)
    stiffness, rest = cable_constants(config)
    return float(np.sum(0.5 * norms ** 2 / stiffness + rest * norms))
