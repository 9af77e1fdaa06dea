"""The task: what the agents observe, what they are rewarded for, and when an episode fails.

:class:`CableTask` is everything of an env step that is not physics and not API: the reference
(the pre-mission commands), the measurement model, the observations, the task metrics and
infos, the reward, the termination check and the initial-state distribution. The env's step is
``parse actions -> task.before_step -> physics.step -> read-outs -> task checks, observes and
evaluates``.

All per-step work runs on the float lists of a :class:`~cable_comanip_env.sim.physics.Snapshot`
(the hot path); :mod:`cable_comanip_env.core` holds the NumPy specification it is tested against.
"""

from __future__ import annotations

from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.frames import quaternion_from_rpy
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.sim.physics import CablePhysics, Snapshot
from cable_comanip_env.task.observations import (
    COMMAND_BLOCKS,
    observation_layout,
    observation_space,
    state_layout,
    state_space,
)
from cable_comanip_env.task.quantities import TaskQuantities
from cable_comanip_env.task.disturbances import Disturbances, EpisodeDraw
from cable_comanip_env.task.references import make_reference
from cable_comanip_env.task.rewards import RewardFunction
from cable_comanip_env.task.rewards import attitude_error as _attitude_error
from cable_comanip_env.task.rewards import position_error as _position_error
from cable_comanip_env.task.sensors import MeasurementModel
from cable_comanip_env.task.termination import TerminationCheck, TerminationReason


