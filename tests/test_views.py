"""The Gymnasium views: registration, checkers, locality, and that they are thin views of one core."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.envs.registration import GYM_IDS
from cable_comanip_env.envs.views import CentralizedView, SingleAgentView

IDS = sorted(GYM_IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, time_limit=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Gymnasium's render check makes an env per declared render mode and renders it; "human"
        # needs a display, which these machines lack: tests/test_rendering.py checks both modes.
        gymnasium_check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env_passes_without_warnings(env_id):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, time_limit=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_env_checker.check_env(env.unwrapped, warn=True)


def test_make_from_a_fresh_interpreter():
    """The string entry point imports the package: no prior import needed. One interpreter (a fresh
    one costs ~1.5 s): the first id imports the package through its entry point, each id is made."""
    code = textwrap.dedent(f"""\
        import sys, gymnasium as gym
        for env_id in {list(IDS)!r}:
            assert ("cable_comanip_env" in sys.modules) == (env_id != {IDS[0]!r})
            env = gym.make("cable_comanip_env:" + env_id, internal_force=0.5)
            obs, info = env.reset(seed=0)
            print(env_id, env.unwrapped.max_episode_steps, env.unwrapped.config.task.internal_force)
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    lines = [line.split() for line in out.stdout.splitlines()]
    assert lines == [[env_id, "2000", "0.5"] for env_id in IDS]


def test_spaces_and_registration():
    slave = gym.make("CableComanip/SlaveOnly-v0")
    master = gym.make("CableComanip/MasterOnly-v0")
    central = gym.make("CableComanip/Centralized-v0")
    core = cable_comanip_env.parallel_env()
    assert slave.observation_space == core.observation_space("slave")
    assert master.observation_space == core.observation_space("master")
    assert central.observation_space == core.state_space
    assert slave.action_space.shape == master.action_space.shape == (3,)
    assert central.action_space.shape == (6,)
    assert slave.unwrapped.controlled_agents == ("slave",)
    assert central.unwrapped.controlled_agents == ("master", "slave")
    for env in (slave, master, central):
        # one owner of the episode length: the scenario's time_limit (no TimeLimit wrapper)
        assert env.spec.max_episode_steps is None
        assert env.unwrapped.max_episode_steps == 2000


@pytest.mark.parametrize("env_id", IDS)
def test_gym_make_runs_the_whole_time_limit(env_id):
    """gym.make(id, time_limit=60.0) runs 60 s (3000 steps) and then truncates, not earlier."""
    env = gym.make(env_id, time_limit=60.0, internal_force=1.5)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        steps += 1
    assert (steps, terminated, truncated) == (3000, False, True)
    assert info["time"] == pytest.approx(60.0)


def test_slave_only_is_the_parallel_env_with_the_baseline_master():
    """Same seed, the learner playing the baseline's action: the view reproduces the parallel
    env step for step (one core, no second copy of the step logic)."""
    view = SingleAgentView("slave", internal_force=1.5)
    core = cable_comanip_env.parallel_env(internal_force=1.5)
    baseline = AdmittancePolicy(core)
    obs, info = view.reset(seed=4)
    observations, infos = core.reset(seed=4)
    np.testing.assert_array_equal(obs, observations["slave"])
    for _ in range(100):
        actions = baseline.act(observations)
        obs, reward, terminated, truncated, info = view.step(actions["slave"])
        observations, rewards, terminations, truncations, infos = core.step(actions)
        np.testing.assert_array_equal(obs, observations["slave"])
        assert reward == rewards["slave"]
        assert info["load_position_error"] == infos["slave"]["load_position_error"]
        assert info["cable_tensions"] == (infos["slave"]["cable_tension"],)
        assert (terminated, truncated) == (terminations["slave"], truncations["slave"])


