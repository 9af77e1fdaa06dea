"""The task: what the agents observe, what they are rewarded for, and when an episode fails.

:class:`CableTask` is everything of an env step that is not physics and not API: the reference
(the pre-mission commands), the measurement model, the observations, the task metrics and
infos, the reward, the termination check and the initial-state distribution. The env's step is
``parse actions -> task.before_step -> physics.step -> read-outs -> task.measure``.

Every per-step number comes from the compiled array functions of
:mod:`cable_comanip_env.task.kernels`, on the read-outs of C copies (the single env is one copy,
the batched env its batch); :mod:`cable_comanip_env.core` holds the NumPy statement of the same
maths that the tests compare them with.
"""

from __future__ import annotations

from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.frames import quaternion_from_rpy
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.readouts import readout_offsets
from cable_comanip_env.task import kernels
from cable_comanip_env.task.disturbances import Disturbances, EpisodeDraw
from cable_comanip_env.task.observations import (
    COMMAND_BLOCKS,
    observation_layout,
    observation_space,
    state_layout,
    state_space,
)
from cable_comanip_env.task.references import make_reference
from cable_comanip_env.task.rewards import REWARD_TERMS, TERM_NAMES, cable_bands
from cable_comanip_env.task.sensors import MeasurementModel
from cable_comanip_env.task.task_arrays import TaskArrays
from cable_comanip_env.task.termination import CHECK_CODES, TERMINATION_REASONS, TerminationReason


