"""The batched views (envs.batched_views): gym.make_vec(..., "vector_entry_point") equals the sync vector env
of the single views copy for copy (obs exact, rewards 1e-9, flags, infos, final_obs/final_info), through
terminations and truncations."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import cable_comanip_env  # noqa: F401  (registers the ids)
from cable_comanip_env.core.config import DEFAULT_SCENARIO, load_config
from cable_comanip_env.envs.batched import batched_env
from cable_comanip_env.envs.batched_views import (BATCHED_VIEWS, BatchedCentralizedView, BatchedMasterOnlyView,
                                                  BatchedSlaveOnlyView)
from cable_comanip_env.envs.registration import GYM_IDS
from cable_comanip_env.learning.learner_envs import make_batched_env, make_learner_env

IDS = sorted(GYM_IDS)
WIDTH = {"CableComanip/SlaveOnly-v0": 3, "CableComanip/MasterOnly-v0": 3, "CableComanip/Centralized-v0": 6}
#: A feature only the batched env's loop backend steps (the actuation lag) [s].
LOOP_ONLY = {"actuation_lag": 0.05}


def _pair(env_id, n, mode=AutoresetMode.SAME_STEP, **overrides):
    batched = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                           **overrides)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": mode}, info_format="numeric", **overrides)
    return batched, sync


def _same_infos(got, want, where):
    assert set(got) == set(want), (where, sorted(set(got) ^ set(want)))
    for key, value in want.items():
        if key == "final_obs":
            mask = want["_final_obs"]
            assert got[key].dtype == object and got[key].shape == value.shape, where
            for i in np.flatnonzero(mask):
                np.testing.assert_array_equal(got[key][i], value[i], err_msg=f"{where} final_obs {i}")
            assert all(got[key][i] is None for i in np.flatnonzero(~mask)), where
        elif key == "final_info":
            _same_infos(got[key], value, f"{where} final_info")
        else:
            assert got[key].dtype == value.dtype, (where, key, got[key].dtype, value.dtype)
            assert got[key].shape == value.shape, (where, key)
            if np.array_equal(got[key], value):
                continue  # the plain verdict first (numpy.testing's costs 0.1-0.3 ms a call); it decides otherwise
            if value.dtype == bool or value.dtype.kind in "iu":
                np.testing.assert_array_equal(got[key], value, err_msg=f"{where} {key}")
            else:
                np.testing.assert_allclose(got[key], value, rtol=0, atol=1e-9, err_msg=f"{where} {key}")


def _replay(env_id, n, steps, scale, seed, bias=0.0, mode=AutoresetMode.SAME_STEP, **overrides):
    batched, sync = _pair(env_id, n, mode, **overrides)
    try:
        assert batched.num_envs == sync.num_envs == n
        assert batched.single_observation_space == sync.single_observation_space
        assert batched.single_action_space == sync.single_action_space
        assert batched.observation_space == sync.observation_space
        assert batched.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"] == mode
        got, want = batched.reset(seed=seed), sync.reset(seed=seed)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[0].dtype == want[0].dtype
        _same_infos(got[1], want[1], "reset")
        rng = np.random.default_rng(seed)
        counts = {"terminated": 0, "truncated": 0}
        for t in range(steps):
            action = (bias + scale * rng.uniform(-1, 1, (n, WIDTH[env_id]))).astype(np.float32)
            got, want = batched.step(action), sync.step(action)
            np.testing.assert_array_equal(got[0], want[0], err_msg=f"obs at step {t}")
            np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-9, err_msg=f"reward at step {t}")
            np.testing.assert_array_equal(got[2], want[2], err_msg=f"terminated at step {t}")
            np.testing.assert_array_equal(got[3], want[3], err_msg=f"truncated at step {t}")
            _same_infos(got[4], want[4], f"step {t}")
            counts["terminated"] += int(want[2].sum())
            counts["truncated"] += int(want[3].sum())
        return counts
    finally:
        batched.close()
        sync.close()


@pytest.mark.parametrize("env_id", IDS)
def test_each_copy_is_the_single_view_through_truncations(env_id):
    counts = _replay(env_id, 3, 45, 0.3, 11, time_limit=0.3)
    assert counts["truncated"] >= 6 and counts["terminated"] == 0


@pytest.mark.parametrize("env_id", IDS)
def test_each_copy_is_the_single_view_through_terminations(env_id):
    counts = _replay(env_id, 3, 150, 0.3, 3, bias=0.8, time_limit=20.0)  # the robots fly off: terminations
    assert counts["terminated"] >= 1, counts


def test_loop_backend_view_equals_the_sync_views():
    counts = _replay("CableComanip/SlaveOnly-v0", 2, 30, 0.3, 5, time_limit=0.2, disturbances=LOOP_ONLY)
    assert counts["truncated"] >= 2


# NEXT_STEP (the views' default): equal to SyncVectorEnv's NEXT_STEP step by step, through the
# steps after the episode ends (the reset observation, reward 0, the action ignored).
@pytest.mark.parametrize("env_id", IDS)
def test_next_step_each_copy_is_the_single_view_through_truncations(env_id):
    counts = _replay(env_id, 3, 45, 0.3, 11, mode=AutoresetMode.NEXT_STEP, time_limit=0.3)
    assert counts["truncated"] >= 6 and counts["terminated"] == 0


@pytest.mark.parametrize("env_id", IDS)
def test_next_step_each_copy_is_the_single_view_through_terminations(env_id):
    counts = _replay(env_id, 3, 150, 0.3, 3, bias=0.8, mode=AutoresetMode.NEXT_STEP, time_limit=20.0)
    assert counts["terminated"] >= 1, counts


def test_next_step_staggered_ends_and_measurement_noise_equal_the_sync_views():
    # Copies ending on different steps (terminations at random moments), noise drawn from each
    # copy's generator: a held copy must not draw.
    counts = _replay("CableComanip/MasterOnly-v0", 4, 120, 0.6, 2, bias=0.5, mode=AutoresetMode.NEXT_STEP,
                     scenario="paper_noise", time_limit=0.5)
    assert counts["truncated"] + counts["terminated"] >= 4, counts


def test_next_step_loop_backend_equals_the_sync_views():
    counts = _replay("CableComanip/SlaveOnly-v0", 2, 30, 0.3, 5, mode=AutoresetMode.NEXT_STEP, time_limit=0.2,
                     disturbances=LOOP_ONLY)
    assert counts["truncated"] >= 2


@pytest.mark.parametrize("env_id", IDS)
def test_the_default_autoreset_is_next_step_and_the_modes_are_named(env_id):
    envs = gym.make_vec(env_id, num_envs=2)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    envs.close()
    for name, mode in (("same_step", AutoresetMode.SAME_STEP), ("next_step", AutoresetMode.NEXT_STEP),
                       (AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP), ("NextStep", AutoresetMode.NEXT_STEP)):
        envs = gym.make_vec(env_id, num_envs=2, autoreset_mode=name)
        assert envs.metadata["autoreset_mode"] is mode and envs.autoreset_mode is mode
        envs.close()
    for bad in ("disabled", AutoresetMode.DISABLED, 1, None):
        with pytest.raises(ValueError, match="autoreset_mode"):
            gym.make_vec(env_id, num_envs=2, autoreset_mode=bad)


def test_next_step_needs_a_batched_env_that_holds_copies():
    env = make_batched_env(2, DEFAULT_SCENARIO, {"time_limit": 0.2}, REWARD_SPEC, 0.99)
    view = BatchedSlaveOnlyView(batched_env=env)  # reward-wrapped: NEXT_STEP (the default) is fine
    assert view.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    view.close()
    residual = make_batched_env(2, DEFAULT_SCENARIO, {"time_limit": 0.2}, REWARD_SPEC, 0.99,
                                residual=(0.3, ("slave",)))
    with pytest.raises(ValueError, match=r"BatchedResidualActions cannot \(its step\(\) has no hold=\).*same_step"):
        BatchedSlaveOnlyView(batched_env=residual)
    view = BatchedSlaveOnlyView(batched_env=residual, autoreset_mode="same_step")
    assert view.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    view.close()


#: Every training reward rule (individual terms, so the agents' components differ).
REWARD_SPEC = {"weighted_terms": {"position": 2.0, "attitude": 0.5, "effort": 0.1, "action_rate": 0.5,
                                  "tension_band": 0.3, "storage": 0.2, "tension_band_limits": [4.0, 5.0],
                                  "mode": "individual"},
               "potential_shaping": {"scale": 2.0}, "alive_bonus": {"bonus": 1.0},
               "success_bonus": {"bonus": 1.0, "once": True}, "termination_penalty": {"penalty": 50.0}}
REWARD_OVERRIDES = {"time_limit": 1.0, "success_position_tolerance": 0.35, "success_attitude_tolerance": 0.45}
KINDS = {"CableComanip/SlaveOnly-v0": "slave-only", "CableComanip/MasterOnly-v0": "master-only",
         "CableComanip/Centralized-v0": "centralized"}


def _close(got, want, where):
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=where)


@pytest.mark.parametrize("env_id", IDS)
def test_next_step_over_a_reward_wrapped_env_is_the_reward_wrapped_sync_views(env_id):
    """gym.make_vec over the reward-wrapped batched env (NEXT_STEP) against SyncVectorEnv (NEXT_STEP)
    of the learners' single envs under the reward wrappers: the same observations, flags and shaped
    rewards (1e-12), and for a single-robot learner the same components and term values; the steps
    after an episode's end (reset, reward 0) pay 0 in every component."""
    n, seed, gamma = 3, 5, 0.97
    batched = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                           batched_env=make_batched_env(n, DEFAULT_SCENARIO, REWARD_OVERRIDES, REWARD_SPEC, gamma))
    sync = gym.vector.SyncVectorEnv(
        [lambda: make_learner_env(KINDS[env_id], DEFAULT_SCENARIO, REWARD_OVERRIDES, REWARD_SPEC, gamma)] * n,
        autoreset_mode=AutoresetMode.NEXT_STEP)
    counts = {"terminated": 0, "truncated": 0, "reset_steps": 0, "compared": 0}
    try:
        assert batched.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        got, want = batched.reset(seed=seed), sync.reset(seed=seed)
        np.testing.assert_array_equal(got[0], want[0])
        rng = np.random.default_rng(seed)
        pending = np.zeros(n, bool)  # NEXT_STEP: the copies whose episode ended on the step before
        for t in range(160):
            pushing = (t + 23 * np.arange(n)) % 100 < 50  # saturated pushes end episodes by failures
            action = (pushing[:, None] + 0.3 * rng.uniform(-1, 1, (n, WIDTH[env_id]))).astype(np.float32)
            got, want = batched.step(action), sync.step(action)
            where = f"step {t}"
            np.testing.assert_array_equal(got[0], want[0], err_msg=where)
            _close(got[1], want[1], f"{where} reward")
            np.testing.assert_array_equal(got[2], want[2], err_msg=where)
            np.testing.assert_array_equal(got[3], want[3], err_msg=where)
            counts["terminated"] += int(want[2].sum())
            counts["truncated"] += int(want[3].sum())
            counts["reset_steps"] += int(pending.sum())
            np.testing.assert_array_equal(want[1][pending], 0.0)
            names = [k for k in got[4] if k.startswith(("reward_component_", "reward_term_value_"))]
            assert len(names) == 6 + 4 + 6  # the weighted terms, the 4 added rules, the term values
            for key in names:  # a reset step pays nothing
                np.testing.assert_array_equal(got[4][key][pending], 0.0, err_msg=f"{where} {key}")
            pending = want[2] | want[3]
            total = sum(got[4][k] for k in names if k.startswith("reward_component_"))
            _close(total, got[1], f"{where} sum rule")
            if env_id == "CableComanip/Centralized-v0":
                continue  # the single view reports the master's components, the batched one the mean
            for nested, prefix in (("reward_components", "reward_component_"),
                                   ("reward_term_values", "reward_term_value_")):
                values = want[4].get(nested, {})
                for name in [k for k in values if not k.startswith("_")]:
                    mask = values["_" + name]
                    _close(got[4][prefix + name][mask], values[name][mask], f"{where} {name}")
                    counts["compared"] += int(mask.sum())
    finally:
        batched.close()
        sync.close()
    assert counts["terminated"] > 0 and counts["truncated"] > 0 and counts["reset_steps"] > 0, counts
    if env_id != "CableComanip/Centralized-v0":  # every paid step's 16 values were compared
        assert counts["compared"] == (160 * n - counts["reset_steps"]) * 16, counts


