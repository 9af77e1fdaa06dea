"""Communication-less observations, infos, rewards and episode ends."""

import math

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core import frames
from cable_comanip_env.task.rewards import REWARD_TERMS

TARGET = {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, math.pi / 8, math.pi / 7]}


def test_observation_layout_contents(env):
    observations, _ = env.reset(seed=4)
    layout = env.observation_layout("master")
    assert list(layout) == ["position", "velocity", "cable_force", "forcing_input", "expected_cable_force",
                            "target_position"]
    assert list(env.observation_layout("slave")) == list(layout)[:5]
    p = env.physics
    for i, agent in enumerate(env.possible_agents):
        obs, lay = observations[agent], env.observation_layout(agent)
        np.testing.assert_allclose(obs[lay["position"]], p.robot_positions()[i], rtol=1e-6)
        np.testing.assert_allclose(obs[lay["velocity"]], p.robot_velocities()[i], atol=1e-6)
        np.testing.assert_allclose(obs[lay["cable_force"]], p.cable_forces()[i], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(obs[lay["forcing_input"]], env.target.forcing_inputs[i], rtol=1e-6)
        np.testing.assert_allclose(obs[lay["expected_cable_force"]], env.target.cable_forces[i], rtol=1e-6)
    np.testing.assert_allclose(observations["master"][layout["target_position"]], env.target.robot_positions[0],
                               rtol=1e-6)
    # The paper's slave (K_A2 = 0) knows only f̄_2 = pi_A2.
    slave = env.observation_layout("slave")
    np.testing.assert_array_equal(observations["slave"][slave["forcing_input"]],
                                  observations["slave"][slave["expected_cable_force"]])


def test_observations_are_strictly_local():
    """Change the load and the other robot while an agent's own state and cable force stay
    fixed: the agent's observation does not change by a single bit."""
    env = cable_comanip_env.parallel_env()
    rng = np.random.default_rng(0)
    for agent_index, agent in enumerate(env.possible_agents):
        other = 1 - agent_index
        observations, states = [], []
        for _ in range(4):
            # Own robot fixed; its cable vector l_i = p_Ri - b_i fixed too, so the force is fixed.
            own_position = np.array([0.5, -0.2, 1.8])
            cable = np.array([0.1, 0.2, 1.2])
            rotation = frames.rotation_from_rpy(rng.uniform(-0.6, 0.6, 3))
            anchor = own_position - cable
            load_position = anchor - rotation @ env.config.anchors_body[agent_index]
            robots = np.zeros((2, 3))
            robots[agent_index] = own_position
            robots[other] = load_position + rng.uniform(-1.5, 1.5, 3) + [0, 0, 1.0]
            rpy = frames.rpy_from_rotation(rotation)
            env.reset(options={"initial_state": {
                "load_position": load_position, "load_rpy": rpy,
                "robot_positions": {"master": robots[0], "slave": robots[1]},
                "robot_velocities": {env.possible_agents[agent_index]: [0.1, 0.0, -0.1],
                                     env.possible_agents[other]: rng.uniform(-1, 1, 3)},
                "load_velocity": rng.uniform(-1, 1, 3), "load_angular_velocity": rng.uniform(-1, 1, 3)}})
            task = env.task  # unclipped: the kernels' observation of the state as it is
            numbers = task.measure_physics(env.physics, None, None, task.commands(0.0), env._rng)
            observations.append(task.observations_of(numbers)[agent])
            states.append(env.state())
        for previous, state in zip(states, states[1:]):
            assert not np.array_equal(state, previous)  # the rest of the world did change
        for obs in observations[1:]:
            # float32 rounding of the recomputed cable force allows one ulp
            np.testing.assert_allclose(obs, observations[0], rtol=2e-7, atol=1e-7, err_msg=agent)


def test_infos_hold_the_task_metrics(env):
    _, infos = env.reset(options={"initial_state": TARGET})
    for agent in env.possible_agents:
        info = infos[agent]
        assert info["load_position_error"] == pytest.approx(0.0, abs=1e-12)
        assert info["load_attitude_error"] == pytest.approx(0.0, abs=1e-6)
        assert info["storage"] == pytest.approx(0.0, abs=1e-9)
        assert info["internal_force"] == pytest.approx(1.5, abs=1e-9)
        assert info["is_success"] is True
        assert info["time"] == 0.0
        assert info["termination_reason"] is None
    assert infos["master"]["cable_tension"] == pytest.approx(np.linalg.norm(env.target.cable_forces[0]))
    _, infos = env.reset(options={"initial_state": {"load_position": [0.33, 0.3, 0.2], "load_rpy": TARGET["load_rpy"]}})
    assert infos["master"]["load_position_error"] == pytest.approx(0.03)
    assert infos["master"]["is_success"] is False
    _, _, _, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert infos["slave"]["time"] == pytest.approx(0.02)




@pytest.mark.parametrize("mode", ["team", "individual"])
def test_reward_is_exactly_the_weighted_sum_of_its_terms(mode):
    env = cable_comanip_env.parallel_env(reward={"position": 2.0, "attitude": 0.5, "effort": 0.1, "mode": mode})
    env.reset(seed=0)
    actions = {"master": np.array([0.1, 0.2, 0.3], np.float32), "slave": np.array([-0.5, 0.0, 0.5], np.float32)}
    _, rewards, _, _, infos = env.step(actions)
    effort = {a: float(np.sum(actions[a].astype(np.float64) ** 2)) for a in actions}
    for agent in env.possible_agents:
        terms = infos[agent]["reward_terms"]
        assert set(terms) == set(REWARD_TERMS)
        assert terms["position_error"] == infos[agent]["load_position_error"]
        assert terms["attitude_error"] == infos[agent]["load_attitude_error"]
        expected_effort = (effort["master"] + effort["slave"]) / 2 if mode == "team" else effort[agent]
        assert terms["effort"] == pytest.approx(expected_effort, rel=1e-12)
        expected = -(2.0 * terms["position_error"] + 0.5 * terms["attitude_error"] + 0.1 * terms["effort"])
        assert rewards[agent] == expected
    if mode == "team":
        assert rewards["master"] == rewards["slave"]
    else:
        assert rewards["master"] != rewards["slave"]


def _start(env, **initial):
    return env.reset(options={"initial_state": {**TARGET, **initial}})


@pytest.mark.parametrize("initial, overrides, reason", [
    ({"robot_positions": {"master": [0.6, 0.6, 1.0], "slave": [0.62, 0.6, 1.0]}}, {}, "robot_collision"),
    ({"robot_positions": {"master": [0.3, 0.3, 0.25], "slave": [0.0, 0.0, 1.5]}}, {}, "robot_hit_beam"),
    ({"robot_positions": {"master": [0.7, 0.5, 4.0], "slave": [0.0, 0.0, 1.5]}}, {}, "cable_broken"),
    ({"load_velocity": [0.0, 0.0, -1.0]}, {"workspace_low": [-5.0, -5.0, 0.15]}, "load_left_workspace"),
    ({"robot_velocities": {"master": [0, 0, 9.99], "slave": [0, 0, 0]}}, {}, "overspeed"),
    ({"load_angular_velocity": [30.0, 0, 0]}, {}, "overspeed"),
])
def test_termination_reasons(initial, overrides, reason):
    env = cable_comanip_env.parallel_env(**overrides)
    _start(env, **initial)
    zero = {a: np.zeros(3, np.float32) for a in env.agents}
    push_up = {"master": np.array([0, 0, 1.0], np.float32), "slave": np.zeros(3, np.float32)}
    for _ in range(20):
        observations, rewards, terminations, truncations, infos = env.step(push_up if reason == "overspeed" else zero)
        if not env.agents:
            break
    assert terminations == {"master": True, "slave": True}
    assert truncations == {"master": False, "slave": False}
    assert infos["master"]["termination_reason"] == reason
    for agent in env.possible_agents:
        assert env.observation_space(agent).contains(observations[agent])
        assert np.isfinite(rewards[agent])


def test_robot_leaving_the_workspace_terminates():
    env = cable_comanip_env.parallel_env(max_speed=1000.0)
    _start(env, robot_velocities={"master": [0, 0, 0], "slave": [0, 0, 800.0]})
    _, _, terminations, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert terminations["slave"]
    assert infos["slave"]["termination_reason"] in {"robot_left_workspace", "cable_broken"}


def test_time_limit_truncates_and_never_terminates():
    env = cable_comanip_env.parallel_env(time_limit=1.0)
    _start(env)
    steps = 0
    while env.agents:
        _, _, terminations, truncations, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
        steps += 1
    assert steps == 50 == env.max_episode_steps
    assert truncations == {"master": True, "slave": True} and not any(terminations.values())
    assert infos["master"]["termination_reason"] is None
