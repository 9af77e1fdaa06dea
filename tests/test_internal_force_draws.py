"""``randomization.internal_force_range``: each episode's t_L drawn from U(low, high).

An episode with a drawn t_L must be exactly the episode of a scenario configured with that t_L
(its target, its pre-mission commands, V, the baseline's convergence to it); the draw is the
episode's first random number and nothing is drawn when the range is unset; a bad range is a
``ConfigError`` naming the field; a refused reset changes nothing; the batched env steps such a
scenario on its loop backend (a task per copy and episode) and a curriculum cannot move t_L as well.
"""

from __future__ import annotations

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core.config import config_to_dict, config_from_dict
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.learning.curriculum import Curriculum

RANGE = [0.5, 3.0]
START = {"load_position": [0.1, -0.05, 1.03], "load_rpy": [0.0, 0.05, -0.1]}


def _drawing(**overrides):
    return cable_comanip_env.parallel_env(randomization={"internal_force_range": RANGE}, **overrides)


def _zero(env):
    return {agent: np.zeros(3) for agent in env.possible_agents}


def test_an_episode_with_a_drawn_internal_force_is_the_scenario_with_that_internal_force():
    """Same start, same actions: observations, rewards, infos and state() equal (1e-12) those of
    an env built with the drawn t_L, along 150 steps of the baseline."""
    drawing = _drawing()
    for seed in (0, 1, 2):
        observations, infos = drawing.reset(seed=seed, options={"initial_state": START})
        drawn = drawing.config.task.internal_force
        assert RANGE[0] <= drawn <= RANGE[1] and drawn != 1.5
        fixed = cable_comanip_env.parallel_env(internal_force=drawn)
        expected, expected_infos = fixed.reset(seed=seed, options={"initial_state": START})
        np.testing.assert_allclose(drawing.target.robot_positions, fixed.target.robot_positions, rtol=0, atol=1e-12)
        policy, fixed_policy = AdmittancePolicy(drawing), AdmittancePolicy(fixed)
        for _ in range(150):
            for agent in drawing.possible_agents:
                np.testing.assert_allclose(observations[agent], expected[agent], rtol=0, atol=1e-12)
                assert infos[agent]["internal_force"] == pytest.approx(expected_infos[agent]["internal_force"],
                                                                       abs=1e-12)
            np.testing.assert_allclose(drawing.state(), fixed.state(), rtol=0, atol=1e-12)
            observations, rewards, _, _, infos = drawing.step(policy.act(observations))
            expected, expected_rewards, _, _, expected_infos = fixed.step(fixed_policy.act(expected))
            assert rewards == pytest.approx(expected_rewards, abs=1e-12)
        assert drawing.scenario_config.task.internal_force == 1.5  # the scenario is untouched


def test_the_baseline_converges_to_each_episodes_own_internal_force():
    env = _drawing(time_limit=25.0)
    policy = AdmittancePolicy(env)
    drawn = []
    for seed in (3, 4):
        observations, _ = env.reset(seed=seed)
        while env.agents:
            observations, _, _, _, infos = env.step(policy.act(observations))
        drawn.append(env.config.task.internal_force)
        assert infos["slave"]["is_success"]
        assert infos["slave"]["internal_force"] == pytest.approx(drawn[-1], abs=0.02)
    assert abs(drawn[0] - drawn[1]) > 0.05  # two episodes, two tasks


def test_the_draws_are_uniform_in_the_range_seeded_and_the_episodes_first():
    env = _drawing()
    draws = []
    for seed in range(200):
        env.reset(seed=seed)
        draws.append(env.config.task.internal_force)
        assert draws[-1] == np.random.default_rng(seed).uniform(*RANGE)  # the episode's first draw
    draws = np.array(draws)
    assert draws.min() >= RANGE[0] and draws.max() <= RANGE[1]
    # U(0.5, 3): mean 1.75, std 0.72; the mean of 200 draws is within 4 standard errors (0.2)
    assert abs(draws.mean() - 1.75) < 0.2 and 0.6 < draws.std() < 0.85
    env.reset(seed=7)
    again = env.config.task.internal_force
    env.reset()
    assert env.config.task.internal_force != again  # the generator moves on
    env.reset(seed=7)
    assert env.config.task.internal_force == again


