"""The SB3 adapters over the batched env (learning.batched_vec_env) equal the original vector envs
(DummyVecEnv of single views, SharedPolicyVecEnv) slot for slot, terminal observations included; SB3's
wrappers and PPO run on them; make_vec_env builds them."""

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from cable_comanip_env import TERMINATION_REASONS
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.envs.batched import batched_env
from cable_comanip_env.envs.batched_views import BatchedSlaveOnlyView
from cable_comanip_env.learning.batched_vec_env import BatchedSharedVecEnv, BatchedViewVecEnv
from cable_comanip_env.envs.residual import MAX_SCALE
from cable_comanip_env.learning.hyperparams import (
    ENV_KINDS,
    RESIDUAL_KINDS,
    SLOT_KINDS,
    Hyperparams,
    agent_slots,
    base_kind,
    load_hyperparams,
)
from cable_comanip_env.learning.learner_envs import AUTO_BATCHED_MIN_COPIES, make_vec_env, resolve_vec_env
from cable_comanip_env.learning.shared import SharedPolicyVecEnv

WIDTH = {"slave-only": 3, "master-only": 3, "centralized": 6, "shared": 3, "mappo": 3}


def _hyperparams(kind, n_envs=3, normalize=None, reward=None):
    # residual learners at the largest correction: biased actions then end episodes as for the others
    return Hyperparams(algo="ppo", env_kind=kind, n_envs=n_envs, normalize=normalize, reward=reward or {},
                       algo_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "gamma": 0.995},
                       residual_scale=MAX_SCALE if kind in RESIDUAL_KINDS else 0.0)


def _pair(kind, n, seed, reward=None, **overrides):
    hp = _hyperparams(kind, n, reward=reward)
    new, _ = make_vec_env(hp, overrides=overrides, seed=seed, vec_env="batched")
    # The reward wrappers read readable infos; _flat maps those onto the numeric keys.
    numeric = {} if reward else {"info_format": "numeric"}
    old, _ = make_vec_env(hp, overrides={**overrides, **numeric}, seed=seed, vec_env="dummy")
    return new, old


def _flat(info):
    """The single env's nested reward infos under the batched env's flat keys."""
    nested = ("reward_components", "reward_term_values", "reward_terms", "termination_reason", "agent_infos")
    out = {key: value for key, value in info.items() if key not in nested}
    if "termination_reason" in info:
        reason = info["termination_reason"]
        out["termination_code"] = 0 if reason is None else TERMINATION_REASONS.index(reason)
    out.update({f"reward_term_{k}": v for k, v in info.get("reward_terms", {}).items()})
    if isinstance(out.get("cable_tensions"), tuple):
        out["cable_tensions"] = np.array(out["cable_tensions"])
    out.update({f"reward_component_{k}": v for k, v in info.get("reward_components", {}).items()})
    out.update({f"reward_term_value_{k}": v for k, v in info.get("reward_term_values", {}).items()})
    return out


def _same_info(got, want, where, subset=False):
    want = _flat(want)
    if subset:  # the batched centralized view reports the agents' mean components, the single one none
        assert set(want) <= set(got), (where, sorted(set(want) - set(got)))
    else:
        assert set(got) == set(want), (where, sorted(set(got) ^ set(want)))
    for key, value in want.items():
        if key == "episode":
            assert got[key]["l"] == value["l"], where
            assert got[key]["r"] == pytest.approx(value["r"], abs=1e-4), where
        elif isinstance(value, np.ndarray):
            assert got[key].dtype == value.dtype, (where, key)
            np.testing.assert_allclose(got[key], value, rtol=0, atol=1e-9, err_msg=f"{where} {key}")
        else:
            assert type(got[key]) is type(value), (where, key, type(got[key]), type(value))
            if got[key] == value or (type(value) is float and abs(got[key] - value) <= 1e-9):
                continue  # the plain verdict first: this runs some 40,000 times per test; pytest.approx's is slow
            assert got[key] == pytest.approx(value, rel=0, abs=1e-9), (where, key)


def _fragile(kind):
    """Overrides under which biased actions end episodes: none needed but for the residual learners,
    whose admittance part holds the load against any bounded correction; their cables break at 9 N."""
    if kind not in RESIDUAL_KINDS:
        return {}
    return {"cables": {agent: {"breaking_tension": 9.0} for agent in ("master", "slave")}}


def _inner(vec_env):
    return getattr(vec_env, "venv", vec_env)  # VecMonitor keeps reset_infos of its own


