"""The pre-mission commands each robot receives: the reference the team regulates to.

The commands come from Theorem 1 applied to the desired load pose and internal force, using the
system *as the controller believes it to be* (``config.controller_model()``: the ``controller``
section over the plant):

* ``forcing_input`` pi_Ai = K_Ai p̄_Ri + f̄_i (eq. 8),
* ``expected_cable_force`` f̄_i (eqs. 6-7),
* ``target_position`` p̄_Ri (eq. 7; the master's, and the slave's only with
  ``task.slave_knows_target_position``).

:class:`ConstantReference` holds them fixed for the episode, as in the paper's regulation
experiments. :class:`TransportReference` moves the reference load pose from the start pose to
the target along a 5th-order rest-to-rest polynomial and gives the master the commands of the
reference pose at each time; the slave keeps the target's (it has no communication). Both offer
the interface the task calls: ``commands_at(time)``, ``reference_errors(...)``, ``reset()``,
``moving`` and ``target`` (the FINAL equilibrium, what the task's metrics are measured to).
"""

from __future__ import annotations

import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.core.frames import rotation_from_rpy
from cable_comanip_env.core.params import GRAVITY, EnvConfig, ReferenceFeedforward
from cable_comanip_env.core.statics import Equilibrium, SingularEquilibriumError, equilibrium, quintic
from cable_comanip_env.task.rewards import attitude_error, position_error

#: Step in the path parameter s of the central differences of the master's attitude-dependent
#: offset p̄_R1 - p̄_L (truncation error ~ h^2 / 6 of its third derivative, round-off ~ 1e-16 / h^2).
PATH_STEP = 1e-3


def _flat(blocks: Sequence[str], values: Mapping[str, Union[np.ndarray, Sequence[float]]]) -> List[float]:
    return [float(x) for name in blocks for x in values[name]]


def _equilibrium_blocks(target: Equilibrium, index: int) -> Dict[str, np.ndarray]:
    return {"forcing_input": target.forcing_inputs[index], "expected_cable_force": target.cable_forces[index],
            "target_position": target.robot_positions[index]}


class ConstantReference:
    """The constant pre-mission commands of the task's target pose.

    Args:
        config: the controller's model of the system and the task's target and internal force.
        blocks: per agent, the names of its command blocks in observation order.

    Raises:
        SingularEquilibriumError: the internal force makes some desired cable force zero.
    """

    #: Whether the commands change during an episode.
    moving = False

    def __init__(self, config: EnvConfig, blocks: Mapping[str, Sequence[str]]):
        #: The Theorem-1 equilibrium of the target (p̄_L, R̄_L, t_L, f̄_i, p̄_Ri, pi_Ai), computed
        #: from the controller's model of the system.
        self.target: Equilibrium = equilibrium(config, model=config.controller_model())
        self.agents = tuple(config.agents)
        self._commands: Dict[str, List[float]] = {
            agent: _flat(blocks[agent], _equilibrium_blocks(self.target, i)) for i, agent in enumerate(self.agents)}
        self._ordered = [self._commands[agent] for agent in self.agents]

    def commands(self, agent: str) -> List[float]:
        """The agent's command blocks as one flat list of floats (a copy)."""
        return list(self._commands[agent])

    def commands_at(self, time: float) -> List[List[float]]:
        """Every agent's command blocks at `time` [s], in agent order (not to be modified)."""
        return self._ordered

    def reference_errors(self, load_position: Sequence[float], load_axis: Sequence[float],
                         time: float) -> Optional[Tuple[float, float]]:
        """Position [m] and attitude [rad] errors to the reference pose at `time`, or None when
        the reference is the target itself (the errors to the target apply)."""
        return None

    def reset(self) -> None:
        """Start an episode (the reference starts over)."""