def test_an_unset_range_draws_nothing_and_a_point_range_is_that_internal_force():
    plain, unset = cable_comanip_env.parallel_env(), cable_comanip_env.parallel_env(
        randomization={"internal_force_range": None})
    for seed in (0, 5):
        a, _ = plain.reset(seed=seed)
        b, _ = unset.reset(seed=seed)
        for agent in plain.possible_agents:
            np.testing.assert_array_equal(a[agent], b[agent])
    point = cable_comanip_env.parallel_env(randomization={"internal_force_range": [2.0, 2.0]})
    point.reset(seed=0)
    assert point.config.task.internal_force == 2.0


@pytest.mark.parametrize("value, words", [
    ([3.0, 0.5], "low must not exceed high"),
    ([1.0], "two numbers"),
    ("1, 2", "two numbers"),
    ([float("nan"), 1.0], "not finite"),
    ([0.5, float("inf")], "not finite"),
    ([0.5, 1e9], "too large"),
    ([True, 2.0], "internal_force_range[0]"),
])
def test_a_bad_range_is_refused_naming_the_field(value, words):
    with pytest.raises(ConfigError, match="randomization.internal_force_range") as error:
        cable_comanip_env.parallel_env(randomization={"internal_force_range": value})
    assert words in str(error.value)


def test_a_range_whose_end_the_task_refuses_is_refused_when_the_env_is_built():
    # A compression of 50 N on a three-robot plate points a desired cable force downwards.
    with pytest.raises(ConfigError, match=r"randomization.internal_force_range.*t_L = -50 N.*downward"):
        cable_comanip_env.parallel_env(num_robots=3, load={"shape": "plate"},
                                       randomization={"internal_force_range": [-50.0, 1.0]})
    cable_comanip_env.parallel_env(num_robots=3, load={"shape": "plate"},
                                   randomization={"internal_force_range": [0.5, 3.0]}).reset(seed=0)


def test_a_refused_reset_changes_nothing():
    env = _drawing()
    env.reset(seed=0)
    before = (env.config, env.task, env._rng.bit_generator.state)
    with pytest.raises(ValueError):
        env.reset(seed=1, options={"initial_state": {"load_position": [0.0, 0.0, float("nan")], "load_rpy": [0, 0, 0]}})
    assert (env.config, env.task, env._rng.bit_generator.state) == before


def test_the_draw_applies_on_top_of_an_episode_config():
    env = _drawing()
    staged = env.scenario_config.replace(task=env.scenario_config.task.__class__(
        **{**env.scenario_config.task.__dict__, "internal_force": 2.5}))
    env.set_episode_config(staged)
    env.reset(seed=0)
    assert env.config.task.internal_force == np.random.default_rng(0).uniform(*RANGE)  # drawn, not 2.5


def test_the_range_round_trips_through_the_config_and_the_command_line_form():
    env = _drawing()
    tree = config_to_dict(env.scenario_config)
    assert tree["randomization"]["internal_force_range"] == RANGE
    assert config_from_dict(tree) == env.scenario_config
    flat = cable_comanip_env.parallel_env(randomization__internal_force_range=RANGE)
    assert flat.scenario_config == env.scenario_config


def test_the_batched_env_steps_it_on_its_loop_backend_each_copy_drawing_its_own():
    batch = cable_comanip_env.batched_env(3, randomization={"internal_force_range": RANGE})
    assert batch.backend == "loop" and "internal_force_range" in batch.fallback_reason
    batch.reset(seed=10)
    drawn = [copy.config.task.internal_force for copy in batch._envs]
    assert len(set(drawn)) == 3 and all(RANGE[0] <= t <= RANGE[1] for t in drawn)


def test_a_curriculum_cannot_move_the_internal_force_it_draws():
    config = _drawing().scenario_config
    with pytest.raises(ConfigError, match="use one of the two"):
        Curriculum(internal_force=(3.0, 1.5), until=0.5).check_scenario(config)
    Curriculum(start_spread=(0.25, 1.0), until=0.5).check_scenario(config)  # the start spread may
