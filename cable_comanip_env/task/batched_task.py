"""The task of :class:`~cable_comanip_env.task.cable_task.CableTask`, vectorised over many copies.

:class:`BatchedTask` computes, for ``N`` copies at once and as NumPy arrays, what the single env's
task computes with Python floats at every step: the cable tensions, the storage function V, the
first violated termination limit, each agent's local observation (with Gaussian measurement
noise drawn from each copy's own generator, in the single env's order), the reward terms, the
rewards and the numeric infos (the keys of ``info_format="numeric"``). It reads every constant
(targets, gains, limits, weights, bands, bounds) from a ``CableTask`` of the same scenario, so the
two cannot drift apart; a test checks every copy against a single env stepped with the same seed
and actions (observations bit for bit in the tests, numbers to 1e-10).

It covers the scenarios one batched MuJoCo call can step with no per-copy Python: the ideal
robots, a constant reference, and measurement noise (:func:`unsupported_features` names what
else a scenario uses; the batched env then steps single envs instead).

Arrays: copies on the leading axis, then robots in agent order; world frame; units as in the env
card (m, m/s, N, rad, J).
"""

from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.core.reward_weights import RewardMode
from cable_comanip_env.sim.batched_physics import BatchReadouts
from cable_comanip_env.task.cable_task import CableTask
from cable_comanip_env.task.observations import COMMAND_BLOCKS
from cable_comanip_env.task.references import ConstantReference
from cable_comanip_env.task.rewards import band_violations
from cable_comanip_env.task.sensors import MEASURED_SIZE
from cable_comanip_env.task.termination import TERMINATION_REASONS, TerminationReason

#: Termination codes (indices into ``TERMINATION_REASONS``) in the order ``TerminationCheck`` tests them.
_CODE = {reason: TERMINATION_REASONS.index(reason.value) for reason in TerminationReason}
NON_FINITE_CODE = _CODE[TerminationReason.NON_FINITE_STATE]
_CHECK_CODES = tuple(_CODE[reason] for reason in (
    TerminationReason.CABLE_BROKEN, TerminationReason.ROBOT_COLLISION, TerminationReason.ROBOT_HIT_BEAM,
    TerminationReason.LOAD_LEFT_WORKSPACE, TerminationReason.ROBOT_LEFT_WORKSPACE, TerminationReason.OVERSPEED))


def unsupported_features(task: CableTask) -> List[str]:
    """What a scenario uses that :class:`BatchedTask` does not vectorise (empty: it covers it)."""
    config = task.config
    found = []
    if config.robot_model.value != "double_integrator":
        found.append(f"robot_model={config.robot_model.value!r}")
    if not isinstance(task.reference, ConstantReference):
        found.append("a moving reference (transport)")
    if task.disturbances.active:
        found.append("disturbances (wrench, gusts or actuation lag)")
    if task.sensors.delayed or task.sensors.biased:
        found.append("sensor delays or force bias")
    if config.randomization.enabled:
        found.append("randomization")
    if len(task.agents) != 2:
        found.append(f"a team of {len(task.agents)} robots")
    return found


