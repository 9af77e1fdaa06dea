"""Bad actions and reset options get a clear ValueError and leave the env untouched."""

import numpy as np
import pytest

import cable_comanip_env


def good():
    return {"master": np.zeros(3, np.float32), "slave": np.zeros(3, np.float32)}


@pytest.mark.parametrize("actions, message", [
    ({"master": np.zeros(3, np.float32)}, r"missing \['slave'\]"),
    ({**good(), "spy": np.zeros(3)}, r"unknown \['spy'\]"),
    ({"master": np.zeros(3), "slaev": np.zeros(3)}, r"missing \['slave'\], unknown \['slaev'\]"),
    ({"master": np.zeros(4), "slave": np.zeros(3)}, r"'master' has shape \(4,\)"),
    ({"master": np.zeros(3), "slave": np.zeros((1, 3))}, r"'slave' has shape \(1, 3\)"),
    ({"master": 0.5, "slave": np.zeros(3)}, r"'master' has shape \(\)"),
    ({"master": np.array([0.0, np.nan, 0.0]), "slave": np.zeros(3)}, r"'master' is not finite"),
    ({"master": np.zeros(3), "slave": [np.inf, 0.0, 0.0]}, r"'slave' is not finite"),
    ({"master": np.zeros(3), "slave": ["a", "b", "c"]}, r"'slave' must be 3 real numbers"),
    ([np.zeros(3), np.zeros(3)], r"must be a dict"),
])
def test_bad_actions_raise_and_lose_nothing(actions, message):
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step(good())
    qpos, qvel, time = env.data.qpos.copy(), env.data.qvel.copy(), env.data.time
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    np.testing.assert_array_equal(env.data.qpos, qpos)
    np.testing.assert_array_equal(env.data.qvel, qvel)
    assert env.data.time == time
    env.step(good())  # the episode goes on normally


def test_out_of_range_actions_are_clipped():
    a = cable_comanip_env.parallel_env()
    b = cable_comanip_env.parallel_env()
    a.reset(seed=1)
    b.reset(seed=1)
    big = {"master": np.array([5.0, -7.0, 1.0], np.float32), "slave": np.array([-3.0, 0.5, 2.0], np.float32)}
    clipped = {agent: np.clip(v, -1, 1) for agent, v in big.items()}
    obs_a, rew_a, _, _, info_a = a.step(big)
    obs_b, rew_b, _, _, info_b = b.step(clipped)
    for agent in a.possible_agents:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
        assert rew_a[agent] == rew_b[agent]
    # effort of the clipped command: team mean of |a|^2 = (3 + 2.25) / 2
    assert info_a["master"]["reward_terms"]["effort"] == pytest.approx((3.0 + 2.25) / 2)


def test_any_mapping_of_both_agents_is_accepted():
    from collections import OrderedDict
    from types import MappingProxyType

    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step(OrderedDict(slave=np.zeros(3, np.float32), master=np.zeros(3, np.float32)))
    env.step(MappingProxyType(good()))
    with pytest.raises(ValueError, match=r"missing \['slave'\]"):
        env.step(OrderedDict(master=np.zeros(3, np.float32)))


def test_lists_are_accepted_as_actions():
    """A list or tuple acts exactly as the float32 array of the same numbers."""
    lists, arrays = cable_comanip_env.parallel_env(), cable_comanip_env.parallel_env()
    lists.reset(seed=0)
    arrays.reset(seed=0)
    a = lists.step({"master": [0.0, 0.0, 0.1], "slave": (0.0, 0.0, 0.0)})
    b = arrays.step({"master": np.array([0.0, 0.0, 0.1]), "slave": np.zeros(3, np.float32)})
    for agent in ("master", "slave"):
        np.testing.assert_array_equal(a[0][agent], b[0][agent])
        assert a[1][agent] == b[1][agent]


@pytest.mark.parametrize("options, message", [
    ({"initial_state": {"load_rpy": [0, 0, 0]}}, "needs 'load_position'"),
    ({"initial_state": {"load_position": [0, 0], "load_rpy": [0, 0, 0]}}, "load_position"),
    ({"initial_state": {"load_position": [0, 0, np.nan], "load_rpy": [0, 0, 0]}}, "finite"),
    ({"initial_state": {"load_position": [0, 0, 0], "load_rpy": [0, 0, 0], "load_pos": 1}},
     "unknown initial_state key"),
    ({"initial_state": {"load_position": [0, 0, 0], "load_rpy": [0, 0, 0],
                        "robot_positions": {"master": [0, 0, 1]}}}, "robot_positions"),
    ({"initial_state": [0, 0, 0]}, "must be a dict"),
    ("fast", "options must be a dict"),
])
def test_bad_reset_options(options, message):
    env = cable_comanip_env.parallel_env()
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


def test_unknown_top_level_option_warns():
    env = cable_comanip_env.parallel_env()
    with pytest.warns(UserWarning, match="initial_sate"):
        env.reset(seed=0, options={"initial_sate": {}})


def test_unknown_agent_in_space_queries():
    env = cable_comanip_env.parallel_env()
    with pytest.raises(ValueError, match="unknown agent 'robot_3'"):
        env.observation_space("robot_3")
    with pytest.raises(ValueError, match="unknown agent"):
        env.action_space("robot_3")


def test_divergence_ends_the_episode_without_nan(monkeypatch, tmp_path):
    """A simulation that blows up ends with a reason in info and finite observations/rewards."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    previous = {a: o.copy() for a, o in env.step({a: np.zeros(3, np.float32) for a in env.agents})[0].items()}
    env.data.qvel[:] = 1e12  # what a numerical blow-up looks like to MuJoCo
    observations, rewards, terminations, truncations, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert terminations == {"master": True, "slave": True}
    assert truncations == {"master": False, "slave": False}
    assert infos["master"]["termination_reason"] == "non_finite_state"
    for agent in env.possible_agents:
        for key in ("load_position_error", "load_attitude_error", "cable_tension", "internal_force", "storage"):
            assert np.isfinite(infos[agent][key]), key
        assert np.isfinite(observations[agent]).all()
        np.testing.assert_array_equal(observations[agent], previous[agent])
        assert np.isfinite(rewards[agent])
    assert env.agents == []


def test_nan_state_is_caught(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.physics.data.qvel[0] = np.nan
    _, rewards, terminations, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert terminations["master"] and infos["slave"]["termination_reason"] == "non_finite_state"
    assert all(np.isfinite(r) for r in rewards.values())