def test_observation_is_local():
    """The learner's observation never changes when only the load or the other robot does."""
    view = SingleAgentView("slave")
    start = {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, 0.3, 0.4],
             "robot_positions": {"master": [1.0, 0.3, 1.2], "slave": [-0.4, 0.3, 1.2]}}
    obs, _ = view.reset(options={"initial_state": start})
    moved = {**start, "robot_positions": {"master": [0.9, 0.5, 1.3], "slave": [-0.4, 0.3, 1.2]},
             "load_velocity": [0.2, 0.0, 0.0]}
    obs_moved, _ = view.reset(options={"initial_state": moved})
    layout = view.parallel_env.observation_layout("slave")
    for name in ("position", "velocity"):
        np.testing.assert_array_equal(obs[layout[name]], obs_moved[layout[name]])


def test_centralized_observes_the_state_and_commands_both():
    view = CentralizedView(time_limit=1.0)
    core = cable_comanip_env.parallel_env(time_limit=1.0)
    obs, info = view.reset(seed=1)
    core.reset(seed=1)
    np.testing.assert_array_equal(obs, core.state())
    action = np.array([0.1, 0.0, -0.1, -0.05, 0.2, 0.0], np.float32)
    obs, reward, *_, info = view.step(action)
    _, rewards, *_, infos = core.step({"master": action[:3], "slave": action[3:]})
    np.testing.assert_array_equal(obs, core.state())
    assert reward == pytest.approx(0.5 * (rewards["master"] + rewards["slave"]), abs=0.0)
    assert info["cable_tensions"] == (infos["master"]["cable_tension"], infos["slave"]["cable_tension"])
    assert info["agent_infos"]["slave"]["load_attitude_error"] == infos["slave"]["load_attitude_error"]
    with pytest.raises(ValueError, match="shape"):
        view.step(np.zeros(3))


def test_episode_ends_at_the_config_time_limit():
    env = gym.make("CableComanip/SlaveOnly-v0", time_limit=0.2)
    env.reset(seed=0)
    for step in range(1, 11):
        _, _, terminated, truncated, info = env.step(np.zeros(3, np.float32))
        assert not terminated
        assert truncated == (step == 10)
    assert info["time"] == pytest.approx(0.2)


def test_termination_is_not_truncation_and_nothing_is_nan():
    env = gym.make("CableComanip/Centralized-v0")
    obs, _ = env.reset(seed=0)
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(np.ones(6, np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward)
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["termination_reason"] is not None


def test_bad_input():
    with pytest.raises(ValueError, match="learner"):
        SingleAgentView("pilot")
    with pytest.raises(ValueError, match="unknown override .internal_forc.; did you mean"):
        gym.make("CableComanip/SlaveOnly-v0", internal_forc=1.0)
    with pytest.raises(ValueError, match="not both"):
        SingleAgentView("slave", parallel_env=cable_comanip_env.parallel_env(), internal_force=1.0)
    view = SingleAgentView("slave")
    with pytest.raises(RuntimeError, match="reset"):
        view.step(np.zeros(3, np.float32))
    view.reset(seed=0)
    state = view.parallel_env.state()
    with pytest.raises(ValueError, match="not finite"):
        view.step(np.array([np.nan, 0.0, 0.0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        view.step(np.zeros(4, np.float32))
    np.testing.assert_array_equal(view.parallel_env.state(), state)  # nothing was lost


def test_partner_policy_is_replaceable_and_views_pickle():
    import pickle

    still = SingleAgentView("slave", partner_policy=lambda obs: np.zeros(3, np.float32))
    still.reset(seed=0)
    still.step(np.zeros(3, np.float32))
    layout = still.parallel_env.observation_layout("master")
    master_velocity = still.parallel_env.unwrapped._observations["master"][layout["velocity"]]
    np.testing.assert_allclose(master_velocity, np.zeros(3), atol=1e-9)  # the master held still
    copy = pickle.loads(pickle.dumps(SingleAgentView("master")))
    obs, _ = copy.reset(seed=0)
    assert obs.shape == (18,)