def _cleanrl_stack(envs, received=None):
    """CleanRL ppo_continuous_action.py's vector wrappers around `envs`; `received`, if given, is
    a reward transform inserted right after the episode statistics (it sees the env's rewards)."""
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    if received is not None:
        envs = gym.wrappers.vector.TransformReward(envs, received)
    envs = gym.wrappers.vector.ClipAction(envs)
    envs = gym.wrappers.vector.NormalizeObservation(envs)
    envs = gym.wrappers.vector.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10))
    envs = gym.wrappers.vector.NormalizeReward(envs, gamma=0.99)
    return gym.wrappers.vector.TransformReward(envs, lambda reward: np.clip(reward, -10, 10))


def test_cleanrl_wrapper_stack_runs_on_a_reward_wrapped_make_vec():
    """CleanRL's vector wrappers (NEXT_STEP) over gym.make_vec of the reward-wrapped batched env: the
    episode returns are the shaped rewards' sums."""
    n = 4
    inner = make_batched_env(n, DEFAULT_SCENARIO, {"time_limit": 0.5}, REWARD_SPEC, 0.99)
    shaped = []  # the shaped rewards as the stack receives them
    envs = _cleanrl_stack(gym.make_vec("CableComanip/SlaveOnly-v0", n, batched_env=inner),
                          received=lambda reward: shaped.append(reward.copy()) or reward)
    try:
        envs.reset(seed=1)
        rng = np.random.default_rng(0)
        returns = np.zeros(n)
        episodes = 0
        for _ in range(120):
            observations, rewards, terminations, truncations, infos = envs.step(
                rng.normal(0.0, 0.5, (n, 3)).astype(np.float32))
            assert np.isfinite(observations).all() and np.abs(observations).max() <= 10
            assert np.isfinite(rewards).all() and np.abs(rewards).max() <= 10
            returns += shaped[-1]
            if "episode" in infos:
                done = infos["_episode"]
                episodes += int(done.sum())
                assert (infos["episode"]["l"][done] == 25).all()  # 0.5 s of 0.02 s steps
                np.testing.assert_allclose(infos["episode"]["r"][done], returns[done], rtol=1e-6)
                returns[done] = 0.0
        assert episodes >= 4 * 4
        assert infos["reward_component_alive_bonus"].max() == 1.0  # the spec's bonus, paid
    finally:
        envs.close()


