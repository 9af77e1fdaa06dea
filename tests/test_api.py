"""PettingZoo conformance, the public names, spaces, seeding, determinism, pickling, rendering.

The README and docs/ pages are tested in ``tests/test_docs.py``.
"""

import os
import pickle

import mujoco
import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import cable_comanip_env
from baselines import AdmittancePolicy


# PettingZoo's API tests reset with options={"options": 1} (the env warns that it ignores it),
# recommend "player_0"-style names (the paper's roles are master and slave) and note that the
# agents' observation sizes differ (the slave knows less, by design).
expected_api_warnings = pytest.mark.filterwarnings(
    "ignore:reset ignores unknown option", "ignore:We recommend agents to be named",
    "ignore:Agents have different observation space sizes", "ignore:Observations are different shapes")


@expected_api_warnings
def test_parallel_api():
    parallel_api_test(cable_comanip_env.parallel_env(time_limit=2.0), num_cycles=200)


@expected_api_warnings
def test_parallel_seed():
    parallel_seed_test(lambda: cable_comanip_env.parallel_env(time_limit=2.0))


@expected_api_warnings
def test_aec_api():
    api_test(cable_comanip_env.env(time_limit=2.0), num_cycles=200)


def test_metadata_and_mujoco_attributes(env):
    assert env.metadata["name"] == "cable_comanip_v0"
    assert env.metadata["is_parallelizable"] is True
    assert env.possible_agents == ["master", "slave"]
    assert env.frame_skip == 10 and env.dt == pytest.approx(0.02)
    assert env.model.opt.timestep == pytest.approx(0.002)
    assert env.data.qpos.shape == (env.model.nq,)


def test_raw_env_is_the_class_that_parallel_env_and_env_build(env):
    """``raw_env`` (PettingZoo's name for the unwrapped class) builds what ``parallel_env()`` builds."""
    assert cable_comanip_env.raw_env is cable_comanip_env.CableComanipEnv
    assert type(env) is cable_comanip_env.raw_env
    built = cable_comanip_env.raw_env("paper_regulation", internal_force=0.5)
    assert type(built) is type(cable_comanip_env.parallel_env())
    assert built.config == cable_comanip_env.parallel_env(internal_force=0.5).config
    assert built.config != env.config  # the override reached the config
    assert type(cable_comanip_env.env().unwrapped) is cable_comanip_env.raw_env


def test_spaces_are_cached_and_local(env):
    assert env.observation_space("master") is env.observation_space("master")
    assert env.action_space("slave") is env.action_space("slave")
    assert env.observation_space("master").shape == (18,)
    assert env.observation_space("slave").shape == (15,)
    informed = cable_comanip_env.parallel_env(slave_knows_target_position=True)
    assert informed.observation_space("slave").shape == (18,)
    for agent in env.possible_agents:
        space = env.action_space(agent)
        assert space.shape == (3,) and space.dtype == np.float32
        assert np.all(space.low == -1) and np.all(space.high == 1)


def test_observations_and_state_stay_inside_their_spaces_under_baseline():
    env = cable_comanip_env.parallel_env(internal_force=-1.0, time_limit=20.0)
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=3)
    while env.agents:
        for agent, obs in observations.items():
            assert obs.dtype == np.float32
            assert env.observation_space(agent).contains(obs), agent
        assert env.state_space.contains(env.state())
        observations, rewards, *_ = env.step(policy.act(observations))
        assert all(np.isfinite(r) for r in rewards.values())


def test_state_layout_matches_state(env):
    env.reset(seed=0)
    state = env.state()
    assert state.shape == env.state_space.shape
    layout = env.state_layout
    np.testing.assert_allclose(state[layout["load_position"]], env.physics.load_position(), rtol=1e-6)
    np.testing.assert_allclose(state[layout["robot_positions"]], env.physics.robot_positions().ravel(), rtol=1e-6)
    np.testing.assert_allclose(state[layout["target_position"]], [0.3, 0.3, 0.2], rtol=1e-6)
    assert state[layout["internal_force"]][0] == pytest.approx(1.5)


