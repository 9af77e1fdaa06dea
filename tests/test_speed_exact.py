"""The speed work's unrolled and fast forms give what the general forms give, bit for bit."""

import copy
import math

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core import frames
from cable_comanip_env.task.termination import TerminationReason


def _random_states(env, count, seed):
    """Snapshots of random (not necessarily physical) states, through the env's own physics."""
    rng = np.random.default_rng(seed)
    physics = env.physics
    for _ in range(count):
        load = env.target.load_position + rng.uniform(-0.5, 0.5, 3)
        rpy = rng.uniform(-0.6, 0.6, 3)
        robots = env.target.robot_positions + rng.uniform(-0.4, 0.4, (2, 3))
        physics.set_state(robots, load, frames.quaternion_from_rpy(rpy), robot_velocities=rng.normal(size=(2, 3)),
                          load_velocity=rng.normal(size=3), load_angular_velocity=rng.normal(size=3))
        yield physics.snapshot()


@pytest.mark.parametrize("overrides", [{}, {"internal_force": -1.0, "gains__slave__damping": 2.5}])
def test_unrolled_storage_equals_the_loop(overrides):
    env = cable_comanip_env.parallel_env(**overrides)
    quantities = env.task.quantities
    looped = copy.copy(quantities)
    looped.robots = -1  # not the two-robot case: the general loops over the flat lists
    for snapshot in _random_states(env, 200, seed=4):
        tensions = quantities.tensions(snapshot.cable_forces)
        assert quantities.storage_of(snapshot, tensions) == looped.storage_of(snapshot, tensions)


def test_inlined_pitch_yaw_error_equals_the_core_functions():
    env = cable_comanip_env.parallel_env(target_rpy=[0.0, 0.2, -0.4])
    quantities = env.task.quantities
    for snapshot in _random_states(env, 200, seed=5):
        axis = snapshot.load_axis
        pitch, yaw = frames.pitch_yaw_of_axis(axis)
        expected = (abs(frames.wrap_angle(pitch - quantities.target_pitch))
                    + abs(frames.wrap_angle(yaw - quantities.target_yaw)))
        assert quantities.pitch_yaw_error(axis) == expected


def test_workspace_checks_refuse_nan_like_the_comparisons_they_replace():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    snapshot = env.physics.snapshot()
    check = env.task.check_termination
    tensions = env.task.quantities.tensions(snapshot.cable_forces)
    assert check(snapshot, tensions) is None
    load = list(snapshot.load_position)
    load[1] = math.nan
    assert check(snapshot._replace(load_position=load), tensions) is TerminationReason.LOAD_LEFT_WORKSPACE
    robots = list(snapshot.robot_positions)
    robots[5] = math.nan
    assert check(snapshot._replace(robot_positions=robots), tensions) is TerminationReason.ROBOT_LEFT_WORKSPACE
    robots = list(snapshot.robot_positions)
    robots[3] = check.robot_high[0]  # on the bound is outside (strict inequalities)
    assert check(snapshot._replace(robot_positions=robots), tensions) is TerminationReason.ROBOT_LEFT_WORKSPACE


def test_observations_are_the_float32_rounding_of_the_readouts():
    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=3)
    snapshot = env.physics.snapshot()
    commands = env.task.reference.commands_at(0.0)
    for i, agent in enumerate(env.possible_agents):
        j = 3 * i
        expected = np.array(snapshot.robot_positions[j:j + 3] + snapshot.robot_velocities[j:j + 3]
                            + snapshot.cable_forces[j:j + 3] + commands[i], dtype=np.float32)
        np.testing.assert_array_equal(observations[agent], expected)
        assert observations[agent].dtype == np.float32 and observations[agent].flags.writeable