class CableTask:
    """The regulation task of a scenario (see the env card of ``CableComanipEnv``).

    Args:
        config: the scenario.

    Raises:
        SingularEquilibriumError: the target's internal force makes a desired cable force zero.
    """

    def __init__(self, config: EnvConfig):
        self.config = config
        self.agents: Tuple[str, ...] = tuple(config.agents)
        task = config.task
        self.layouts = {a: observation_layout(config, a) for a in self.agents}
        self.observation_spaces = {a: observation_space(config, a) for a in self.agents}
        self.state_layout = state_layout(len(self.agents))
        self.state_space = state_space(config)
        self.reference = make_reference(
            config, {a: [n for n in self.layouts[a] if n in COMMAND_BLOCKS] for a in self.agents})
        #: The Theorem-1 equilibrium of the target pose (from the controller's model).
        self.target = self.reference.target
        self.quantities = TaskQuantities(config, self.target)
        self.sensors = MeasurementModel(config, self.agents)
        self.disturbances = Disturbances(config)
        first = self.observation_spaces[self.agents[0]]
        self.check_termination = TerminationCheck(config, first.low[:3].tolist(), first.high[:3].tolist())
        # (agent, offset of its robot in the snapshot's 3N lists, observation size) in agent order
        self._observation_rows = [(a, 3 * i, self.observation_spaces[a].shape[0]) for i, a in enumerate(self.agents)]
        self._bounds = [(self.observation_spaces[a].low, self.observation_spaces[a].high) for a in self.agents]
        self._target_state = np.concatenate([
            self.target.load_position, quaternion_from_rpy(task.target_rpy), [self.target.internal_force]])
        self.reward = RewardFunction(config)
        self._no_actions = [(0.0, 0.0, 0.0)] * len(self.agents)
        self._success_position = task.success_position_tolerance
        self._success_attitude = task.success_attitude_tolerance

    # ------------------------------------------------------------------ episode start
    def draw_initial_state(self, rng: np.random.Generator) -> Dict[str, np.ndarray]:
        """A start: the fixed ``task.start_position``/``start_rpy``, else a draw from
        ``task.initial_state``; the load pose only (the robots start at its equilibrium)."""
        task = self.config.task
        if task.start_position is not None:
            return {"load_position": np.array(task.start_position), "load_rpy": np.array(task.start_rpy)}
        dist = task.initial_state
        position = self.target.load_position + rng.uniform(-1.0, 1.0, 3) * np.asarray(dist.position_range)
        ranges = np.array([dist.roll_range, dist.pitch_range, dist.yaw_range])
        rpy = np.asarray(self.config.task.target_rpy) + rng.uniform(-1.0, 1.0, 3) * ranges
        return {"load_position": position, "load_rpy": rpy}

    def draw_episode(self, rng: np.random.Generator) -> EpisodeDraw:
        """The episode's random draws (the plant, sensor biases, ...), without applying them."""
        return self.disturbances.draw_episode(rng)

    def begin_episode(self, draw: EpisodeDraw, physics: CablePhysics) -> None:
        """Apply an episode's draws to the physics and restart every stateful part of the task."""
        self.disturbances.begin_episode(draw, physics)
        if self.config.randomization.enabled:
            self.quantities.use_plant(draw.plant, draw.load_inertia)
        self.sensors.reset(draw)
        self.reference.reset()
        self.reward.reset()

    # ------------------------------------------------------------------ per step
    def before_step(self, commands: List[float], physics: CablePhysics, rng: np.random.Generator,
                    time: float) -> None:
        """Hand the agents' commands to the robots and apply the disturbances, before the physics runs.

        Args:
            commands: 3N floats in [-1, 1], robot-major: each robot's commanded acceleration
                divided by its ``max_acceleration``.
            physics: the simulation (its robot model turns the commands into controls).
            rng: the env's generator (gusts).
            time: the time at the start of the step [s].
        """
        disturbances = self.disturbances
        if disturbances.active:
            commands = disturbances.actuate(commands)
            disturbances.apply(physics, rng, time)
        physics.write_commands(commands)

    def read(self, snapshot: Snapshot) -> Tuple[List[float], float]:
        """The cable tensions [N] and the storage function V [J] of a state."""
        tensions = self.quantities.tensions(snapshot.cable_forces)
        return tensions, self.quantities.storage_of(snapshot, tensions)

    def observe(self, snapshot: Snapshot, rng: np.random.Generator, clip: bool,
                time: float = 0.0) -> Dict[str, np.ndarray]:
        """Each agent's local observation: its own measured blocks, then its commands (float32).

        Args:
            snapshot: the state.
            rng: the env's generator (measurement noise).
            clip: clip into the observation spaces (always done when the sensors are not ideal).
            time: the time of the state [s] (the commands of a moving reference).
        """
        p, v, f = snapshot.robot_positions, snapshot.robot_velocities, snapshot.cable_forces
        commands = self.reference.commands_at(time)
        observations = {}
        fromiter, float32 = np.fromiter, np.float32
        for (agent, j, size), command in zip(self._observation_rows, commands):
            # fromiter rounds each float to float32 as np.array(list, float32) does, in less time
            observations[agent] = fromiter(p[j:j + 3] + v[j:j + 3] + f[j:j + 3] + command, float32, size)
        if self.sensors.active:
            self.sensors.apply(observations, rng)
            clip = True
        if clip:
            for (low, high), obs in zip(self._bounds, observations.values()):
                np.clip(obs, low, high, out=obs)
        return observations

    def evaluate(self, snapshot: Snapshot, tensions: Sequence[float], storage: float,
                 actions: Optional[Sequence[Sequence[float]]], reason: Optional[TerminationReason],
                 time: float, thrusts: Sequence[float]) -> Tuple[Dict[str, dict], Dict[str, float]]:
        """Per-agent infos and rewards of a state.

        Args:
            snapshot: the state after the step.
            tensions: its cable tensions [N]; storage: its V [J].
            actions: the agents' clipped normalised actions (N, 3) of the step, or None at a
                reset (then the reward terms start an episode: zero effort and action rate).
            reason: why the episode terminates, or None.
            time: simulated time [s].
            thrusts: each robot's thrust magnitude [N] (see ``CablePhysics.thrusts``).
        """
        quantities = self.quantities
        load_position, load_axis = snapshot.load_position, snapshot.load_axis
        position_error = _position_error(load_position, quantities.target_position)
        attitude_error = _attitude_error(load_axis, quantities.target_axis)
        reference = self.reference
        to_reference = None if not reference.moving else reference.reference_errors(load_position, load_axis, time)
        reference_position_error, reference_attitude_error = (
            (position_error, attitude_error) if to_reference is None else to_reference)
        shared = {
            "load_position_error": position_error,
            "load_attitude_error": attitude_error,
            "reference_position_error": reference_position_error,
            "reference_attitude_error": reference_attitude_error,
            "load_pitch_yaw_error": quantities.pitch_yaw_error(load_axis),
            "internal_force": quantities.internal_force_of(snapshot.cable_forces),
            "storage": storage,
            "is_success": position_error < self._success_position and attitude_error < self._success_attitude,
            "time": time,
            "termination_reason": None if reason is None else reason.value,
        }
        if actions is None:
            agent_rewards, terms = self.reward(position_error, attitude_error, self._no_actions, tensions, storage)
            self.reward.reset()
        else:
            agent_rewards, terms = self.reward(position_error, attitude_error, actions, tensions, storage)
        # One dict per agent: the shared entries, then its own three in one literal.
        agents = self.agents
        infos = {agent: {**shared, "cable_tension": tension, "thrust": thrust, "reward_terms": agent_terms}
                 for agent, tension, thrust, agent_terms in zip(agents, tensions, thrusts, terms)}
        return infos, dict(zip(agents, agent_rewards))

    def diverged_infos(self, last_infos: Dict[str, dict], time: float) -> Dict[str, dict]:
        """The infos of a step on which MuJoCo diverged: the last finite metrics, zero reward terms,
        no success, ``termination_reason = "non_finite_state"``."""
        return {agent: {**last_infos[agent], "reward_terms": self.reward.zero_terms(), "is_success": False,
                        "time": time, "termination_reason": TerminationReason.NON_FINITE_STATE.value}
                for agent in self.agents}

    def state(self, physics: CablePhysics) -> np.ndarray:
        """The full state (layout :attr:`state_layout`), float32, inside :attr:`state_space` when finite."""
        # concatenate's dtype rounds to float32 as astype does
        state = np.concatenate((physics.state_vector(), self._target_state), dtype=np.float32)
        if not np.isfinite(state).all():  # a float64 beyond float32's range; the env has ended the episode
            state = np.clip(np.nan_to_num(state, nan=0.0), self.state_space.low, self.state_space.high)
        return state