def test_cleanrl_ppo_continuous_wrapper_stack_runs_on_make_vec_defaults():
    """CleanRL's ppo_continuous_action.py: its vector wrappers on gym.make_vec(id, n) as is."""
    envs = _cleanrl_stack(gym.make_vec("CableComanip/SlaveOnly-v0", 4, time_limit=0.5))
    try:
        observations, _ = envs.reset(seed=1)
        rng = np.random.default_rng(0)
        episodes = 0
        for _ in range(300):
            observations, rewards, terminations, truncations, infos = envs.step(
                rng.normal(0.0, 0.5, (4, 3)).astype(np.float32))
            assert np.isfinite(observations).all() and np.abs(observations).max() <= 10
            assert np.isfinite(rewards).all() and np.abs(rewards).max() <= 10
            if "episode" in infos:
                episodes += int(infos["_episode"].sum())
                assert (infos["episode"]["l"][infos["_episode"]] == 25).all()  # 0.5 s of 0.02 s steps
        assert episodes >= 4 * 10  # 300 steps = 11 episodes (25 steps + the reset step) per copy
    finally:
        envs.close()


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_uses_the_batched_view_and_spaces(env_id):
    envs = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point", internal_force=2.5)
    try:
        assert type(envs) is BATCHED_VIEWS[env_id]
        assert envs.config == load_config(DEFAULT_SCENARIO, internal_force=2.5) != load_config(DEFAULT_SCENARIO)
        observations, _ = envs.reset(seed=0)
        assert observations.shape == (4, *envs.single_observation_space.shape)
        assert envs.observation_space.contains(observations)
        assert envs.spec is not None and envs.spec.kwargs["num_envs"] == 4
    finally:
        envs.close()


