"""The seams, used from outside the package: a task class with its own reward term, termination
reason and start distribution, taken by the parallel env, its numeric infos and the batched env."""

from __future__ import annotations

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.task.cable_task import CableTask, StepInputs
from cable_comanip_env.task.termination import TERMINATION_REASONS

LOW = 0.25  # m: the load's height below which the task below fails


def height_above_target(step: StepInputs) -> np.ndarray:
    """|z_Ri - z̄_Ri| of each robot [m]: one value per agent."""
    target = step.task.target.robot_positions[:, 2]
    return np.abs(step.field("robot_positions")[:, :, 2] - target)


def load_too_low(step: StepInputs) -> np.ndarray:
    return step.field("load_position")[:, 2] < LOW


class HoverTask(CableTask):
    """The regulation task plus a height term (weight 2), a failure when the load sinks too low,
    and every episode started 5 cm above the target, pitched by 0.1 rad (not at the target's
    attitude, where acos(1 - ε) would amplify the last bits of the beam axis)."""

    extra_terms = {"robot_height_error": (height_above_target, 2.0)}
    extra_terminations = {"load_too_low": load_too_low}

    def draw_initial_state(self, rng):
        return {"load_position": self.target.load_position + [0.0, 0.0, 0.05],
                "load_rpy": np.array(self.config.task.target_rpy) + [0.0, 0.1, 0.0]}


def test_a_reward_term_of_a_task_class_is_in_the_reward_and_the_infos():
    plain = cable_comanip_env.parallel_env(reward={"mode": "individual"})
    hover = cable_comanip_env.parallel_env(task_class=HoverTask, reward={"mode": "individual"})
    plain.reset(options={"initial_state": {"load_position": hover.target.load_position + [0.0, 0.0, 0.05],
                                           "load_rpy": np.add(hover.config.task.target_rpy, [0.0, 0.1, 0.0])}})
    _, infos = hover.reset(seed=3)
    assert infos["master"]["load_position_error"] == pytest.approx(0.05)  # the task's own start
    assert infos["master"]["load_attitude_error"] == pytest.approx(0.1)
    actions = {"master": np.array([0.2, 0.0, 0.1], np.float32), "slave": np.array([0.0, -0.1, 0.3], np.float32)}
    _, plain_rewards, _, _, plain_infos = plain.step(actions)
    _, rewards, _, _, infos = hover.step(actions)
    target_z = hover.target.robot_positions[:, 2]
    for i, agent in enumerate(("master", "slave")):
        term = infos[agent]["reward_terms"]["robot_height_error"]
        assert term == pytest.approx(abs(hover.physics.robot_positions()[i, 2] - target_z[i]), abs=1e-12)
        assert term > 0
        assert rewards[agent] == pytest.approx(plain_rewards[agent] - 2.0 * term, abs=1e-12)
        assert list(infos[agent]["reward_terms"]) == list(plain_infos[agent]["reward_terms"]) + ["robot_height_error"]


def test_a_termination_reason_of_a_task_class_ends_the_episode_with_its_name_and_code():
    env = cable_comanip_env.parallel_env(task_class=HoverTask)
    numeric = cable_comanip_env.parallel_env(task_class=HoverTask, info_format="numeric")
    for e in (env, numeric):
        e.reset(seed=0)
    down = {"master": np.array([0.0, 0.0, -1.0], np.float32), "slave": np.array([0.0, 0.0, -1.0], np.float32)}
    for step in range(200):
        _, _, terminations, _, infos = env.step(down)
        _, _, _, _, numeric_infos = numeric.step(down)
        if terminations["master"]:
            break
    assert terminations["master"] and infos["slave"]["termination_reason"] == "load_too_low"
    assert env.physics.load_position()[2] < LOW
    assert env.task.termination_reasons == TERMINATION_REASONS + ("load_too_low",)
    assert numeric_infos["master"]["termination_code"] == len(TERMINATION_REASONS)
    for agent, obs in env._observations.items():  # the last observation lies in its space
        assert env.observation_space(agent).contains(obs)


def test_the_batched_env_takes_the_task_class():
    batch = cable_comanip_env.batched_env(3, task_class=HoverTask)
    assert batch.backend == "mujoco.batch"
    single = cable_comanip_env.parallel_env(task_class=HoverTask, info_format="numeric")
    observations, _ = batch.reset(seed=5)
    single_observations, _ = single.reset(seed=6)  # copy 1 is seeded 5 + 1
    np.testing.assert_array_equal(observations["slave"][1], single_observations["slave"])
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = {a: rng.uniform(-0.3, 0.3, (3, 3)).astype(np.float32) for a in batch.possible_agents}
        _, rewards, _, _, infos = batch.step(actions)
        _, single_rewards, _, _, single_infos = single.step({a: u[1] for a, u in actions.items()})
        for agent in batch.possible_agents:
            assert rewards[agent][1] == pytest.approx(single_rewards[agent], abs=1e-10)
            assert infos[agent]["reward_term_robot_height_error"][1] == pytest.approx(
                single_infos[agent]["reward_term_robot_height_error"], abs=1e-10)


@pytest.mark.parametrize("attributes, message", [
    ({"extra_terms": {"effort": (height_above_target, 1.0)}}, "a new identifier"),
    ({"extra_terms": {"height": (height_above_target, float("nan"))}}, "must be a finite number"),
    ({"extra_terms": {"height": height_above_target}}, r"must be \(function, weight\)"),
    ({"extra_terminations": {"overspeed": load_too_low}}, "a new identifier"),
    ({"extra_terminations": {"sunk": 3}}, "must be callable"),
])
def test_bad_extensions_are_refused_with_their_name(attributes, message):
    task = type("BadTask", (CableTask,), attributes)
    with pytest.raises(ValueError, match=message):
        cable_comanip_env.parallel_env(task_class=task)


def test_a_task_class_must_be_a_cable_task():
    with pytest.raises(ValueError, match="must be CableTask or a subclass"):
        cable_comanip_env.parallel_env(task_class=dict)
