"""Statics of the system in plain NumPy (no MuJoCo): eq. (1), Theorem 1, eq. (5).

Conventions: world frame z up, gravity ``-g e3``; ``f_i = t_i n_i`` is the force of cable i on
the load (towards robot i), the force on robot i is ``-f_i``. Per-robot arrays have a leading
axis of N robots in the config's agent order (robot 0 the master).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_comanip_env.core.frames import E3, rotation_from_rpy
from typing import Optional

from cable_comanip_env.core.params import GRAVITY, EnvConfig, SystemModel


class SingularEquilibriumError(ValueError):
    """Theorem 1 is singular: a desired cable force f̄_i is zero."""


def cable_constants(config: EnvConfig):
    """(k_i, l0_i) of both cables as arrays of shape (2,) [N/m, m]."""
    return (np.array([c.stiffness for c in config.cables]), np.array([c.rest_length for c in config.cables]))


def cable_vectors(config: EnvConfig, robot_positions, load_position, load_rotation):
    """l_i = p_Ri - b_i, shape (2, 3) [m], and |l_i|, shape (2,) [m]."""
    anchors = np.asarray(load_position, dtype=float) + config.load.anchors_body @ np.asarray(load_rotation).T
    cables = np.asarray(robot_positions, dtype=float) - anchors
    return cables, np.linalg.norm(cables, axis=1)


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


def equilibrium(config: EnvConfig, load_position=None, load_rotation=None, internal_force=None,
                model: Optional[SystemModel] = None) -> Equilibrium:
    """Theorem 1 (inverse problem), eqs. (6)-(8).

    Args:
        config: the task (target, internal force) and the admittance gains K_Ai.
        load_position: p̄_L [m]; default the task's target.
        load_rotation: R̄_L (3x3); default the task's target attitude.
        internal_force: t_L [N]; default the task's.
        model: the system whose equilibrium it is: default the plant (``config.plant_model()``);
            ``config.controller_model()`` gives the pre-mission commands the controller computes
            from its beliefs. The force split f̄_i = m_L g e3 / 2 +- t_L R̄_L e1 is Theorem 1's
            (Assumption 1: the CoM midway between the anchors); p̄_Ri uses the model's anchors.

    Raises:
        SingularEquilibriumError: if some f̄_i is zero (only possible when m_L g / 2 = 0
            and t_L = 0, or for a vertical beam with t_L = +-m_L g / 2).
    """
    task = config.task
    p_load = np.asarray(task.target_position if load_position is None else load_position, dtype=float)
    rotation = rotation_from_rpy(task.target_rpy) if load_rotation is None else np.asarray(load_rotation, dtype=float)
    t_l = task.internal_force if internal_force is None else float(internal_force)
    model = config.plant_model() if model is None else model
    axis = rotation[:, 0]
    weight_share = 0.5 * model.load_mass * GRAVITY * E3
    forces = np.stack([weight_share + t_l * axis, weight_share - t_l * axis])
    norms = np.linalg.norm(forces, axis=1)
    for i, agent in enumerate(("master", "slave")):
        if norms[i] < 1e-9:
            raise SingularEquilibriumError(
                f"internal_force={t_l} makes the cable force of the {agent} zero at this attitude; choose another")
    stiffness, rest = np.array(model.stiffness), np.array(model.rest_length)
    lengths = norms / stiffness + rest
    anchors = p_load + model.anchors_body @ rotation.T
    robots = anchors + (lengths / norms)[:, None] * forces
    gains_k = [np.asarray(g.stiffness) for g in config.gains]
    inputs = np.stack([gains_k[i] @ robots[i] + forces[i] for i in range(2)])
    return Equilibrium(p_load, rotation, t_l, forces, robots, inputs, lengths)


def cable_forces(config: EnvConfig, robot_positions, load_position, load_rotation) -> np.ndarray:
    """Eq. (1): f_i = k_i (|l_i| - l0_i)^+ n_i with l_i = p_Ri - b_i; shape (2, 3) [N]."""
    cables, lengths = cable_vectors(config, robot_positions, load_position, load_rotation)
    stiffness, rest = cable_constants(config)
    tension = stiffness * np.maximum(lengths - rest, 0.0)
    return (tension / lengths)[:, None] * cables


def internal_force(forces, target_rotation) -> float:
    """Eq. (5): t_L = ½ (f_1 - f_2) · (R̄_L e1) [N]; > 0 tension, < 0 compression."""
    forces = np.asarray(forces)
    return 0.5 * float(np.dot(forces[0] - forces[1], np.asarray(target_rotation)[:, 0]))