class BatchedTask:
    """Observations, rewards, terminations and infos of ``N`` copies of a task, as arrays.

    Args:
        task: the single env's task of the scenario (its constants are read, never changed).
        columns: the columns of ``BatchReadouts.flat`` by field (``BatchedPhysics.columns``).

    Raises:
        ValueError: the scenario uses a feature listed by :func:`unsupported_features`.
    """

    def __init__(self, task: CableTask, columns: Mapping[str, slice]):
        missing = unsupported_features(task)
        if missing:
            raise ValueError(f"BatchedTask does not vectorise {', '.join(missing)}")
        config, q = task.config, task.quantities
        self.agents: Tuple[str, ...] = task.agents
        self.robots = len(self.agents)
        # --- errors, tensions, V (TaskQuantities)
        self.target_position = np.asarray(q.target_position)
        self.target_axis = np.asarray(q.target_axis)
        self.target_pitch, self.target_yaw = q.target_pitch, q.target_yaw
        self.target_forces = np.asarray(q.target_forces).reshape(self.robots, 3)
        self.target_robots = np.asarray(q.target_robots).reshape(self.robots, 3)
        self.alignment, self.offset = q.alignment, q.offset
        self.load_mass = q.load_mass
        self.load_inertia = np.asarray(q.load_inertia)
        self.inverse_stiffness = np.asarray(q.inverse_stiffness)
        self.gain_inertia = np.stack(q.gain_inertia)      # (R, 3, 3)
        self.gain_stiffness = np.stack(q.gain_stiffness)  # (R, 3, 3)
        self.diagonal = q.diagonal_gains is not None
        if self.diagonal:
            self.inertia_diagonal = np.diagonal(self.gain_inertia, axis1=1, axis2=2).copy()
            self.stiffness_diagonal = np.diagonal(self.gain_stiffness, axis1=1, axis2=2).copy()
        # --- termination (TerminationCheck)
        check = task.check_termination
        self.breaking = np.asarray(check.breaking)
        self.pairs = [(i // 3, j // 3, clearance) for i, j, clearance in check.pairs]
        self.beam_clearance = np.asarray(check.beam_clearance)  # (R,)
        self.beam_reach = check.beam_reach
        self.load_low, self.load_high = np.asarray(check.load_low), np.asarray(check.load_high)
        self.robot_low, self.robot_high = np.asarray(check.robot_low), np.asarray(check.robot_high)
        self.max_speed_sq, self.max_angular_speed_sq = check.max_speed_sq, check.max_angular_speed_sq
        # --- observations
        commands = task.reference.commands_at(0.0)
        self.commands = [np.asarray(c, dtype=np.float64) for c in commands]
        self.observation_sizes = [task.observation_spaces[a].shape[0] for a in self.agents]
        self.bounds = [(task.observation_spaces[a].low, task.observation_spaces[a].high) for a in self.agents]
        for agent, size, command in zip(self.agents, self.observation_sizes, self.commands):
            layout = task.layouts[agent]
            if size != MEASURED_SIZE + command.size or any(n not in COMMAND_BLOCKS for n in list(layout)[3:]):
                raise ValueError(f"unexpected observation layout of {agent!r}: {list(layout)}")
        self.noise_std = task.sensors.std  # (R, 9) or None
        # Each agent's measured blocks (position, velocity, cable force) as columns of the flat read-outs.
        self._measured_columns = [
            np.concatenate([np.arange(columns[field].start, columns[field].stop)[3 * i:3 * i + 3]
                            for field in ("robot_positions", "robot_velocities", "cable_forces")])
            for i in range(self.robots)]
        self._commands32 = [command.astype(np.float32) for command in self.commands]
        # --- reward and infos (RewardFunction)
        reward = task.reward
        weights = reward.weights
        self.team = weights.mode is RewardMode.TEAM
        self.weights = (weights.position, weights.attitude, weights.effort, weights.action_rate,
                        weights.tension_band, weights.storage)
        self.terms: Tuple[str, ...] = reward.terms
        self.bands = np.asarray(reward.bands)  # (R, 2)
        self.success_position = config.task.success_position_tolerance
        self.success_attitude = config.task.success_attitude_tolerance
        # --- thrusts of ideal robots: |m (u + g e3) + f|
        robots = config.robots
        self.thrust_scale = np.array([r.mass * r.max_acceleration for r in robots])
        self.weight = np.zeros((self.robots, 3))  # m_Ri g e3
        self.weight[:, 2] = [r.mass * GRAVITY for r in robots]

    # ------------------------------------------------------------------ quantities
    def tensions(self, forces: np.ndarray) -> np.ndarray:
        """|f_i| of every cable, (N, R) [N]."""
        return _norm(forces)

    def storage(self, s: BatchReadouts, tensions: np.ndarray) -> np.ndarray:
        """V of eq. (18) per copy, (N,) [J], zero at the target (``TaskQuantities.storage``)."""
        error = self.target_robots - s.robot_positions
        v = s.robot_velocities
        if self.diagonal:
            twice = (np.einsum("nrk,rk,nrk->n", v, self.inertia_diagonal, v)
                     + np.einsum("nrk,rk,nrk->n", error, self.stiffness_diagonal, error))
        else:
            twice = (np.einsum("nri,rij,nrj->n", v, self.gain_inertia, v)
                     + np.einsum("nri,rij,nrj->n", error, self.gain_stiffness, error))
        work = np.einsum("nrk,rk->n", s.robot_positions - s.anchors, self.target_forces)
        vl, w = s.load_velocity, s.load_angular_velocity
        twice += self.load_mass * np.einsum("nk,nk->n", vl, vl) + np.einsum("nk,k,nk->n", w, self.load_inertia, w)
        spring = np.einsum("nr,nr,r->n", tensions, tensions, self.inverse_stiffness)
        alignment = self.alignment * (1.0 - s.load_axis @ self.target_axis)
        return 0.5 * (twice + spring) - work + alignment + self.offset

    def termination_codes(self, s: BatchReadouts, tensions: np.ndarray) -> np.ndarray:
        """The first violated limit of each copy as a termination code, (N,) int64 (0: none), in
        ``TerminationCheck``'s order (cable, collision, beam, load workspace, robot workspace, speed).

        Each limit is tested as ``TerminationCheck`` tests it; the cheap tests come first and the
        beam's segment distance is computed only for copies with a robot within reach of the beam.
        """
        p = s.robot_positions
        n = len(p)
        broken = (tensions > self.breaking).any(axis=1)
        collision = np.zeros(n, bool)
        for i, j, clearance in self.pairs:
            collision |= _norm(p[:, i] - p[:, j]) < clearance
        near = _norm(p - s.load_position[:, None]) < self.beam_reach  # (N, R)
        hit = np.zeros(n, bool)
        if near.any():
            rows = np.flatnonzero(near.any(axis=1))
            hit[rows] = self._hits_beam(p[rows], s.anchors[rows], near[rows])
        load = s.load_position
        load_out = ~((self.load_low < load) & (load < self.load_high)).all(axis=1)
        robot_out = ~((self.robot_low < p) & (p < self.robot_high)).all(axis=(1, 2))
        v, vl, w = s.robot_velocities, s.load_velocity, s.load_angular_velocity
        overspeed = ((np.einsum("nrk,nrk->nr", v, v) > self.max_speed_sq).any(axis=1)
                     | (np.einsum("nk,nk->n", vl, vl) > self.max_speed_sq)
                     | (np.einsum("nk,nk->n", w, w) > self.max_angular_speed_sq))
        checks = (broken, collision, hit, load_out, robot_out, overspeed)
        codes = np.zeros(n, np.int64)
        if not (broken | collision | hit | load_out | robot_out | overspeed).any():
            return codes  # the usual step: nothing to sort out
        for code, violated in reversed(list(zip(_CHECK_CODES, checks))):  # the earlier checks win
            codes[violated] = code
        return codes

    def _hits_beam(self, p: np.ndarray, anchors: np.ndarray, near: np.ndarray) -> np.ndarray:
        """Whether a robot near the beam is closer to it than its clearance, (n,) bool, for robot
        positions (n, R, 3), anchors (n, R, 3) and the (n, R) near mask. The beam is the segment
        between the first two anchors (``termination._segment_distance``)."""
        a = anchors[:, 0]
        d = anchors[:, 1] - a
        den = (d * d).sum(axis=1)
        rel = p - a[:, None]                                        # (n, R, 3)
        with np.errstate(invalid="ignore", divide="ignore"):
            fraction = np.clip(np.einsum("nrk,nk->nr", rel, d) / den[:, None], 0.0, 1.0)
        fraction[den == 0.0] = 0.0
        segment = _norm(rel - fraction[:, :, None] * d[:, None])
        return np.asarray((near & (segment < self.beam_clearance)).any(axis=1))

    # ------------------------------------------------------------------ observations
    def observe(self, s: BatchReadouts, rngs: Sequence[np.random.Generator], clip: np.ndarray) -> List[np.ndarray]:
        """Each agent's observations, (N, obs_dim) float32, in agent order.

        Args:
            s: the read-outs.
            rngs: each copy's generator (noise: 9 standard normals per agent, agent order, as the
                single env draws them).
            clip: (N,) bool, copies to clip into the observation spaces (terminated ones; all of
                them when the sensors are noisy).
        """
        n = len(s.flat)
        observations = []
        for size, columns, command in zip(self.observation_sizes, self._measured_columns, self._commands32):
            obs = np.empty((n, size), np.float32)
            obs[:, :MEASURED_SIZE] = s.flat[:, columns]  # float64 rounded to float32, as np.array(..., float32)
            obs[:, MEASURED_SIZE:] = command
            observations.append(obs)
        if self.noise_std is not None:
            normals = np.stack([rng.standard_normal((self.robots, MEASURED_SIZE)) for rng in rngs])
            for (low, high), i, obs in zip(self.bounds, range(self.robots), observations):
                obs[:, :MEASURED_SIZE] += self.noise_std[i] * normals[:, i]
                np.clip(obs, low, high, out=obs)  # noisy sensors: every copy is clipped, in place
        elif clip.any():
            for (low, high), obs in zip(self.bounds, observations):
                obs[clip] = np.clip(obs[clip], low, high)
        return observations

    # ------------------------------------------------------------------ rewards and infos
    def evaluate(self, s: BatchReadouts, tensions: np.ndarray, storage: np.ndarray, actions: np.ndarray,
                 previous: Optional[np.ndarray], codes: np.ndarray, time: np.ndarray
                 ) -> Tuple[List[np.ndarray], List[Dict[str, np.ndarray]]]:
        """Rewards and numeric infos of every agent.

        Args:
            s, tensions, storage: the state after the step, its (N, R) tensions and (N,) V.
            actions: (N, R, 3) clipped normalised actions of the step.
            previous: (N, R, 3) actions of the step before (``action_rate``), NaN rows where the
                step is an episode's first; None when ``action_rate`` is not weighted.
            codes: (N,) termination codes; time: (N,) simulated time [s].

        Returns:
            ``(rewards, infos)`` in agent order: (N,) float64 rewards, and dicts of (N,) arrays
            with the keys of the single env's numeric infos, in its order. Arrays of quantities
            shared by the agents (the load's errors, V, the time, ...) are one array in every
            agent's dict; each call returns new arrays.
        """
        w_position, w_attitude, w_effort, w_rate, w_band, w_storage = self.weights
        position_error = _norm(s.load_position - self.target_position)
        attitude_error = np.arccos(np.minimum(np.maximum(s.load_axis @ self.target_axis, -1.0), 1.0))
        axis = s.load_axis
        pitch = np.arctan2(-axis[:, 2], np.hypot(axis[:, 0], axis[:, 1]))
        yaw = np.arctan2(axis[:, 1], axis[:, 0])
        pitch_yaw = np.abs(_wrap(pitch - self.target_pitch)) + np.abs(_wrap(yaw - self.target_yaw))
        f = s.cable_forces
        internal = 0.5 * ((f[:, 0] - f[:, 1]) @ self.target_axis)
        success = (position_error < self.success_position) & (attitude_error < self.success_attitude)
        per_robot = {"effort": np.einsum("nrk,nrk->nr", actions, actions)}  # (N, R)
        if w_rate:
            assert previous is not None
            change = actions - previous
            per_robot["action_rate"] = np.nan_to_num(np.einsum("nrk,nrk->nr", change, change), nan=0.0)
        if w_band:
            low, high = self.bands[:, 0], self.bands[:, 1]
            per_robot["tension_band"] = band_violations(tensions, low, high)
        if self.team:  # every per-robot term is the mean over the agents
            per_robot = {name: np.repeat(values.mean(axis=1, keepdims=True), self.robots, axis=1)
                         for name, values in per_robot.items()}
        cost = (w_position * position_error + w_attitude * attitude_error)[:, None] + w_effort * per_robot["effort"]
        if w_rate:
            cost += w_rate * per_robot["action_rate"]
        if w_band:
            cost += w_band * per_robot["tension_band"]
        if w_storage:
            cost += w_storage * storage[:, None]
        thrust = _norm(self.thrust_scale[:, None] * actions + f + self.weight)
        common = {"load_position_error": position_error, "load_attitude_error": attitude_error,
                  "reference_position_error": position_error, "reference_attitude_error": attitude_error,
                  "load_pitch_yaw_error": pitch_yaw, "internal_force": internal, "storage": storage,
                  "is_success": success, "time": time, "termination_code": codes}
        shared_terms = {"position_error": position_error, "attitude_error": attitude_error, "storage": storage}
        rewards, infos = [], []
        for i in range(self.robots):
            info = {**common, "cable_tension": tensions[:, i], "thrust": thrust[:, i]}
            for name in self.terms:
                info["reward_term_" + name] = shared_terms[name] if name in shared_terms else per_robot[name][:, i]
            rewards.append(-cost[:, i])
            infos.append(info)
        return rewards, infos


def _norm(vectors: np.ndarray) -> np.ndarray:
    """Euclidean norms over the last axis (cheaper than ``np.linalg.norm`` on small arrays)."""
    return np.sqrt(np.einsum("...k,...k->...", vectors, vectors))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles in [-pi, pi) [rad] (``core.frames.wrap_angle``)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
