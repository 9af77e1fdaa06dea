"""Statics of the system in plain NumPy (no MuJoCo): eq. (1), Theorem 1, eq. (5).

Conventions: world frame z up, gravity ``-g e3``; ``f_i = t_i n_i`` is the force of cable i on
the load (towards robot i), the force on robot i is ``-f_i``. Per-robot arrays have a leading
axis of N robots in the config's agent order (robot 0 the master).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from cable_comanip_env.core.frames import E3, rotation_from_rpy

from cable_comanip_env.core.params import GRAVITY, EnvConfig, SystemModel
from cable_comanip_env.core.team_statics import SlackCableError, TeamGeometryError, robot_positions, team_equilibrium


class SingularEquilibriumError(ValueError):
    """Theorem 1 is singular: a desired cable force f̄_i is zero."""


def cable_constants(config: EnvConfig):
    """(k_i, l0_i) of every cable as arrays of shape (N,) [N/m, m]."""
    return (np.array([c.stiffness for c in config.cables]), np.array([c.rest_length for c in config.cables]))


def cable_vectors(config: EnvConfig, robot_positions, load_position, load_rotation):
    """l_i = p_Ri - b_i, shape (N, 3) [m], and |l_i|, shape (N,) [m]."""
    anchors = np.asarray(load_position, dtype=float) + config.anchors_body @ np.asarray(load_rotation).T
    cables = np.asarray(robot_positions, dtype=float) - anchors
    return cables, np.linalg.norm(cables, axis=1)


@dataclass(frozen=True)
class Equilibrium:
    """The equilibrium of Theorem 1 for one desired load pose and internal force.

    Attributes:
        load_position: p̄_L [m], world.
        load_rotation: R̄_L, world from load frame.
        internal_force: t_L [N].
        cable_forces: f̄_i, shape (N, 3) [N], world; force of cable i on the load.
        robot_positions: p̄_Ri, shape (N, 3) [m], world.
        forcing_inputs: pi_Ai = K_Ai p̄_Ri + f̄_i, shape (N, 3) [N].
        cable_lengths: |l̄_i| = |f̄_i| / k_i + l0_i, shape (N,) [m].
    """

    load_position: np.ndarray
    load_rotation: np.ndarray
    internal_force: float
    cable_forces: np.ndarray
    robot_positions: np.ndarray
    forcing_inputs: np.ndarray
    cable_lengths: np.ndarray


def equilibrium(config: EnvConfig, load_position=None, load_rotation=None, internal_force=None,
                model: Optional[SystemModel] = None, allow_downward: bool = False) -> Equilibrium:
    """Theorem 1 (inverse problem), eqs. (6)-(8).

    Args:
        config: the task (target, internal force) and the admittance gains K_Ai.
        load_position: p̄_L [m]; default the task's target.
        load_rotation: R̄_L (3x3); default the task's target attitude.
        internal_force: t_L [N]; default the task's.
        model: the system whose equilibrium it is: default the plant (``config.plant_model()``);
            ``config.controller_model()`` gives the pre-mission commands the controller computes
            from its beliefs. The force split f̄_i = m_L g e3 / 2 +- t_L R̄_L e1 is Theorem 1's
            (Assumption 1: the CoM midway between the anchors); p̄_Ri uses the model's anchors
            (:func:`cable_comanip_env.core.team_statics.robot_positions`, the N-robot formula).
            For the paper's anchors +-d e1 the forces are also
            :func:`cable_comanip_env.core.team_statics.desired_cable_forces` of the N = 2 beam,
            bit for bit; for other anchors that function balances their torque, while this split
            stays eqs. (6)-(7) as printed (which assume Assumption 1). Any other team (N >= 3
            robots, or a plate or point load) gets Theorem 1 generalised,
            :func:`cable_comanip_env.core.team_statics.team_equilibrium` with the default internal
            forces: a tension t_L along each edge of the anchor polygon.
        allow_downward: accept a desired force pointing down (a robot below its anchor) for
            other teams; a start pose may need one (the commands may not: ``check_taut``).

    Raises:
        SingularEquilibriumError: if some f̄_i is zero (only possible when m_L g / 2 = 0
            and t_L = 0, or for a vertical beam with t_L = +-m_L g / 2), or, for other teams,
            points downward (no taut cable can pull it).
    """
    task = config.task
    p_load = np.asarray(task.target_position if load_position is None else load_position, dtype=float)
    rotation = rotation_from_rpy(task.target_rpy) if load_rotation is None else np.asarray(load_rotation, dtype=float)
    t_l = task.internal_force if internal_force is None else float(internal_force)
    model = config.plant_model() if model is None else model
    if not config.is_paper_team:
        return _team_equilibrium(config, model, p_load, rotation, t_l, allow_downward)
    axis = rotation[:, 0]
    weight_share = 0.5 * model.load_mass * GRAVITY * E3
    forces = np.stack([weight_share + t_l * axis, weight_share - t_l * axis])
    norms = np.linalg.norm(forces, axis=1)
    for i, agent in enumerate(("master", "slave")):
        if norms[i] < 1e-9:
            raise SingularEquilibriumError(
                f"internal_force={t_l} makes the cable force of the {agent} zero at this attitude; choose another")
    robots, lengths = robot_positions(p_load, rotation, model.anchors_body, forces, model.stiffness, model.rest_length)
    return Equilibrium(p_load, rotation, t_l, forces, robots, forcing_inputs(config, robots, forces), lengths)


def forcing_inputs(config: EnvConfig, robot_positions, cable_forces) -> np.ndarray:
    """Eq. (8): pi_Ai = K_Ai p̄_Ri + f̄_i of every robot, shape (N, 3) [N]."""
    return np.stack([np.asarray(g.stiffness) @ robot_positions[i] + cable_forces[i]
                     for i, g in enumerate(config.gains)])


def _team_equilibrium(config: EnvConfig, model: SystemModel, p_load: np.ndarray, rotation: np.ndarray,
                      t_l: float, allow_downward: bool) -> Equilibrium:
    """:func:`equilibrium` of a team that is not the paper's (``team_statics.team_equilibrium``)."""
    try:
        team = team_equilibrium(p_load, rotation, model.anchors_body, model.load_mass, model.stiffness,
                                model.rest_length, config.load.shape, internal_force=t_l,
                                allow_downward=allow_downward)
    except (SlackCableError, TeamGeometryError) as error:
        raise SingularEquilibriumError(f"internal_force={t_l}: {error}") from None
    return Equilibrium(p_load, rotation, t_l, team.cable_forces, team.robot_positions,
                       forcing_inputs(config, team.robot_positions, team.cable_forces), team.cable_lengths)