def _replay(kind, n, steps, seed, bias, scale, reward=None, **overrides):
    new, old = _pair(kind, n, seed, reward, **overrides)
    subset = bool(reward) and base_kind(kind) == "centralized"
    try:
        assert new.num_envs == old.num_envs
        assert isinstance(_inner(old), SharedPolicyVecEnv) == (base_kind(kind) in SLOT_KINDS)
        assert new.observation_space == old.observation_space and new.action_space == old.action_space
        np.testing.assert_array_equal(new.reset(), old.reset())
        for i, (got, want) in enumerate(zip(_inner(new).reset_infos, _inner(old).reset_infos)):
            _same_info(got, want, f"reset slot {i}", subset or bool(reward))
        rng = np.random.default_rng(seed)
        dones = {"terminal": 0, "truncated": 0}
        for t in range(steps):
            width = WIDTH[base_kind(kind)]
            actions = np.clip(bias + scale * rng.uniform(-1, 1, (new.num_envs, width)), -1, 1).astype(np.float32)
            got, want = new.step(actions), old.step(actions)
            np.testing.assert_array_equal(got[0], want[0], err_msg=f"obs at step {t}")
            assert got[1].dtype == want[1].dtype == np.float32
            np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-6, err_msg=f"reward at step {t}")
            np.testing.assert_array_equal(got[2], want[2], err_msg=f"dones at step {t}")
            for i, (a, b) in enumerate(zip(got[3], want[3])):
                _same_info(a, b, f"step {t} slot {i}", subset)
                if "terminal_observation" in b:
                    dones["truncated" if b["TimeLimit.truncated"] else "terminal"] += 1
            for i, (a, b) in enumerate(zip(_inner(new).reset_infos, _inner(old).reset_infos)):
                _same_info(a, b, f"reset_infos after step {t} slot {i}", subset or bool(reward))
        return dones
    finally:
        new.close()
        old.close()


@pytest.mark.parametrize("kind", ENV_KINDS)
def test_adapter_equals_the_old_vec_env_through_truncations(kind):
    dones = _replay(kind, 3, 40, 4, 0.0, 0.3, time_limit=0.3)
    assert dones["truncated"] >= 6 and dones["terminal"] == 0


@pytest.mark.parametrize("kind", ENV_KINDS)
def test_adapter_equals_the_old_vec_env_through_terminations(kind):
    dones = _replay(kind, 2, 150, 9, 0.8, 0.3, time_limit=20.0, **_fragile(kind))
    assert dones["terminal"] >= 1, dones


@pytest.mark.parametrize("kind", ENV_KINDS)
def test_adapter_with_the_shipped_reward_equals_the_old_vec_env(kind):
    """The shipped entry's reward spec (weighted terms, shaping, bonuses, penalty): through truncations
    and terminations (the penalty and the shaping's last step)."""
    reward = load_hyperparams("ppo", kind).reward
    assert {"potential_shaping", "termination_penalty"} <= set(reward)
    dones = _replay(kind, 2, 60, 2, 0.0, 0.3, reward, time_limit=0.3)
    assert dones["truncated"] >= 4
    dones = _replay(kind, 2, 150, 9, 0.8, 0.3, reward, time_limit=20.0, **_fragile(kind))
    assert dones["terminal"] >= 1


def test_shared_seeds_copy_i_with_seed_plus_2i():
    env = BatchedSharedVecEnv(batched_env(3, time_limit=0.2))
    reference = batched_env(3, time_limit=0.2)
    try:
        env.seed(10)
        observations = env.reset()
        local, _ = reference.reset(seed=[10, 12, 14])
        np.testing.assert_array_equal(observations[0::2, :local["master"].shape[1]], local["master"])
        np.testing.assert_array_equal(observations[1::2, :local["slave"].shape[1]], local["slave"])
        np.testing.assert_array_equal(observations[0::2, -2:], np.tile([1.0, 0.0], (3, 1)))
        np.testing.assert_array_equal(observations[1::2, -2:], np.tile([0.0, 1.0], (3, 1)))
    finally:
        env.close()
        reference.close()