def test_seed_list_seeds_each_copy():
    envs = BatchedSlaveOnlyView(3, time_limit=0.2)
    single = gym.make("CableComanip/SlaveOnly-v0", time_limit=0.2)
    try:
        observations, _ = envs.reset(seed=[7, 2, 9])
        for i, seed in enumerate([7, 2, 9]):
            np.testing.assert_array_equal(observations[i], single.reset(seed=seed)[0])
    finally:
        envs.close()
        single.close()


def test_a_reward_wrapped_or_given_batched_env_is_used_as_is():
    env = batched_env(2, time_limit=0.2)
    view = BatchedMasterOnlyView(batched_env=env)
    try:
        assert view.batched_env is env and view.num_envs == 2
        observations, _ = view.reset(seed=1)
        assert observations.shape == (2, env.observation_space("master").shape[0])
    finally:
        view.close()


@pytest.mark.parametrize("kwargs, match", [
    ({"render_mode": "rgb_array"}, "do not render"),
    ({"info_format": "readable"}, "numeric"),
    ({"observation_format": "shared"}, "observation_format"),
    ({"time_limit": -1.0}, "time_limit"),
])
def test_bad_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BatchedCentralizedView(2, **kwargs)


def test_given_env_and_overrides_are_refused():
    env = batched_env(2)
    try:
        with pytest.raises(ValueError, match="not both"):
            BatchedSlaveOnlyView(batched_env=env, internal_force=1.0)
        with pytest.raises(ValueError, match="num_envs"):
            BatchedSlaveOnlyView(3, batched_env=env)
    finally:
        env.close()


def test_bad_actions_and_early_steps_are_refused_and_change_nothing():
    view = BatchedCentralizedView(2, time_limit=0.2)
    try:
        with pytest.raises(RuntimeError, match="reset"):
            view.step(np.zeros((2, 6)))
        observations, _ = view.reset(seed=0)
        with pytest.raises(ValueError, match="shape"):
            view.step(np.zeros((2, 3)))
        with pytest.raises(ValueError, match="finite"):
            view.step(np.full((2, 6), np.nan))
        again = view.step(np.zeros((2, 6)))[0]
        reference = BatchedCentralizedView(2, time_limit=0.2)
        reference.reset(seed=0)
        np.testing.assert_array_equal(again, reference.step(np.zeros((2, 6)))[0])
        reference.close()
        assert observations.shape == (2, 39)
    finally:
        view.close()