def cable_forces(config: EnvConfig, robot_positions, load_position, load_rotation) -> np.ndarray:
    """Eq. (1): f_i = k_i (|l_i| - l0_i)^+ n_i with l_i = p_Ri - b_i; shape (N, 3) [N]."""
    cables, lengths = cable_vectors(config, robot_positions, load_position, load_rotation)
    stiffness, rest = cable_constants(config)
    tension = stiffness * np.maximum(lengths - rest, 0.0)
    return (tension / lengths)[:, None] * cables


def internal_force(forces, target_rotation) -> float:
    """Eq. (5): t_L = ½ (f_1 - f_2) · (R̄_L e1) [N]; > 0 tension, < 0 compression."""
    forces = np.asarray(forces)
    return 0.5 * float(np.dot(forces[0] - forces[1], np.asarray(target_rotation)[:, 0]))


def quintic(tau: float) -> Tuple[float, float, float]:
    """The 5th-order rest-to-rest profile s = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives.

    s(0) = 0, s(1) = 1, s' = s'' = 0 at both ends, s' >= 0 on [0, 1] (monotone). Outside [0, 1]
    tau is clamped (the profile rests at 0 before and at 1 after).

    Args:
        tau: normalised time t / T (dimensionless).

    Returns:
        (s, ds/dtau, d2s/dtau2); divide by T and T^2 for the time derivatives.
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A rotation taking unit vector a onto unit vector b: the smallest one when a . b >= 0;
    otherwise a half turn about the axis normal to a nearest the vertical (a beam turned round
    about the vertical, say), then the smallest one."""
    c = float(np.dot(a, b))
    turn = np.eye(3)
    if c < 0.0:
        axis = E3 - float(np.dot(E3, a)) * a
        if float(np.linalg.norm(axis)) < 1e-6:  # a vertical: about the axis normal to a nearest e1
            axis = np.array([1.0, 0.0, 0.0]) - float(a[0]) * a
        axis = axis / np.linalg.norm(axis)
        turn = 2.0 * np.outer(axis, axis) - np.eye(3)
        a, c = turn @ a, -c
    k = _skew(np.cross(a, b))
    return (np.eye(3) + k + (k @ k) / (1.0 + c)) @ turn


