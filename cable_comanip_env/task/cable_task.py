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

import math
from typing import Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core.frames import quaternion_from_rpy
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardMode
from cable_comanip_env.core.validation import quote
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.readouts import readout_columns, readout_offsets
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
        values: (C, W) float64 rows of ``kernels.evaluate``'s output (the properties below are views).
        readouts: (C, K) the physics read-outs they were computed from.
        check_codes: the termination code of each check index (``CableTask.termination_reasons``).
    """

    observations: np.ndarray
    values: np.ndarray
    readouts: np.ndarray
    check_codes: np.ndarray = CHECK_CODES

    @property
    def codes(self) -> np.ndarray:
        """(C,) int64 termination codes (indices of the task's ``termination_reasons``; 0: none)."""
        return self.check_codes[self.values[:, kernels.OUT_CHECK].astype(np.int64)]

    @property
    def storage(self) -> np.ndarray:
        """(C,) V [J]."""
        return self.values[:, kernels.OUT_STORAGE]

    def _robots(self) -> np.ndarray:
        copies = self.values.shape[0]
        robots = self.observations.shape[1]
        end = kernels.OUT_ROBOTS + kernels.ROBOT_BLOCK * robots
        return self.values[:, kernels.OUT_ROBOTS:end].reshape(copies, robots, kernels.ROBOT_BLOCK)

    @property
    def tensions(self) -> np.ndarray:
        """(C, R) cable tensions [N]."""
        return self._robots()[:, :, kernels.ROBOT_TENSION]

    @property
    def terms(self) -> np.ndarray:
        """(C, R, NUM_TERMS) unweighted reward terms (``rewards.TERM_NAMES``)."""
        return self._robots()[:, :, kernels.ROBOT_TERMS:]


class StepInputs(NamedTuple):
    """What a task's extra reward term or termination check sees of a step of C copies.

    Attributes:
        readouts: (C, K) the physics read-outs (``field`` names their columns).
        actions: (C, R, 3) clipped normalised actions (zeros at a reset).
        previous: (C, R, 3) those of the step before (NaN rows: an episode's first step).
        tensions: (C, R) cable tensions [N].
        task: the task (its config, target, arrays).
    """

    readouts: np.ndarray
    actions: np.ndarray
    previous: np.ndarray
    tensions: np.ndarray
    task: "CableTask"

    def field(self, name: str) -> np.ndarray:
        """A read-out field of every copy: (C, R, 3) for the robots' fields, (C, 3) or (C, 4) for
        the load's (``sim.readouts.READOUT_FIELDS``)."""
        columns = readout_columns(len(self.task.agents))[name]
        values = self.readouts[:, columns]
        return values.reshape(len(values), -1, 3) if name in _ROBOT_FIELDS else values


#: The read-out fields with one 3-vector per robot.
_ROBOT_FIELDS = ("robot_positions", "robot_velocities", "cable_forces", "anchors")
#: An extra reward term: ``StepInputs -> (C, R)`` unweighted values, one per agent (its robot's).
TermFunction = Callable[[StepInputs], np.ndarray]
#: An extra termination check: ``StepInputs -> (C,)`` bool, True where the episode fails.
TerminationCheck = Callable[[StepInputs], np.ndarray]


class CableTask:
    """The regulation task of a scenario (see the env card of ``CableComanipEnv``).

    Args:
        config: the scenario.

    **Extending a task.** A subclass declares its own reward terms and termination reasons, and
    the env takes it as ``parallel_env(..., task_class=MyTask)`` (the batched env too):

    * :attr:`extra_terms`: name -> ``(function, weight)``; ``function(StepInputs)`` gives each
      agent's unweighted term (C, R) (with a team reward every agent gets their mean), the reward
      adds ``-weight * term``, and the term is in ``infos[agent]["reward_terms"]``;
    * :attr:`extra_terminations`: name -> ``check(StepInputs)``, (C,) bool, tested in order after
      the built-in checks; ``infos[agent]["termination_reason"]`` is the name, its numeric code
      its index in :attr:`termination_reasons`.

    Raises:
        SingularEquilibriumError: the target's internal force makes a desired cable force zero.
        ValueError: an extra term or reason with a bad name or weight.
    """

    #: Extra reward terms of this task: name -> (function, weight) (see the class docstring).
    extra_terms: Mapping[str, Tuple[TermFunction, float]] = {}
    #: Extra termination reasons of this task: name -> check (see the class docstring).
    extra_terminations: Mapping[str, TerminationCheck] = {}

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
        self._extras = self._check_extras()
        robots = len(self.agents)
        base = kernels.output_width(robots)
        # after the kernels' columns: each extra term's column of each robot
        self._extra_columns = [np.array([base + robots * k + i for i in range(robots)])
                               for k in range(len(self.extra_terms))]
        self._width = base + robots * len(self.extra_terms)
        #: The termination reasons of this task by numeric code: ``TERMINATION_REASONS``, then the
        #: names of :attr:`extra_terminations`.
        self.termination_reasons: Tuple[str, ...] = TERMINATION_REASONS + tuple(self.extra_terminations)
        self.reported_terms += tuple(self.extra_terms)
        extra_codes = [len(TERMINATION_REASONS) + k for k in range(len(self.extra_terminations))]
        # kernels.evaluate's check index (0, then CHECK_ORDER, then the extra checks) -> code
        self._check_codes: List[int] = CHECK_CODES.tolist() + extra_codes
        self._check_code_array = np.array(self._check_codes, dtype=np.int64)
        self._observation_slots = [(agent, i, size)
                                   for i, (agent, size) in enumerate(zip(self.agents, self.arrays.sizes.tolist()))]
        #: Per agent, where its numbers sit in a row of kernels.evaluate's output: (agent, reward,
        #: tension, ideal thrust, ((term name, column), ...), robot index); the single env's infos
        #: and the batched task's outputs read them from here.
        self.info_slots: List[Tuple[str, int, int, int, Tuple[Tuple[str, int], ...], int]] = []
        for i, agent in enumerate(self.agents):
            b = kernels.OUT_ROBOTS + kernels.ROBOT_BLOCK * i
            slots = tuple((name, self.term_column(name, i)) for name in self.reported_terms)
            self.info_slots.append((agent, b + kernels.ROBOT_REWARD, b + kernels.ROBOT_TENSION,
                                    b + kernels.ROBOT_THRUST, slots, i))
        self.sizes: List[int] = self.arrays.sizes.tolist()
        self._observations_shape = (1, len(self.agents), self.arrays.low.shape[1])
        self._unpadded = all(size == self._observations_shape[2] for _, _, size in self._observation_slots)
        self._values = np.empty((1, self._width))
        self._readouts = np.empty((1, readout_offsets(len(self.agents))[-1]))
        a = self.arrays  # the kernels' arguments that are the same at every step
        self._constants = (a.scalars, a.params, a.clearances)
        self._bounds = (a.sizes, a.low, a.high)
        self._target_state = np.concatenate([
            self.target.load_position, quaternion_from_rpy(task.target_rpy), [self.target.internal_force]])
        self._commands = self._command_array(self.reference.commands_at(0.0))
        robots = len(self.agents)
        self._no_actions = np.zeros((1, robots, 3))
        self._no_previous = np.full((1, robots, 3), np.nan)
        #: :func:`kernels.step_data` compiled for this task's argument types (bound at the first call).
        self._step_data: Optional[Callable[..., None]] = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_step_data"] = None  # machine code does not pickle; the next call binds it again
        return state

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
                sensors: Optional[MeasurementModel] = None) -> StepNumbers:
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
        """
        copies = readouts.shape[0]
        sensors = self.sensors if sensors is None else sensors
        if actions is None:
            actions = np.zeros((copies, len(self.agents), 3)) if copies > 1 else self._no_actions
        if previous is None:
            previous = np.full(actions.shape, np.nan) if copies > 1 else self._no_previous
        clip_mode = self.clip_mode(sensors, reset)
        numbers = self.new_numbers(readouts)
        self.evaluate_rows(numbers, actions, previous, commands, clip_mode, 0, copies)
        return self.finish(numbers, actions, previous, clip_mode, sensors, rngs)

    @staticmethod
    def clip_mode(sensors: MeasurementModel, reset: bool) -> int:
        """How the kernels clip the observations into their spaces: not at all before measurement
        noise (:meth:`finish` clips after it), every entry at a reset, else the violated ones."""
        return kernels.CLIP_NONE if sensors.active else kernels.CLIP_ALL if reset else kernels.CLIP_VIOLATED

    @property
    def has_extras(self) -> bool:
        """Whether the task has extra reward terms or termination reasons (NumPy code after the kernels)."""
        return self._extras

    @property
    def kernel_constants(self) -> Tuple[Tuple[np.ndarray, ...], Tuple[np.ndarray, ...]]:
        """The task's constants as :func:`kernels.evaluate` takes them: ((scalars, params,
        clearances), (sizes, low, high)), the live arrays of :attr:`arrays` (a randomised plant
        rewrites them in place at each episode's start)."""
        return self._constants, self._bounds

    def new_numbers(self, readouts: np.ndarray) -> StepNumbers:
        """New, unfilled :class:`StepNumbers` buffers for the copies of `readouts` (C, K)."""
        copies = readouts.shape[0]
        return StepNumbers(np.empty((copies,) + self._observations_shape[1:], np.float32),
                           np.empty((copies, self._width)), readouts, self._check_code_array)

    def evaluate_rows(self, numbers: StepNumbers, actions: np.ndarray, previous: np.ndarray, commands: np.ndarray,
                      clip_mode: int, start: int, stop: int) -> None:
        """The kernels (:func:`kernels.evaluate`) on copies ``start:stop`` of `numbers`' read-outs,
        into the same rows of its buffers. One compiled call that releases the GIL: disjoint row
        ranges may run on different threads. `commands`: (1 or C, R, 9)."""
        rows = slice(start, stop)
        if commands.shape[0] != 1:
            commands = commands[rows]
        kernels.evaluate(numbers.readouts[rows], actions[rows], previous[rows], *self._constants, commands,
                         *self._bounds, clip_mode, numbers.observations[rows], numbers.values[rows])

    def measure_physics(self, physics: CablePhysics, actions: Optional[np.ndarray], previous: Optional[np.ndarray],
                        commands: np.ndarray, rng: np.random.Generator, reset: bool = False) -> StepNumbers:
        """:meth:`measure` of the single env: its one copy, read from its ``MjData`` in the same call.

        The result's ``values`` and ``readouts`` are this task's buffers, valid until the next call
        (the env turns them into Python floats at once); the observations are new arrays."""
        return self._measure_data(physics, 0, actions, previous, commands, rng, reset)

    def advance(self, physics: CablePhysics, nstep: int, actions: np.ndarray, previous: Optional[np.ndarray],
                commands: np.ndarray, rng: np.random.Generator) -> StepNumbers:
        """Run the physics `nstep` substeps (the robots' commands written), then
        :meth:`measure_physics`: one compiled call (:func:`kernels.step_data`) unless the robot model
        runs an inner loop at every substep (:meth:`CablePhysics.step` runs it, then the task)."""
        if physics.robot_model.has_inner_loop:
            physics.step(None, nstep)
            nstep = 0
        return self._measure_data(physics, nstep, actions, previous, commands, rng, False)

    def _measure_data(self, physics: CablePhysics, nstep: int, actions: Optional[np.ndarray],
                      previous: Optional[np.ndarray], commands: np.ndarray, rng: np.random.Generator,
                      reset: bool) -> StepNumbers:
        """The one compiled call of :meth:`measure_physics` (``nstep == 0``) and :meth:`advance`."""
        sensors = self.sensors
        clip_mode = self.clip_mode(sensors, reset)
        observations = np.empty(self._observations_shape, np.float32)
        values, readouts = self._values, self._readouts
        actions = self._no_actions if actions is None else actions
        previous = self._no_previous if previous is None else previous
        arguments = (*physics.addresses, nstep, *physics.readout_sources, actions, previous, *self._constants,
                     commands, *self._bounds, clip_mode, readouts, observations, values)
        step_data = self._step_data
        if step_data is None:  # every call passes the same types: the env's own arrays and ints
            step_data = self._step_data = kernels.compiled_for(kernels.step_data, arguments)
        step_data(*arguments)
        return self.finish(StepNumbers(observations, values, readouts, self._check_code_array), actions, previous,
                           clip_mode, sensors, (rng,))

    def finish(self, numbers: StepNumbers, actions: np.ndarray, previous: np.ndarray, clip_mode: int,
               sensors: MeasurementModel, rngs: Sequence[np.random.Generator]) -> StepNumbers:
        """What follows the kernels in both :meth:`measure` and :meth:`measure_physics`: the task's
        extra terms and reasons, then the sensor models (and the clipping after their noise)."""
        if self._extras:
            self._apply_extras(numbers, actions, previous, clip_mode)
        if sensors.active:
            observations = numbers.observations
            sensors.apply(observations[:, :, :kernels.MEASURED_SIZE], rngs)
            np.clip(observations, self.arrays.low, self.arrays.high, out=observations)
        return numbers

    # ------------------------------------------------------------------ extensions
    def _check_extras(self) -> bool:
        """Validate :attr:`extra_terms` and :attr:`extra_terminations`; whether there are any."""
        for name, entry in self.extra_terms.items():
            if not isinstance(name, str) or not name.isidentifier() or name in TERM_NAMES:
                raise ValueError(f"extra reward term {quote(name)}: a new identifier is needed (the built-in terms "
                                 f"are {list(TERM_NAMES)})")
            if not (isinstance(entry, tuple) and len(entry) == 2 and callable(entry[0])):
                raise ValueError(f"extra reward term {name!r} must be (function, weight), got {quote(entry)}")
            weight = entry[1]
            if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not math.isfinite(weight):
                raise ValueError(f"extra reward term {name!r}: weight {quote(weight)} must be a finite number")
        for name, check in self.extra_terminations.items():
            if not isinstance(name, str) or not name.isidentifier() or name in TERMINATION_REASONS:
                raise ValueError(f"extra termination reason {quote(name)}: a new identifier is needed (the "
                                 f"built-in reasons are {list(TERMINATION_REASONS)})")
            if not callable(check):
                raise ValueError(f"extra termination reason {name!r}: the check must be callable, got {quote(check)}")
        return bool(self.extra_terms or self.extra_terminations)

    def _apply_extras(self, numbers: StepNumbers, actions: np.ndarray, previous: np.ndarray, clip_mode: int) -> None:
        """Add the extra terms to the rewards and the infos' columns, and the extra termination
        checks where no built-in limit is violated (their last observation clipped as the kernels
        clip theirs)."""
        values = numbers.values
        inputs = StepInputs(numbers.readouts, actions, previous, numbers.tensions.copy(), self)
        rewards = numbers._robots()[:, :, kernels.ROBOT_REWARD]
        copies, robots = rewards.shape
        team = self.weights.mode is RewardMode.TEAM
        for k, (name, (function, weight)) in enumerate(self.extra_terms.items()):
            term = np.asarray(function(inputs), dtype=np.float64)
            if term.shape != (copies, robots):
                raise ValueError(f"extra reward term {name!r} returned shape {term.shape}; expected {(copies, robots)}")
            if team:
                term = np.repeat(term.mean(axis=1, keepdims=True), robots, axis=1)
            values[:, self._extra_columns[k]] = term
            rewards -= float(weight) * term
        first = len(kernels.CHECK_ORDER) + 1
        for k, (name, check) in enumerate(self.extra_terminations.items()):
            failed = np.asarray(check(inputs), dtype=bool).reshape(copies) & (values[:, kernels.OUT_CHECK] == 0)
            values[failed, kernels.OUT_CHECK] = first + k
            if clip_mode == kernels.CLIP_VIOLATED and failed.any():
                a = self.arrays
                numbers.observations[failed] = np.clip(numbers.observations[failed], a.low, a.high)

    def term_column(self, name: str, robot: int) -> int:
        """Where agent `robot`'s unweighted term `name` sits in a row of :class:`StepNumbers`'s values."""
        if name in TERM_NAMES:
            return kernels.OUT_ROBOTS + kernels.ROBOT_BLOCK * robot + kernels.ROBOT_TERMS + TERM_NAMES.index(name)
        return int(self._extra_columns[list(self.extra_terms).index(name)][robot])

    def observations_of(self, numbers: StepNumbers, copy: int = 0) -> Dict[str, np.ndarray]:
        """One copy's observations by agent: float32 arrays of their own (disjoint parts of this
        step's new observation buffer; nothing the env keeps or writes again)."""
        observations = numbers.observations
        if self._unpadded:  # every agent's observation fills its row: a plain index is the cheapest view
            return {agent: observations[copy, i] for agent, i, _ in self._observation_slots}
        rows = observations[copy]
        return {agent: rows[i, :size] for agent, i, size in self._observation_slots}

    def infos_of(self, numbers: StepNumbers, time: float, thrusts: Optional[Sequence[float]] = None,
                 row: Optional[List[float]] = None) -> Tuple[Dict[str, dict], Dict[str, float]]:
        """The single env's readable infos and rewards of copy 0 (see the env card's Info).

        Args:
            numbers: :meth:`measure`'s result. time: the time of the state [s].
            thrusts: each robot's thrust [N] (default: the ideal robots', the kernels' thrust column).
            row: ``numbers.values[0].tolist()``, if the caller has it.
        """
        if row is None:
            row = numbers.values[0].tolist()
        position_error, attitude_error, pitch_yaw, internal, storage, success = row[:kernels.NUM_METRICS]
        code = self._check_codes[int(row[kernels.OUT_CHECK])]
        reference_position_error, reference_attitude_error = position_error, attitude_error
        if self.reference.moving:
            o = readout_offsets(len(self.agents))
            state = numbers.readouts[0]
            errors = self.reference.reference_errors(state[o[2]:o[2] + 3].tolist(), state[o[7]:o[7] + 3].tolist(),
                                                     time)
            if errors is not None:
                reference_position_error, reference_attitude_error = errors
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
            "termination_reason": None if code == 0 else self.termination_reasons[code],
        }
        infos, rewards = {}, {}
        for agent, reward, tension, ideal_thrust, slots, i in self.info_slots:
            infos[agent] = {**shared, "cable_tension": row[tension],
                            "thrust": row[ideal_thrust] if thrusts is None else thrusts[i],
                            "reward_terms": {name: row[j] for name, j in slots}}
            rewards[agent] = row[reward]
        return infos, rewards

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
