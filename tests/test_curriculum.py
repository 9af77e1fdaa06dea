"""The training curriculum (``curriculum`` in a hyperparameter entry): the schedule, its validation, the
envs' ``set_episode_config`` (new episodes only), the batched and loop vec envs alike, the final stage
being the scenario itself, and a training run that records and reloads it."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml

from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.envs.batched import batched_env
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.learning.curriculum import Curriculum, check_curriculum, stage_config
from cable_comanip_env.learning.curriculum_callback import CurriculumCallback, apply_stage, episode_envs
from cable_comanip_env.learning.hyperparams import entry_from_dict, load_hyperparams
from cable_comanip_env.learning.learner_envs import make_vec_env
from cable_comanip_env.learning.policies import load_run
from cable_comanip_env.learning.train import train

SECTION = {"start_spread": [0.25, 1.0], "internal_force": [3.0, 1.5], "until": 0.5}
SHORT = {"time_limit": 0.1}  # 5 steps: every copy's episode ends at step 5 (truncation)


def _entry(kind="slave-only", curriculum=None, **extra):
    return entry_from_dict("ppo", kind, {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                         "policy_kwargs": {"net_arch": [16]},
                                         **({"curriculum": curriculum} if curriculum else {}), **extra})


def _load_pose(env):
    return np.asarray(env.state()[env.state_layout["load_position"]], float)


# ---------------------------------------------------------------------------- the schedule
def test_the_schedule_is_linear_until_its_end_and_holds_the_final_values():
    curriculum = check_curriculum(SECTION)
    assert curriculum == Curriculum(start_spread=(0.25, 1.0), internal_force=(3.0, 1.5), until=0.5)
    assert curriculum.stage(0.0) == {"start_spread": 0.25, "internal_force": 3.0}
    assert curriculum.stage(-1.0) == curriculum.stage(0.0)
    half = curriculum.stage(0.25)
    assert half["start_spread"] == pytest.approx(0.625) and half["internal_force"] == pytest.approx(2.25)
    assert curriculum.stage(0.1)["internal_force"] == pytest.approx(3.0 - 1.5 * 0.2)
    for fraction in (0.5, 0.7, 1.0, 2.0):
        assert curriculum.stage(fraction) == {"start_spread": 1.0, "internal_force": 1.5}
    only = check_curriculum({"start_spread": [0.0, 1.0], "until": 1.0})
    assert only.stage(0.5) == {"start_spread": 0.5}
    assert check_curriculum(None) is None


def test_stage_configs_scale_the_start_ranges_and_the_final_stage_is_the_scenario_itself():
    config = load_config("paper_regulation")
    staged = stage_config(config, {"start_spread": 0.5, "internal_force": 3.0})
    dist, base = staged.task.initial_state, config.task.initial_state
    assert dist.position_range == tuple(0.5 * r for r in base.position_range)
    assert (dist.roll_range, dist.pitch_range, dist.yaw_range) == (
        0.5 * base.roll_range, 0.5 * base.pitch_range, 0.5 * base.yaw_range)
    assert staged.task.internal_force == 3.0
    assert replace(staged, task=replace(staged.task, initial_state=base, internal_force=1.5)) == config
    assert stage_config(config, check_curriculum(SECTION).final_stage()) is config
    with pytest.raises(ValueError, match="unknown curriculum knob"):
        stage_config(config, {"mass": 2.0})


@pytest.mark.parametrize("section, message", [
    ("fast", "must be a mapping"),
    ({"start_spread": [0.5, 1.0], "until": 0.5, "speed": 2}, "unknown curriculum key"),
    ({"until": 0.5}, "at least one of"),
    ({"start_spread": [0.5, 1.0]}, "until is missing"),
    ({"start_spread": [0.5, 1.0], "until": 0.0}, r"in \(0, 1\]"),
    ({"start_spread": [0.5, 1.0], "until": 1.5}, r"in \(0, 1\]"),
    ({"start_spread": [0.5, 1.0], "until": True}, "finite number"),
    ({"start_spread": [0.5, 1.0], "until": "half"}, "finite number"),
    ({"start_spread": 0.5, "until": 0.5}, "two numbers"),
    ({"start_spread": [0.5, 0.8, 1.0], "until": 0.5}, "two numbers"),
    ({"start_spread": [0.5, 0.9], "until": 0.5}, "must end at 1"),
    ({"start_spread": [-0.5, 1.0], "until": 0.5}, r"\[0, 10\]"),
    ({"start_spread": [float("nan"), 1.0], "until": 0.5}, "finite number"),
    ({"internal_force": [3.0, -1.0], "until": 0.5}, "must be > 0"),
    ({"internal_force": [0.0, 1.5], "until": 0.5}, "must be > 0"),
    ({"internal_force": ["3", 1.5], "until": 0.5}, "finite number"),
])
def test_bad_curricula_are_refused_naming_the_problem(section, message):
    with pytest.raises(ConfigError, match=message):
        _entry(curriculum=section) if isinstance(section, dict) else entry_from_dict(
            "ppo", "slave-only", {"curriculum": section})


def test_a_curriculum_must_end_at_the_scenarios_internal_force_and_start_valid(tmp_path):
    entry = _entry(curriculum={"internal_force": [3.0, 2.0], "until": 0.5})
    with pytest.raises(ConfigError, match="ends at 2 N, but the scenario's internal force is 1.5 N"):
        train("slave-only", out=tmp_path / "run", timesteps=64, hyperparams=entry, progress=False, eval_freq=0,
              log=lambda line: None)
    assert not (tmp_path / "run").exists()  # refused before anything was written
    # the same schedule is right for a scenario with t_L = 2 N
    entry.curriculum.check_scenario(load_config("paper_regulation", internal_force=2.0))
    wide = _entry(curriculum={"start_spread": [10.0, 1.0], "until": 0.5})
    with pytest.raises(ConfigError, match="first stage is not a valid scenario.*yaw_range=2000"):
        wide.curriculum.check_scenario(load_config("paper_regulation", task={"initial_state": {"yaw_range": 200.0}}))


def test_an_internal_force_curriculum_needs_single_envs_and_a_decentralized_learner():
    with pytest.raises(ConfigError, match="centralized learner observes t_L"):
        _entry("centralized", curriculum=SECTION)
    _entry("centralized", curriculum={"start_spread": [0.5, 1.0], "until": 0.5})
    with pytest.raises(ConfigError, match="runs on single envs"):
        make_vec_env(_entry(curriculum=SECTION), vec_env="batched")
    vec_env, _ = make_vec_env(_entry(curriculum=SECTION, n_envs=16), vec_env="auto")  # auto: the loop
    assert type(episode_envs(vec_env)[0]) is CableComanipEnv and len(episode_envs(vec_env)) == 16
    vec_env.close()


def test_the_entry_round_trips_through_to_dict():
    entry = _entry(curriculum=SECTION)
    assert entry.to_dict()["curriculum"] == SECTION
    assert entry_from_dict("ppo", "slave-only", entry.to_dict()).curriculum == entry.curriculum
    assert "curriculum" not in _entry().to_dict()


# ---------------------------------------------------------------------------- the envs
def test_the_parallel_env_starts_only_its_next_episode_with_the_stage():
    config = load_config("paper_regulation", time_limit=1.0)
    staged = stage_config(config, {"start_spread": 0.25, "internal_force": 3.0})
    env, plain, reference = CableComanipEnv(config), CableComanipEnv(config), CableComanipEnv(staged)
    first, _ = env.reset(seed=3)
    plain.reset(seed=3)
    env.set_episode_config(staged)
    assert env.config is config  # the running episode keeps its task
    action = {"master": np.full(3, 0.05, np.float32), "slave": np.full(3, -0.05, np.float32)}
    for _ in range(10):
        got, want = env.step(action), plain.step(action)
        for agent in env.possible_agents:
            np.testing.assert_array_equal(got[0][agent], want[0][agent])
            assert got[1][agent] == want[1][agent]
    observations, infos = env.reset(seed=4)
    expected, expected_infos = reference.reset(seed=4)
    assert env.config is staged and env.task.config is staged and env.target.internal_force == 3.0
    for agent in env.possible_agents:
        np.testing.assert_array_equal(observations[agent], expected[agent])
    # the start is the plain scenario's draw, 0.25 times as far from the target
    plain.reset(seed=4)
    target = np.array(config.task.target_position)
    # state() is float32
    np.testing.assert_allclose(_load_pose(env) - target, 0.25 * (_load_pose(plain) - target), atol=1e-6)
    for _ in range(10):
        got, want = env.step(action), reference.step(action)
        for agent in env.possible_agents:
            np.testing.assert_array_equal(got[0][agent], want[0][agent])
            assert got[1][agent] == want[1][agent]
    assert first is not None and expected_infos["master"]["internal_force"] == infos["master"]["internal_force"]


def test_the_final_stage_gives_back_the_plain_scenario():
    config = load_config("paper_regulation")
    env, plain = CableComanipEnv(config), CableComanipEnv(config)
    env.set_episode_config(stage_config(config, {"start_spread": 0.1, "internal_force": 2.0}))
    env.reset(seed=0)
    env.set_episode_config(stage_config(config, check_curriculum(SECTION).final_stage()))
    observations, _ = env.reset(seed=7)
    expected, _ = plain.reset(seed=7)
    assert env.config is config and env.config == load_config("paper_regulation")
    action = {"master": np.full(3, 0.1, np.float32), "slave": np.zeros(3, np.float32)}
    for _ in range(20):
        for agent in env.possible_agents:
            np.testing.assert_array_equal(observations[agent], expected[agent])
        observations, rewards, *_ = env.step(action)
        expected, expected_rewards, *_ = plain.step(action)
        assert rewards == expected_rewards


def test_a_bad_episode_config_is_refused_and_changes_nothing():
    env = CableComanipEnv()
    env.reset(seed=1)
    other = load_config("paper_regulation", time_limit=5.0)
    with pytest.raises(ValueError, match="only in task.initial_state, task.internal_force"):
        env.set_episode_config(other)
    with pytest.raises(ValueError, match="must be an EnvConfig"):
        env.set_episode_config({"internal_force": 3.0})
    env.reset(seed=1)
    assert env.config is env.scenario_config
    # a refused reset keeps the pending stage pending and the env's task as it was
    env.set_episode_config(stage_config(env.config, {"internal_force": 3.0}))
    with pytest.raises(ValueError):
        env.reset(seed=-1)
    assert env.config is env.scenario_config
    env.reset(seed=1)
    assert env.config.task.internal_force == 3.0


def test_the_batched_env_gives_the_stage_to_the_copies_that_reset():
    config = load_config("paper_regulation", **SHORT)
    staged = stage_config(config, {"start_spread": 0.25})
    env = batched_env(3, config)
    assert env.backend == "mujoco.batch"
    with pytest.raises(ValueError, match="only task.initial_state"):
        env.set_episode_config(stage_config(config, {"internal_force": 3.0}))
    singles = [CableComanipEnv(config, info_format="numeric") for _ in range(3)]
    env.reset(seed=20)
    for i, single in enumerate(singles):
        single.reset(seed=20 + i)
    actions = {"master": np.full((3, 3), 0.02), "slave": np.full((3, 3), -0.02)}
    for step in range(5):
        if step == 2:  # mid-episode: the running episodes keep the scenario's task
            env.set_episode_config(staged)
            for single in singles:
                single.set_episode_config(staged)
        observations, _, terminations, truncations, infos = env.step(actions)
        for i, single in enumerate(singles):
            obs, *_ = single.step({a: actions[a][i] for a in actions})
            source = infos["master"]["final_obs"] if truncations["master"][i] else observations["master"]
            np.testing.assert_array_equal(source[i], obs["master"], err_msg=f"step {step} copy {i}")
    assert truncations["master"].all()  # every copy autoreset at step 5 ...
    assert env.episode_config is staged
    for i, single in enumerate(singles):  # ... into the staged task, drawn from its own generator
        obs, _ = single.reset()
        np.testing.assert_array_equal(observations["master"][i], obs["master"])
        np.testing.assert_array_equal(observations["slave"][i], obs["slave"])
    env.close()


def test_the_batched_loop_backend_takes_an_internal_force_stage():
    env = batched_env(2, load_config("paper_regulation", disturbances={"actuation_lag": 0.05}, **SHORT))
    assert env.backend == "loop"
    staged = stage_config(env.config, {"internal_force": 2.5})
    env.set_episode_config(staged)
    env.reset(seed=0)
    assert all(copy.config is staged for copy in env._envs)
    env.close()


@pytest.mark.parametrize("kind", ["slave-only", "shared", "residual-master-only"])
def test_the_batched_and_loop_vec_envs_agree_under_a_curriculum(kind):
    entry = _entry(kind, curriculum={"start_spread": [0.25, 1.0], "until": 0.5}, normalize=False)
    batched, _ = make_vec_env(entry, overrides=SHORT, seed=40, vec_env="batched")
    loop, _ = make_vec_env(entry, overrides={**SHORT, "info_format": "numeric"}, seed=40, vec_env="dummy")
    config = load_config("paper_regulation", **SHORT)
    for vec_env in (batched, loop):
        apply_stage(vec_env, stage_config(config, {"start_spread": 0.25}))
    a, b = batched.reset(), loop.reset()
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    for step in range(12):
        if step == 7:
            apply_stage(batched, config)
            apply_stage(loop, config)
        actions = rng.uniform(-0.1, 0.1, (batched.num_envs, batched.action_space.shape[0])).astype(np.float32)
        (a, ra, da, ia), (b, rb, db, ib) = batched.step(actions), loop.step(actions)
        np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
        np.testing.assert_allclose(ra, rb, rtol=0, atol=1e-5)
        np.testing.assert_array_equal(da, db)
        for slot in np.flatnonzero(da):
            np.testing.assert_array_equal(ia[slot]["terminal_observation"], ib[slot]["terminal_observation"])
    starts = [env.config.task.initial_state for env in episode_envs(loop)]
    assert all(dist == config.task.initial_state for dist in starts)  # the final stage from step 10 on
    batched.close()
    loop.close()


def test_the_loop_vec_env_gives_the_internal_force_stage_to_its_envs():
    entry = _entry(curriculum=SECTION, normalize=False)
    vec_env, _ = make_vec_env(entry, overrides=SHORT, seed=5, vec_env="dummy")
    envs = episode_envs(vec_env)
    staged = stage_config(envs[0].scenario_config, {"start_spread": 0.25, "internal_force": 3.0})
    apply_stage(vec_env, staged)
    observations = vec_env.reset()
    assert all(env.config is staged for env in envs)
    reference = CableComanipEnv(staged)
    expected, _ = reference.reset(seed=6)
    np.testing.assert_array_equal(observations[1], expected["slave"])
    vec_env.close()


# ---------------------------------------------------------------------------- training
def test_a_curriculum_callback_moves_along_the_schedule():
    entry = _entry(curriculum=SECTION, normalize=False)
    vec_env, _ = make_vec_env(entry, overrides=SHORT, seed=5, vec_env="dummy")
    config = episode_envs(vec_env)[0].scenario_config
    callback = CurriculumCallback(entry.curriculum, config, 1000)
    callback.start(vec_env)
    assert all(env._next_episode[0].task.internal_force == 3.0 for env in episode_envs(vec_env))
    callback._move(vec_env, 0.25, 250, log=False)
    assert callback.stage["internal_force"] == pytest.approx(2.25) and not callback.record()["final"]
    callback._move(vec_env, 0.6, 600, log=False)
    record = callback.record()
    assert record["final"] and record["final_from_timestep"] == 600 and record["stage_updates"] == 3
    assert all(env._next_episode[0] is config for env in episode_envs(vec_env))
    callback._move(vec_env, 0.9, 900, log=False)
    assert callback.record()["stage_updates"] == 3  # the final stage is applied once
    vec_env.close()


def test_a_training_run_with_a_curriculum_records_it_and_reloads(tmp_path):
    entry = _entry(curriculum={"start_spread": [0.25, 1.0], "until": 0.5},
                   normalize={"norm_obs": True, "norm_reward": False})
    result = train("slave-only", out=tmp_path / "run", timesteps=256, seed=1, hyperparams=entry,
                   overrides={"time_limit": 0.6}, progress=False, eval_freq=128, eval_episodes=1,
                   log=lambda line: None)
    meta = json.loads((result.run_dir / "metadata.json").read_text())
    assert meta["curriculum"]["schedule"] == {"start_spread": [0.25, 1.0], "until": 0.5}
    assert meta["curriculum"]["final"] is True and meta["curriculum"]["stage"] == {"start_spread": 1.0}
    assert 128 <= meta["curriculum"]["final_from_timestep"] <= 256
    assert meta["vec_env"] == "dummy"
    settings = yaml.safe_load((result.run_dir / "train.yaml").read_text())
    reloaded = entry_from_dict("ppo", "slave-only", settings["hyperparams"])
    assert reloaded.curriculum == entry.curriculum
    run = load_run(result.run_dir)
    env = CableComanipEnv(time_limit=0.6)
    observations, _ = env.reset(seed=10_000)
    actions = run.policy.for_env(env)(observations)
    assert actions["slave"].shape == (3,)


def test_the_shipped_curriculum_file_loads():
    for kind in ("slave-only", "master-only", "shared"):
        entry = load_hyperparams("ppo", kind, "configs/hyperparams/ppo-curriculum.yaml")
        assert entry.curriculum is not None and entry.curriculum.start_spread is not None
        entry.curriculum.check_scenario(load_config("paper_regulation"))
