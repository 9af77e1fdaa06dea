"""The task of many copies: :class:`~cable_comanip_env.task.cable_task.CableTask`'s kernels on a batch.

:class:`BatchedTask` runs the single env's task (the same :mod:`cable_comanip_env.task.kernels`,
on the same constants) on the read-outs of ``N`` copies and hands out what the batched env
returns: per agent (N, obs_dim) float32 observations, (N,) rewards and the numeric infos as (N,)
arrays, in the single env's key order. There is no second formulation of anything here: the
numbers are the single env's to rounding (a test compares every copy with a single env stepped
with the same seed and actions).

It covers the scenarios the batch steps with no per-copy Python (ideal robots, and quadrotors
whose inner loop runs over the copies): :func:`unsupported_features` names what else a scenario
uses (the batched env then steps single envs instead).
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numba import njit

from cable_comanip_env.sim.batched_physics import derived_readouts, diverged_copies
from cable_comanip_env.sim.row_split import RowSplitter
from cable_comanip_env.task import kernels
from cable_comanip_env.task.cable_task import CableTask, StepNumbers
from cable_comanip_env.task.references import ConstantReference
from cable_comanip_env.task.sensors import MeasurementModel
from cable_comanip_env.task.termination import NON_FINITE_CODE

__all__ = ["BATCHED_ROBOT_MODELS", "BatchedTask", "NON_FINITE_CODE", "unsupported_features"]

#: The robot models the batch steps: the ideal robots, and quadrotors (their inner loop over the
#: copies, :mod:`cable_comanip_env.sim.batched_inner_loop`).
BATCHED_ROBOT_MODELS = ("double_integrator", "quadrotor")


def unsupported_features(task: CableTask) -> List[str]:
    """What a scenario uses that one ``mujoco.batch`` call with :class:`BatchedTask` cannot step
    (empty: it covers it)."""
    config = task.config
    found = []
    if config.robot_model.value not in BATCHED_ROBOT_MODELS:
        found.append(f"robot_model={config.robot_model.value!r}")
    if not isinstance(task.reference, ConstantReference):
        found.append("a moving reference (transport)")
    if task.disturbances.active:
        found.append("disturbances (wrench, gusts or actuation lag)")
    if config.randomization.enabled:
        found.append("randomization")
    if config.randomization.draws_internal_force:
        found.append("randomization.internal_force_range (a task per copy and episode)")
    return found


class BatchedTask:
    """Observations, rewards, terminations and infos of ``N`` copies of a task, as arrays.

    Args:
        task: the single env's task of the scenario (its constants are read, never changed).
        num_envs: the copies.

    Raises:
        ValueError: the scenario uses a feature listed by :func:`unsupported_features`.
    """

    def __init__(self, task: CableTask, num_envs: int):
        missing = unsupported_features(task)
        if missing:
            raise ValueError(f"BatchedTask does not vectorise {', '.join(missing)}")
        self.task = task
        self.agents: Tuple[str, ...] = task.agents
        #: The copies' measurement model: each copy's own noise draws, delay buffers and force bias
        #: (the batched env loads a copy's from the template's after each of its resets).
        self.sensors = MeasurementModel(task.config, task.agents, num_envs)
        # Per agent, from the task's own slots: (reward column, tension column, ideal-thrust column,
        # ((info key, column), ...) of its reported terms).
        self._columns = [(reward, tension, thrust, tuple((f"reward_term_{name}", column) for name, column in terms))
                         for _, reward, tension, thrust, terms, _ in task.info_slots]

    def step_physics(self, physics: Any, actions: np.ndarray, previous: np.ndarray, expected_time: np.ndarray,
                     failed: np.ndarray, rngs: Sequence[np.random.Generator],
                     rows_split: RowSplitter) -> Tuple[StepNumbers, np.ndarray, int]:
        """The task's numbers of every copy after a batch step (see ``CableTask.measure``), from the
        state rows of `physics` (a ``BatchedPhysics``), and which copies diverged: the read-outs,
        the task's kernels and the divergence check of each row range in one compiled call
        (:func:`batch_numbers`), so that `rows_split` (a
        :class:`~cable_comanip_env.sim.row_split.RowSplitter`) may run the ranges on different
        threads; the numbers do not depend on the ranges (a test: bit for bit).

        Args:
            physics: has ``empty_readouts()``, ``state_sources`` and ``divergence_sources``.
            actions: (N, R, 3) clipped normalised actions. previous: (N, R, 3) those of the step
                before (NaN rows after a reset). expected_time: (N,) each copy's clock after the
                step [s]. failed: (N,) bool, the copies whose batch step raised.
                rngs: each copy's generator (measurement noise).
            rows_split: its ``splits(rows)`` says whether ``run(work, rows)`` calls ``work(start, stop)``
                over more than one range (disjoint, covering ``0:rows``); one range runs here, unsliced.

        Returns:
            (numbers, diverged, count): the numbers; (N,) bool, the copies whose state diverged
            (``sim.batched_physics.diverged_copies``: their numbers are not to be used); how many.
        """
        task, sensors = self.task, self.sensors
        numbers = task.new_numbers(physics.empty_readouts())
        commands, clip_mode = task.commands(0.0), task.clip_mode(sensors, False)
        copies = actions.shape[0]
        diverged = np.empty(copies, np.bool_)
        states, columns, anchors, stiffness, rest = physics.state_sources
        clock, half_timestep, warning, bad = physics.divergence_sources
        (scalars, params, clearances), (sizes, low, high) = task.kernel_constants
        # batch_numbers' arguments: those indexed by copy, the commands (by copy unless one row), the rest
        per_copy = (states, clock, expected_time, warning, failed, actions, previous, numbers.readouts,
                    numbers.observations, numbers.values, diverged)
        fixed = (columns, anchors, stiffness, rest, half_timestep, bad, scalars, params, clearances, sizes, low,
                 high, clip_mode)
        counts = [0]

        def rows(start: int, stop: int) -> None:
            r = slice(start, stop)
            # mypy checks numba's signature against the arguments and cannot see that `sliced` is
            # as long as per_copy; list.append is atomic (the ranges may finish on two threads).
            sliced = tuple(array[r] for array in per_copy)
            command_rows = commands if commands.shape[0] == 1 else commands[r]
            counts.append(batch_numbers(*sliced, command_rows, *fixed))  # type: ignore[call-arg]

        if rows_split.splits(copies):
            rows_split.run(rows, copies)
        else:  # one range, the whole batch: no slices (a dozen of them cost a few microseconds)
            counts.append(batch_numbers(*per_copy, commands, *fixed))
        return task.finish(numbers, actions, previous, clip_mode, sensors, rngs), diverged, sum(counts)

    def outputs(self, numbers: StepNumbers, time: np.ndarray, thrusts: Optional[np.ndarray] = None
                ) -> Tuple[List[np.ndarray], List[np.ndarray], List[Dict[str, np.ndarray]]]:
        """Per agent, in agent order: (N, obs_dim) float32 observations, (N,) rewards, and numeric
        infos of (N,) arrays with the single env's keys in its order. Arrays shared by the agents
        (the load's errors, V, the time, ...) are one array in every agent's dict. Every array is
        new at each call or a view into `numbers`' buffers, which are new at each step (so nothing
        handed out is written again by a later step); views, not copies, since a copy costs a
        microsecond each and a step hands out some forty. `thrusts`: (N, R) the robots' own
        thrusts [N] (the quadrotor's), or None for the thrust ideal robots need (the kernels' thrust column)."""
        # One C-level pass makes every column view of the values (list() of the transposed rows),
        # and one the agents' observation views: ~0.1 µs a view against ~0.6 µs for values[:, k].
        columns = list(numbers.values.T)
        own_thrusts = None if thrusts is None else list(thrusts.T)
        position_error, attitude_error = columns[0], columns[1]  # kernels.METRICS' order
        common = {"load_position_error": position_error, "load_attitude_error": attitude_error,
                  "reference_position_error": position_error, "reference_attitude_error": attitude_error,
                  "load_pitch_yaw_error": columns[2], "internal_force": columns[3],
                  "storage": columns[4], "is_success": columns[5] != 0.0, "time": time,
                  "termination_code": numbers.codes}
        observations, rewards, infos = [], [], []
        all_observations = numbers.observations
        width = all_observations.shape[2]
        for i, (size, agent_observations, (reward, tension, thrust, terms)) in enumerate(
                zip(self.task.sizes, all_observations.transpose(1, 0, 2), self._columns)):
            observations.append(agent_observations if size == width else agent_observations[:, :size])
            rewards.append(columns[reward])
            info = {**common, "cable_tension": columns[tension],
                    "thrust": columns[thrust] if own_thrusts is None else own_thrusts[i]}
            for key, column in terms:
                info[key] = columns[column]
            infos.append(info)
        return observations, rewards, infos


@njit(cache=True, nogil=True)
def batch_numbers(states, clock, expected_time, warning, failed, actions, previous, readouts, observations, out,
                  diverged, commands, state_columns, anchors_body, stiffness, rest_length, half_timestep,
                  bad_warnings, scalars, params, clearances, sizes, low, high, clip_mode):
    """The batched env's numbers of a step for copies of a batch, in one compiled call (each call
    from Python costs microseconds; at 64 copies three of them were a tenth of the task's time):
    every copy's read-outs row from its state row (``BatchedPhysics``' :func:`derived_readouts`),
    the task's kernels on them (:func:`kernels.evaluate`, writing `observations` and `out`), then
    the divergence check (:func:`diverged_copies` on the clocks, warnings, `failed` and V, into
    `diverged`). The arguments are those functions', grouped: first the arrays indexed by copy (all
    sliced to the same copies), then the commands (1 or C rows), then the constants. Returns how
    many copies diverged."""
    derived_readouts(states, state_columns, anchors_body, stiffness, rest_length, readouts)
    kernels.evaluate(readouts, actions, previous, scalars, params, clearances, commands, sizes, low, high, clip_mode,
                     observations, out)
    return diverged_copies(clock, expected_time, half_timestep, warning, bad_warnings, failed,
                           out[:, kernels.OUT_STORAGE], diverged)