class TransportReference:
    """A rest-to-rest transport of the reference load pose from the start pose to the target.

    The reference pose at time t [s] is, with tau = t / T (T = ``task.transport_duration``) and
    s = 10 tau^3 - 15 tau^4 + 6 tau^5 (:func:`~cable_comanip_env.core.statics.quintic`):

    * position p_L(t) = p_0 + s (p̄_L - p_0), world frame [m];
    * attitude: roll, pitch and yaw each linear in s from ``task.start_rpy`` to
      ``task.target_rpy`` (the numbers as given, not wrapped: the user chooses the way round);
      R(t) = Rz(yaw) Ry(pitch) Rx(roll). Before 0 it is the start pose, after T the target;
    * internal force t_L constant.

    The master's commands at t are Theorem 1 at the reference pose with the controller's model:
    ``target_position`` p̄_R1(t), ``expected_cable_force`` f̄_1(t), ``forcing_input``
    pi_A1(t) = K_A1 p̄_R1(t) + f̄_1(t), plus M_A1 p̈̄_R1(t) + B_A1 ṗ̄_R1(t) with
    ``task.reference_feedforward: admittance`` (then p̄_R1(t) is an exact trajectory of the
    master's eq. (3) when its cable force is f̄_1(t)). The derivatives use the chain rule
    ṗ̄_R1 = P'(s) ṡ, p̈̄_R1 = P'(s) s̈ + P''(s) ṡ^2 with P(s) = p_L(s) + Q(s): the position part is
    exact, the attitude-dependent offset Q = p̄_R1 - p_L is differentiated by central differences
    in s of step :data:`PATH_STEP` (exactly zero when the attitude does not change).

    Every other agent (the slave) keeps the target's commands throughout: it has no
    communication and only knows its pre-mission command (the paper's pi_A2(t) = pi̅'_A2).

    The commands of the last time asked are cached (the task asks every step, observations and
    infos at the same time); from T on the final lists are returned.

    Args:
        config: the controller's model, the task's start pose, target, t_L, duration and
            feed-forward.
        blocks: per agent, the names of its command blocks in observation order.

    Raises:
        ValueError: the config has no transport (``task.transport_duration`` is 0 or there is no
            start pose).
        SingularEquilibriumError: the internal force makes some desired cable force zero on the way.
    """

    moving = True

    def __init__(self, config: EnvConfig, blocks: Mapping[str, Sequence[str]]):
        task = config.task
        if task.transport_duration <= 0.0 or task.start_position is None or task.start_rpy is None:
            raise ValueError("a transport needs task.transport_duration > 0 and task.start_position/start_rpy")
        self._config = config
        self._model = config.controller_model()
        self.agents = tuple(config.agents)
        #: T [s], the duration of the motion.
        self.duration: float = task.transport_duration
        #: The Theorem-1 equilibrium of the target (the final reference), controller's model.
        self.target: Equilibrium = equilibrium(config, model=self._model)
        #: The Theorem-1 equilibrium of the start pose, controller's model.
        self.start: Equilibrium = equilibrium(config, task.start_position, rotation_from_rpy(task.start_rpy),
                                              model=self._model)
        self.feedforward = task.reference_feedforward == ReferenceFeedforward.ADMITTANCE
        self._start_position = np.asarray(task.start_position, dtype=float)
        self._travel = np.asarray(task.target_position, dtype=float) - self._start_position
        self._start_rpy = np.asarray(task.start_rpy, dtype=float)
        self._turn = np.asarray(task.target_rpy, dtype=float) - self._start_rpy
        self._turns = bool(np.any(self._turn))
        gains = config.gains[0]
        self._inertia = [[float(x) for x in row] for row in np.asarray(gains.inertia, dtype=float)]
        self._damping = [[float(x) for x in row] for row in np.asarray(gains.damping, dtype=float)]
        # The hot path (every control step) in plain floats: the master's Theorem 1 at a pose.
        self._gain_rows = [[float(x) for x in row] for row in np.asarray(gains.stiffness, dtype=float)]
        self._weight_share = 0.5 * self._model.load_mass * GRAVITY
        self._t_l = task.internal_force
        self._anchor = [float(x) for x in self._model.anchors_body[0]]
        self._stiffness, self._rest = float(self._model.stiffness[0]), float(self._model.rest_length[0])
        self._p0, self._dp = self._start_position.tolist(), self._travel.tolist()
        self._rpy0, self._drpy = self._start_rpy.tolist(), self._turn.tolist()
        self._master_blocks = tuple(blocks[self.agents[0]])
        self._final = [_flat(blocks[agent], _equilibrium_blocks(self.target, i)) for i, agent in enumerate(self.agents)]
        self._final_axis = [float(x) for x in self.target.load_rotation[:, 0]]
        self._final_position = [float(x) for x in self.target.load_position]
        self._cached_time: Optional[float] = None
        self._cached: Tuple[List[List[float]], List[float], List[float]] = (self._final, [], [])

    # ------------------------------------------------------------------ the path
    def path(self, s: float) -> Tuple[np.ndarray, np.ndarray]:
        """The reference load pose at path parameter s (0 start, 1 target): (p_L [m], R_L)."""
        return self._start_position + s * self._travel, rotation_from_rpy(self._start_rpy + s * self._turn)

    def pose(self, time: float) -> Tuple[np.ndarray, np.ndarray]:
        """The reference load pose at `time` [s]: (p_L [m], R_L), world frame."""
        return self.path(quintic(time / self.duration)[0])

    def _master_at(self, s: float) -> Tuple[List[float], List[float], List[float], List[float]]:
        """p_L, R_L e1, f̄_1 and p̄_R1 at path parameter s, Theorem 1 (eqs. 6-7) of the controller's
        model in plain floats (the same arithmetic as :func:`~cable_comanip_env.core.statics.equilibrium`)."""
        p0, dp, r0, dr = self._p0, self._dp, self._rpy0, self._drpy
        position = [p0[0] + s * dp[0], p0[1] + s * dp[1], p0[2] + s * dp[2]]
        roll, pitch, yaw = r0[0] + s * dr[0], r0[1] + s * dr[1], r0[2] + s * dr[2]
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                                  math.cos(yaw), math.sin(yaw))
        rotation = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
                    (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
                    (-sp, cp * sr, cp * cr))
        axis = [rotation[0][0], rotation[1][0], rotation[2][0]]
        t_l = self._t_l
        force = [t_l * axis[0], t_l * axis[1], self._weight_share + t_l * axis[2]]
        norm = math.hypot(force[0], force[1], force[2])
        if norm < 1e-9:
            raise SingularEquilibriumError(
                f"internal_force={t_l} makes the cable force of the {self.agents[0]} zero on the transport; "
                "choose another")
        stretch = (norm / self._stiffness + self._rest) / norm
        a = self._anchor
        robot = [position[j] + rotation[j][0] * a[0] + rotation[j][1] * a[1] + rotation[j][2] * a[2]
                 + stretch * force[j] for j in range(3)]
        return position, axis, force, robot

    def master_equilibrium(self, time: float) -> Tuple[List[float], List[float], List[float], List[float],
                                                       List[float], List[float]]:
        """The reference at `time` [s]: p_L [m], R_L e1, the master's f̄_1 [N], p̄_R1 [m],
        ṗ̄_R1 [m/s] and p̈̄_R1 [m/s^2] (Theorem 1 with the controller's model)."""
        tau = time / self.duration
        s, ds, dds = quintic(tau)
        position, axis, force, robot = self._master_at(s)
        rate, curvature = list(self._dp), [0.0, 0.0, 0.0]  # P'(s) and P''(s)
        if self._turns and 0.0 < tau < 1.0:
            h = PATH_STEP
            p_ahead, _, _, r_ahead = self._master_at(s + h)
            p_behind, _, _, r_behind = self._master_at(s - h)
            offsets = [[r[j] - p[j] for j in range(3)] for p, r in ((p_ahead, r_ahead), (position, robot),
                                                                    (p_behind, r_behind))]
            rate = [rate[j] + (offsets[0][j] - offsets[2][j]) / (2.0 * h) for j in range(3)]
            curvature = [(offsets[0][j] - 2.0 * offsets[1][j] + offsets[2][j]) / (h * h) for j in range(3)]
        speed, acceleration = ds / self.duration, dds / self.duration ** 2
        velocity = [rate[j] * speed for j in range(3)]
        return (position, axis, force, robot, velocity,
                [rate[j] * acceleration + curvature[j] * speed * speed for j in range(3)])

    # ------------------------------------------------------------------ the task's interface
    def _at(self, time: float) -> Tuple[List[List[float]], List[float], List[float]]:
        if time == self._cached_time:
            return self._cached
        position, axis, force, robot, velocity, acceleration = self.master_equilibrium(time)
        k = self._gain_rows
        forcing = [k[j][0] * robot[0] + k[j][1] * robot[1] + k[j][2] * robot[2] + force[j] for j in range(3)]
        if self.feedforward:
            m, b = self._inertia, self._damping
            forcing = [forcing[j] + m[j][0] * acceleration[0] + m[j][1] * acceleration[1] + m[j][2] * acceleration[2]
                       + b[j][0] * velocity[0] + b[j][1] * velocity[1] + b[j][2] * velocity[2] for j in range(3)]
        values = {"forcing_input": forcing, "expected_cable_force": force, "target_position": robot}
        master = [x for name in self._master_blocks for x in values[name]]
        self._cached_time = time
        self._cached = ([master] + self._final[1:], position, axis)
        return self._cached

    def commands(self, agent: str, time: float = math.inf) -> List[float]:
        """The agent's command blocks at `time` [s] (default: the final ones) as a flat list (a copy)."""
        return list(self.commands_at(time)[self.agents.index(agent)])

    def commands_at(self, time: float) -> List[List[float]]:
        """Every agent's command blocks at `time` [s], in agent order (not to be modified)."""
        if time >= self.duration:
            return self._final
        return self._at(time)[0]

    def reference_errors(self, load_position: Sequence[float], load_axis: Sequence[float],
                         time: float) -> Optional[Tuple[float, float]]:
        """|p_L - p_L(t)| [m] and the angle between R_L e1 and R_L(t) e1 [rad], to the reference
        pose at `time` (the target's from T on)."""
        if time >= self.duration:
            position, axis = self._final_position, self._final_axis
        else:
            _, position, axis = self._at(time)
        return position_error(load_position, position), attitude_error(load_axis, axis)

    def reset(self) -> None:
        """Start an episode (the reference is a function of time only: nothing to restart)."""


#: Either kind of reference (the interface the task uses).
Reference = Union[ConstantReference, TransportReference]


def make_reference(config: EnvConfig, blocks: Mapping[str, Sequence[str]]) -> Reference:
    """The scenario's reference: a :class:`TransportReference` when ``task.transport_duration``
    is positive, else the constant commands of the target pose."""
    if config.task.transport_duration > 0.0:
        return TransportReference(config, blocks)
    return ConstantReference(config, blocks)