class StepNumbers(NamedTuple):
    """What the task computed of a step of C copies (see :func:`cable_comanip_env.task.kernels.evaluate`).

    Attributes:
        observations: (C, R, D) float32; agent i's observation is ``observations[:, i, :size_i]``.
        rewards: (C, R) float64. terms: (C, R, 6) unweighted reward terms (``rewards.TERM_NAMES``).
        metrics: (C, 6) in the order of ``kernels.METRICS``. tensions: (C, R) [N].
        codes: (C,) int64 termination codes (indices of ``TERMINATION_REASONS``; 0: none).
        storage: (C,) V [J] (a view of ``metrics``).
    """

    observations: np.ndarray
    rewards: np.ndarray
    terms: np.ndarray
    metrics: np.ndarray
    tensions: np.ndarray
    codes: np.ndarray

    @property
    def storage(self) -> np.ndarray:
        return self.metrics[:, 4]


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
        self.sensors = MeasurementModel(config, self.agents)
        self.disturbances = Disturbances(config)
        first = self.observation_spaces[self.agents[0]]
        #: The reward weights and each cable's tension band [N].
        self.weights = config.reward
        self.bands = cable_bands(config, self.weights)
        #: The task's constants as the kernels read them.
        self.arrays = TaskArrays(config, self.target, first.low[:3].tolist(), first.high[:3].tolist(),
                                 self.observation_spaces, self.weights, self.bands)
        #: The names of the reward terms reported in the infos, in the order of ``rewards.TERMS``:
        #: those of ``REWARD_TERMS`` always, the others when their weight is nonzero.
        self.reported_terms: Tuple[str, ...] = tuple(
            name for name, weight in zip(TERM_NAMES, self.arrays.scalars[0, kernels.S_WEIGHTS:].tolist())
            if name in REWARD_TERMS or weight != 0.0)
        self._reported_columns = [TERM_NAMES.index(name) for name in self.reported_terms]
        self.sizes: List[int] = self.arrays.sizes.tolist()
        self._target_state = np.concatenate([
            self.target.load_position, quaternion_from_rpy(task.target_rpy), [self.target.internal_force]])
        self._commands = self._command_array(self.reference.commands_at(0.0))
        robots = len(self.agents)
        self._no_actions = np.zeros((1, robots, 3))
        self._no_previous = np.full((1, robots, 3), np.nan)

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
            self.arrays.use_plant(draw.plant, draw.load_inertia)
        self.sensors.reset(draw)
        self.reference.reset()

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

    def commands(self, time: float) -> np.ndarray:
        """Each robot's pre-mission command blocks at `time` [s], (1, R, 9) (zero-padded)."""
        if not self.reference.moving:
            return self._commands
        return self._command_array(self.reference.commands_at(time))

    def _command_array(self, commands: Sequence[Sequence[float]]) -> np.ndarray:
        array = np.zeros((1, len(self.agents), kernels.COMMAND_SIZE))
        for i, command in enumerate(commands):
            array[0, i, :len(command)] = command
        return array

    def measure(self, readouts: np.ndarray, actions: Optional[np.ndarray], previous: Optional[np.ndarray],
                commands: np.ndarray, rngs: Sequence[np.random.Generator], reset: bool = False,
                sensors: Optional[MeasurementModel] = None, arrays: Optional[tuple] = None) -> StepNumbers:
        """Observations, rewards, reward terms, metrics and termination codes of C copies.

        Args:
            readouts: (C, K) physics read-outs (``kernels.readout_offsets``).
            actions: (C, R, 3) clipped normalised actions of the step, or None at a reset (zero
                effort and action rate).
            previous: (C, R, 3) the actions of the step before (NaN rows: none), or None.
            commands: (1 or C, R, 9) the pre-mission command blocks (:meth:`commands`).
            rngs: each copy's generator (measurement noise).
            reset: the observations start an episode (clipped into their spaces, since an exact
                start may lie beyond the limits).
            sensors: the measurement model of the copies (default: the single env's).
            arrays: ``(scalars, params)`` of one task per copy (randomised plants), or None for
                :attr:`arrays`.
        """
        copies = readouts.shape[0]
        sensors = self.sensors if sensors is None else sensors
        if actions is None:
            actions = np.zeros((copies, len(self.agents), 3)) if copies > 1 else self._no_actions
        if previous is None:
            previous = np.full(actions.shape, np.nan) if copies > 1 else self._no_previous
        clip_mode = kernels.CLIP_NONE if sensors.active else kernels.CLIP_ALL if reset else kernels.CLIP_VIOLATED
        scalars, params = (self.arrays.scalars, self.arrays.params) if arrays is None else arrays
        a = self.arrays
        observations, rewards, terms, metrics, tensions, checks = kernels.evaluate(
            readouts, actions, previous, scalars, params, a.clearances, commands, a.sizes, a.low, a.high, clip_mode)
        if sensors.active:
            sensors.apply(observations[:, :, :kernels.MEASURED_SIZE], rngs)
            np.clip(observations, a.low, a.high, out=observations)
        return StepNumbers(observations, rewards, terms, metrics, tensions, CHECK_CODES[checks])

    def observations_of(self, numbers: StepNumbers, copy: int = 0) -> Dict[str, np.ndarray]:
        """One copy's observations by agent: new float32 arrays."""
        rows = numbers.observations[copy]
        return {agent: rows[i, :size].copy() for i, (agent, size) in enumerate(zip(self.agents, self.sizes))}

    def infos_of(self, numbers: StepNumbers, time: float, thrusts: Sequence[float],
                 readouts: Optional[np.ndarray] = None) -> Tuple[Dict[str, dict], Dict[str, float]]:
        """The single env's readable infos and rewards of copy 0 (see the env card's Info).

        Args:
            numbers: :meth:`measure`'s result. time: the time of the state [s].
            thrusts: each robot's thrust [N]. readouts: the read-outs (a moving reference's errors).
        """
        position_error, attitude_error, pitch_yaw, internal, storage, success = numbers.metrics[0].tolist()
        code = int(numbers.codes[0])
        reference_position_error, reference_attitude_error = position_error, attitude_error
        if self.reference.moving and readouts is not None:
            o = readout_offsets(len(self.agents))
            row = readouts[0]
            reference_position_error, reference_attitude_error = self.reference.reference_errors(
                row[o[2]:o[2] + 3].tolist(), row[o[7]:o[7] + 3].tolist(), time)
        shared = {
            "load_position_error": position_error,
            "load_attitude_error": attitude_error,
            "reference_position_error": reference_position_error,
            "reference_attitude_error": reference_attitude_error,
            "load_pitch_yaw_error": pitch_yaw,
            "internal_force": internal,
            "storage": storage,
            "is_success": success != 0.0,
            "time": time,
            "termination_reason": None if code == 0 else TERMINATION_REASONS[code],
        }
        names, columns = self.reported_terms, self._reported_columns
        terms = numbers.terms[0][:, columns].tolist()
        infos = {agent: {**shared, "cable_tension": tension, "thrust": thrust,
                         "reward_terms": dict(zip(names, agent_terms))}
                 for agent, tension, thrust, agent_terms in zip(self.agents, numbers.tensions[0].tolist(), thrusts,
                                                                 terms)}
        return infos, dict(zip(self.agents, numbers.rewards[0].tolist()))

    def zero_terms(self) -> Dict[str, float]:
        """Every reported term at 0.0 (the terms of a step that pays no reward, e.g. a diverged one)."""
        return dict.fromkeys(self.reported_terms, 0.0)

    def diverged_infos(self, last_infos: Dict[str, dict], time: float) -> Dict[str, dict]:
        """The infos of a step on which MuJoCo diverged: the last finite metrics, zero reward terms,
        no success, ``termination_reason = "non_finite_state"``."""
        return {agent: {**last_infos[agent], "reward_terms": self.zero_terms(), "is_success": False,
                        "time": time, "termination_reason": TerminationReason.NON_FINITE_STATE.value}
                for agent in self.agents}

    def state(self, physics: CablePhysics) -> np.ndarray:
        """The full state (layout :attr:`state_layout`), float32, inside :attr:`state_space` when finite."""
        # concatenate's dtype rounds to float32 as astype does
        state = np.concatenate((physics.state_vector(), self._target_state), dtype=np.float32)
        if not np.isfinite(state).all():  # a float64 beyond float32's range; the env has ended the episode
            state = np.clip(np.nan_to_num(state, nan=0.0), self.state_space.low, self.state_space.high)
        return state