def balancing_rotation(anchors_body, forces, guess) -> np.ndarray:
    """The stable attitude R at which the cable forces exert no torque on the load about its CoM.

    With the forces f_i fixed in the world frame (at rest the slave's is its commanded force and
    the master's the rest of the weight), the torque sum_i (R Lb_i) x f_i is minus the gradient
    on SO(3) of the potential U(R) = -sum_i f_i . (R Lb_i): its zeros are U's stationary points
    and the stable one is U's minimum, the maximum of tr(R^T M) with M = sum_i f_i Lb_i^T
    (Wahba's problem): with M = U S V^T, R = U diag(1, 1, det(U V^T)) V^T.

    When the anchors are collinear with the CoM (the paper's beam, Lb_2 = -Lb_1) M has rank one,
    M = sigma u v^T: R v = u, the anchors' line along f_1 - f_2 for symmetric anchors (so the
    balanced beam is always in tension, t_L = ½ (f_1 - f_2) . R e1 > 0; under compression the
    beam turns round), and the roll about that line is free: R is the smallest rotation of
    ``guess`` doing it (after a half turn about the vertical if the line turns round).

    Args:
        anchors_body: Lb_i, shape (2, 3) [m], load frame, relative to the CoM.
        forces: f_i, shape (2, 3) [N], world frame, the forces on the load at the anchors.
        guess: a rotation (3x3) whose roll is kept when the roll is free (the target attitude).

    Raises:
        ValueError: if M = 0 (e.g. f_1 = f_2 on symmetric anchors: every attitude balances the
            load, none is determined).
    """
    anchors, forces, rotation = (np.asarray(x, dtype=float) for x in (anchors_body, forces, guess))
    moment = forces.T @ anchors  # M = sum_i f_i Lb_i^T [N m]
    left, sigma, right_t = np.linalg.svd(moment)
    scale = float(np.abs(anchors).max() * np.abs(forces).max())
    if sigma[0] <= 1e-12 * max(1.0, scale):
        raise ValueError("f_1 = f_2 on symmetric anchors (M = 0): every attitude balances the load, none is determined")
    if sigma[1] <= 1e-9 * sigma[0]:  # collinear anchors: the roll is free
        arm = rotation @ right_t[0]
        return _rotation_between(arm, left[:, 0]) @ rotation
    flip = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(left @ right_t)))])
    return left @ flip @ right_t