def rollout_trace(env, seed, steps=150):
    observations, infos = env.reset(seed=seed)
    trace = [np.concatenate(list(observations.values()))]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        actions = {a: rng.uniform(-0.3, 0.3, 3).astype(np.float32) for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        trace.append(np.concatenate(list(observations.values()) + [np.array(list(rewards.values()))]))
        if not env.agents:
            break
    return np.concatenate(trace)


def test_same_seed_is_bit_identical_and_history_free():
    first = cable_comanip_env.parallel_env()
    second = cable_comanip_env.parallel_env()
    reference = rollout_trace(first, seed=7)
    rollout_trace(second, seed=99)  # some history on the second env
    np.testing.assert_array_equal(rollout_trace(second, seed=7), reference)
    assert not np.array_equal(rollout_trace(second, seed=8), reference)


def test_noise_is_seeded_by_the_env_generator():
    noise = {"position": 0.005, "velocity": 0.01, "force": 0.01}
    make = lambda: cable_comanip_env.parallel_env(task={"observation_noise": noise})  # noqa: E731
    a, b = make(), make()
    np.testing.assert_array_equal(rollout_trace(a, seed=1, steps=20), rollout_trace(b, seed=1, steps=20))
    clean = cable_comanip_env.parallel_env()
    obs_clean, _ = clean.reset(seed=1)
    obs_noisy, _ = a.reset(seed=1)
    difference = obs_noisy["master"][:3] - obs_clean["master"][:3]
    assert 0 < np.abs(difference).max() < 0.05


def test_pickle_round_trip_continues_identically(env):
    env.reset(seed=5)
    for _ in range(10):
        env.step({a: np.full(3, 0.1, np.float32) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    actions = {a: np.full(3, -0.2, np.float32) for a in env.agents}
    out_a = env.step(actions)
    out_b = clone.step(actions)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(out_a[0][agent], out_b[0][agent])
        assert out_a[1][agent] == out_b[1][agent]


def test_step_after_end_needs_reset():
    env = cable_comanip_env.parallel_env(time_limit=0.04)
    env.reset(seed=0)
    zero = {a: np.zeros(3, np.float32) for a in env.agents}
    env.step(zero)
    _, _, terminations, truncations, _ = env.step(zero)
    assert truncations == {"master": True, "slave": True}
    assert terminations == {"master": False, "slave": False}
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(zero)


def test_physics_step_matches_plain_mj_step_bit_for_bit(env):
    """The step2 / step(n-1) / step1 sequence is mj_step(n) plus the next step's step1."""
    env.reset(seed=2)
    reference = mujoco.MjData(env.model)
    reference.qpos[:] = env.data.qpos
    reference.qvel[:] = env.data.qvel
    mujoco.mj_forward(env.model, reference)
    rng = np.random.default_rng(0)
    for _ in range(20):
        ctrl = rng.uniform(-0.2, 0.2, 6)
        env.physics.step(ctrl, env.frame_skip)
        reference.ctrl[:] = ctrl
        mujoco.mj_step(env.model, reference, nstep=env.frame_skip)
        np.testing.assert_array_equal(env.data.qpos, reference.qpos)
        np.testing.assert_array_equal(env.data.qvel, reference.qvel)


def test_the_env_step_is_physics_step_then_the_task_bit_for_bit():
    """The env's one compiled call per step (substeps, read-outs, task) gives exactly what
    ``CablePhysics.step`` followed by ``CableTask.measure_physics`` gives on a twin env."""
    fused, parts = cable_comanip_env.parallel_env(), cable_comanip_env.parallel_env()
    fused.reset(seed=4)
    parts.reset(seed=4)
    rng = np.random.default_rng(1)
    previous = None
    for step in range(1, 31):
        actions = rng.uniform(-1.0, 1.0, (1, 2, 3))
        for env in (fused, parts):
            env.physics.write_commands(actions.ravel().tolist())
        time = step * fused.dt
        commands = fused.task.commands(time)
        got = fused.task.advance(fused.physics, fused.frame_skip, actions, previous, commands, fused._rng)
        parts.physics.step(None, parts.frame_skip)
        want = parts.task.measure_physics(parts.physics, actions, previous, commands, parts._rng)
        previous = actions
        np.testing.assert_array_equal(fused.data.qpos, parts.data.qpos)
        np.testing.assert_array_equal(fused.data.qvel, parts.data.qvel)
        for name in ("observations", "values", "readouts"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_rgb_render_or_skip():
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = cable_comanip_env.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as error:  # no GL on this machine
        pytest.skip(f"no offscreen GL: {error}")
    finally:
        env.close()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 1.0  # not a blank image