def test_shared_accepts_the_shared_observation_format_too():
    local = BatchedSharedVecEnv(batched_env(2, time_limit=0.2))
    shared = BatchedSharedVecEnv(batched_env(2, time_limit=0.2, observation_format="shared"))
    try:
        assert local.observation_space == shared.observation_space
        local.seed(3)
        shared.seed(3)
        np.testing.assert_array_equal(local.reset(), shared.reset())
        actions = np.full((4, 3), 0.2, np.float32)
        for _ in range(12):
            a, b = local.step(actions), shared.step(actions)
            np.testing.assert_array_equal(a[0], b[0])
            for x, y in zip(a[3], b[3]):
                if "terminal_observation" in y:
                    np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
    finally:
        local.close()
        shared.close()


@pytest.mark.parametrize("kind", ENV_KINDS)
def test_sb3_wrappers_and_ppo_run_on_the_adapters(kind):
    hp = _hyperparams(kind, 2, normalize={"norm_obs": True, "norm_reward": True, "clip_obs": 10.0})
    vec_env, normalizer = make_vec_env(hp, overrides={"time_limit": 0.5}, seed=0, vec_env="batched", num_threads=1)
    assert isinstance(normalizer, VecNormalize) and isinstance(normalizer.venv, VecMonitor)
    inner = normalizer.venv.venv
    assert isinstance(inner, BatchedSharedVecEnv if base_kind(kind) in SLOT_KINDS else BatchedViewVecEnv)
    model = PPO("MlpPolicy", vec_env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # torch's threads against MuJoCo's on a shared machine: slow, not wrong
    try:
        model.learn(1024)
    finally:
        torch.set_num_threads(threads)
    assert model.num_timesteps >= 1024
    assert np.isfinite(normalizer.obs_rms.mean).all() and normalizer.obs_rms.count > 1000
    vec_env.close()


def test_a_next_step_view_is_refused():
    with pytest.raises(ValueError, match="same_step"):
        BatchedViewVecEnv(BatchedSlaveOnlyView(2, time_limit=0.2))


def test_get_set_attr_env_method_env_is_wrapped():
    view = BatchedSlaveOnlyView(2, time_limit=0.2, autoreset_mode="same_step")
    vec = BatchedViewVecEnv(view)
    assert vec.get_attr("max_episode_steps") == [view.max_episode_steps] * 2
    assert vec.get_attr("learner", indices=[1]) == ["slave"]
    vec.set_attr("custom", 5)
    assert view.custom == 5
    assert vec.env_method("__repr__", indices=0) == [repr(view)]
    assert vec.env_is_wrapped(BatchedSlaveOnlyView) == [True, True]
    shared = BatchedSharedVecEnv(batched_env(2, time_limit=0.2))
    assert shared.num_envs == 4 and shared.get_attr("num_envs") == [2] * 4
    assert shared.env_method("action_space", "slave", indices=[0]) == [shared.action_space]
    vec.close()
    shared.close()


def test_bad_arguments_are_refused():
    with pytest.raises(ConfigError, match="vec_env"):
        make_vec_env(_hyperparams("shared"), vec_env="subproc")
    shared = BatchedSharedVecEnv(batched_env(2, time_limit=0.2))
    shared.reset()
    with pytest.raises(ValueError, match="expected 4 actions"):
        shared.step(np.zeros((2, 3), np.float32))
    shared.set_options([{"initial_state": None}, {}, {}, {}])
    with pytest.raises(ValueError, match="one options dict"):
        shared.reset()
    shared.close()


@pytest.mark.parametrize("kind", ENV_KINDS)
def test_make_vec_env_batches_from_its_threshold_by_default(kind):
    hp = load_hyperparams("ppo", kind)
    for copies, batched in ((AUTO_BATCHED_MIN_COPIES, True), (AUTO_BATCHED_MIN_COPIES - 1, False)):  # vec_env="auto"
        vec_env, normalizer = make_vec_env(hp, seed=0, n_envs=copies)
        inner = normalizer.venv if normalizer is not None else vec_env
        inner = getattr(inner, "venv", inner)  # under VecMonitor
        expected = (BatchedSharedVecEnv if base_kind(kind) in SLOT_KINDS else BatchedViewVecEnv) if batched else (
            SharedPolicyVecEnv if base_kind(kind) in SLOT_KINDS else DummyVecEnv)
        assert isinstance(inner, expected), (copies, type(inner))
        assert inner.num_envs == copies * agent_slots(kind)  # n_envs keeps its meaning: copies
        vec_env.close()
    assert resolve_vec_env("auto", AUTO_BATCHED_MIN_COPIES) == "batched" == resolve_vec_env("batched", 1)
    with pytest.raises(ValueError, match="vec_env"):
        resolve_vec_env("subproc", 8)