def plant_equilibrium_under(config: EnvConfig, commands_model: Optional[SystemModel] = None,
                            load_position=None, load_rotation=None, internal_force=None,
                            commanded: Optional[Equilibrium] = None) -> Equilibrium:
    """Where the plant comes to rest under commands computed from a (possibly wrong) model.

    The commands are Theorem 1's for the desired pose (p̄_L, R̄_L, t_L) computed with
    ``commands_model`` (default ``config.controller_model()``): pi_Ai = K_Ai p̄'_Ri + f̄'_i. The
    robots are ideal (u_Ri is what they do), the admittances of eq. (3) act on the plant's
    cable forces f_i (eq. 1 with the plant's k_i, l0_i) and nothing else pushes the load. At rest
    (all velocities and accelerations zero):

    1. the slave, K_A2 = 0: 0 = -f_2 + pi_A2, so f_2 = pi_A2 (= f̄'_2, the believed force);
    2. the load's force balance with the PLANT mass: f_1 + f_2 - m_L g e3 = 0, so
       f_1 = m_L g e3 - f_2 (a mass error lands entirely on the master's cable);
    3. the load's torque balance about its CoM with the plant anchors Lb_i:
       (R Lb_1) x f_1 + (R Lb_2) x f_2 = 0, its stable solution (:func:`balancing_rotation`): for
       symmetric anchors the beam axis points along f_1 - f_2 = (m_L - m'_L) g e3 + 2 t_L R̄_L e1,
       so a mass error tilts it towards the vertical, and under compression (t_L < 0) the beam
       turns round (R e1 = -R̄_L e1 with the plant as belief: the simulated rest too); the roll
       is free (the smallest turn from R̄_L is taken, a half turn about the vertical first if
       the beam turns round);
    4. the master: 0 = -K_A1 p_R1 - f_1 + pi_A1, so p_R1 = K_A1^-1 (pi_A1 - f_1)
       = p̄'_R1 + K_A1^-1 (f̄'_1 - f_1);
    5. eq. (1) with the plant's cable: l_1 = (|f_1| / k_1 + l0_1) f_1 / |f_1| from the anchor
       b_1 = p_R1 - l_1, so p_L = b_1 - R Lb_1; the slave hangs at p_R2 = b_2 + l_2 with
       b_2 = p_L + R Lb_2 and l_2 = (|f_2| / k_2 + l0_2) f_2 / |f_2|.

    With the plant as the model and t_L > 0 this is Theorem 1's equilibrium itself (f_i = f̄_i,
    R = R̄_L, p_R1 = p̄_R1) when the anchors satisfy Assumption 1 (Lb_2 = -Lb_1 along e1).
    No external wrench (``disturbances``) is accounted for.

    Args:
        config: the plant, the admittance gains and the task (target pose, t_L).
        commands_model: the model the commands are computed from; default the controller's.
        load_position, load_rotation, internal_force: the desired pose and t_L [m, -, N];
            default the task's target.
        commanded: the commands themselves (its ``forcing_inputs`` pi_Ai; the desired pose is its
            ``load_rotation``), computed some other way than Theorem 1; then `commands_model`,
            `load_position`, `load_rotation` and `internal_force` must be None.

    Returns:
        The plant's rest state as an :class:`Equilibrium`: its load pose, cable forces, robot
        positions, cable lengths, the forcing inputs that were commanded, and
        ``internal_force`` = ½ (f_1 - f_2) · R e1 of eq. (5) at the reached attitude R.

    Raises:
        ValueError: if the slave's K_A2 is not zero (its rest position then couples the
            statics), a cable force vanishes, or no attitude balances the load.
        SingularEquilibriumError: the commands themselves are singular (see :func:`equilibrium`).
    """
    if not config.is_paper_team:
        raise ValueError("plant_equilibrium_under is the two-robot beam's closed form "
                         f"(num_robots={config.num_robots}, load.shape={config.load.shape!r})")
    if commanded is None:
        commanded = equilibrium(config, load_position, load_rotation, internal_force,
                                model=config.controller_model() if commands_model is None else commands_model)
    elif any(value is not None for value in (commands_model, load_position, load_rotation, internal_force)):
        raise ValueError("give either commanded= or the model and pose to compute the commands from, not both")
    for agent, gains in zip(config.agents[1:], config.gains[1:]):
        if np.any(np.asarray(gains.stiffness)):
            raise ValueError(f"gains.{agent}.stiffness must be zero for the closed form (the slave's K_A2 = 0)")
    plant = config.plant_model()
    f_slave = commanded.forcing_inputs[1]
    f_master = plant.load_mass * GRAVITY * E3 - f_slave
    forces = np.stack([f_master, f_slave])
    norms = np.linalg.norm(forces, axis=1)
    for agent, norm in zip(config.agents, norms):
        if norm < 1e-9:
            raise ValueError(f"the {agent}'s cable force is zero at the plant's rest: its direction is not determined")
    anchors = plant.anchors_body
    rotation = balancing_rotation(anchors, forces, commanded.load_rotation)
    gain_master = np.asarray(config.gains[0].stiffness, dtype=float)
    robot_master = np.linalg.solve(gain_master, commanded.forcing_inputs[0] - f_master)
    lengths = norms / np.array(plant.stiffness) + np.array(plant.rest_length)
    cables = (lengths / norms)[:, None] * forces
    load_position = robot_master - cables[0] - rotation @ anchors[0]
    robot_slave = load_position + rotation @ anchors[1] + cables[1]
    t_l = 0.5 * float(np.dot(f_master - f_slave, rotation[:, 0]))
    return Equilibrium(load_position, rotation, t_l, forces, np.stack([robot_master, robot_slave]),
                       commanded.forcing_inputs.copy(), lengths)
