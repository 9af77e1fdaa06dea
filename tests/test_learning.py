"""Learning with SB3: hyperparameter files, the shared learner's vector env, trained policies,
in-process training on tiny budgets, the data-only run directory and loading it safely.

The one end-to-end ``cable-comanip train`` subprocess and the ``compare`` command are in
``test_train_cli.py``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

import cable_comanip_env  # noqa: E402
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS  # noqa: E402
from cable_comanip_env.core.config import load_config  # noqa: E402
from cable_comanip_env.core.params import AGENTS, ConfigError  # noqa: E402
from cable_comanip_env.envs.parallel import CableComanipEnv  # noqa: E402
from cable_comanip_env.learning.convert import convert_run  # noqa: E402
from cable_comanip_env.learning.hyperparams import (  # noqa: E402
    CRITIC_STATE_KINDS,
    ENV_KINDS,
    REWARD_KEYS,
    base_kind,
    entry_from_dict,
    load_hyperparams,
)
from cable_comanip_env.learning.learner_envs import FlooredVecNormalize, make_parallel_env, make_vec_env  # noqa: E402
from cable_comanip_env.learning.normalization import (  # noqa: E402
    COMMAND_COLUMNS,
    FORCE_COLUMNS,
    STD_FLOOR_ABSOLUTE,
    STD_FLOOR_RELATIVE,
    NormalizationStats,
    hidden_columns,
    normalization_std,
    normalize_observations,
    std_floor,
    unnormalize_observations,
)
from cable_comanip_env.learning.policies import LearnedPolicy, load_run  # noqa: E402
from cable_comanip_env.learning.pretrained import pretrained_runs, pretrained_teams  # noqa: E402
from cable_comanip_env.learning.team import load_team  # noqa: E402
from cable_comanip_env.task.observations import observation_layout  # noqa: E402
from cable_comanip_env.tools.robustness import VARIANTS  # noqa: E402
from cable_comanip_env.learning.run_format import best_validation, load_state_dict, selection_key  # noqa: E402
from cable_comanip_env.learning.run_format import copy_run as copy_run_files  # noqa: E402
from cable_comanip_env.tools.compare import run_info  # noqa: E402
from cable_comanip_env.learning.shared import SharedPolicyVecEnv, shared_observation  # noqa: E402
from cable_comanip_env.learning.train import MAX_TRAINING_SEED, VALIDATION_SEEDS, train  # noqa: E402

ALGOS = ("ppo", "sac")
#: (algo, learner) pairs that exist: the centralized-critic learners (mappo) are PPO only (test_mappo.py).
PAIRS = [(algo, kind) for algo in ALGOS for kind in ENV_KINDS
         if algo == "ppo" or base_kind(kind) not in CRITIC_STATE_KINDS]
BUDGET = 64  # SB3 timesteps: one PPO rollout and update (shared: 128, two slots); SAC learns from step 32 on
SHORT = {"task__time_limit": 1.0}  # 50-step episodes
SHORT_CONFIG = load_config("paper_regulation", **SHORT)  # resolved once: envs built from it skip the YAML


@functools.lru_cache(maxsize=None)
def _shipped_entry(algo: str, env_kind: str) -> str:
    return json.dumps(load_hyperparams(algo, env_kind).to_dict())  # read each file once


def tiny_hyperparams(algo: str, env_kind: str):
    """The shipped entry, shrunk so that a run takes a fraction of a second."""
    entry = json.loads(_shipped_entry(algo, env_kind))
    if algo == "ppo":
        entry.update(n_steps=64, batch_size=64, n_epochs=1)
    else:
        entry.update(learning_starts=32, buffer_size=1_000, batch_size=32, train_freq=8, gradient_steps=1)
    return entry_from_dict(algo, env_kind, entry, source="tiny")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """``trained(algo, env_kind)`` -> :class:`TrainResult`, trained in-process once per module."""
    results = {}

    def get(algo: str, env_kind: str):
        if (algo, env_kind) not in results:
            out = tmp_path_factory.mktemp("runs") / f"{algo}-{env_kind}"
            lines = []
            result = train(env_kind, algo, out=out, timesteps=BUDGET, seed=3, overrides=SHORT,
                           hyperparams=tiny_hyperparams(algo, env_kind), progress=False, eval_freq=64,
                           eval_episodes=1, n_envs=1, log=lines.append)
            results[(algo, env_kind)] = (result, lines)
        return results[(algo, env_kind)]

    return get


def assert_same_actions(reference, candidate, seed: int = 10_000, steps: int = 50) -> int:
    """Step one episode with `reference` (a LearnedPolicy); `candidate` must act identically."""
    env = CableComanipEnv(SHORT_CONFIG)
    observations, _ = env.reset(seed=seed)
    act, again = reference.for_env(env), candidate.for_env(env)
    taken = 0
    while env.agents and taken < steps:
        actions, other = act(observations), again(observations)
        assert actions.keys() == other.keys() == set(AGENTS)
        for agent in AGENTS:
            assert np.all(np.isfinite(actions[agent]))
            np.testing.assert_array_equal(other[agent], actions[agent], err_msg=f"step {taken}, {agent}")
        observations, *_ = env.step(actions)
        taken += 1
    env.close()
    return taken


class _Marker:
    """Pickles to a payload that, when unpickled, creates `path` (and returns a harmless object)."""

    def __init__(self, path: Path):
        self.path = str(path)

    def __reduce__(self):
        code = f"__import__('pathlib').Path({self.path!r}).touch() or __import__('types').SimpleNamespace()"
        return (eval, (code,))


def copy_run(result, destination: Path) -> Path:
    shutil.copytree(result.run_dir, destination)
    return destination


# ---------------------------------------------------------------------------- hyperparameters
@pytest.mark.parametrize("algo, env_kind", PAIRS)
def test_shipped_hyperparameters_load(algo, env_kind):
    hyperparams = load_hyperparams(algo, env_kind)
    assert hyperparams.n_timesteps > 0 and hyperparams.n_envs > 0
    assert 0 < hyperparams.gamma <= 1
    assert set(hyperparams.reward) <= set(REWARD_KEYS)
    # The entry round-trips through what a run writes to train.yaml.
    again = entry_from_dict(algo, env_kind, hyperparams.to_dict())
    assert again.to_dict() == hyperparams.to_dict()


@pytest.mark.parametrize("entry, message", [
    ({"n_step": 128}, "unknown key 'n_step'; did you mean 'n_steps'"),
    ({"seed": 3}, "'seed' is set by `cable-comanip train`"),
    ({"n_envs": 0}, "n_envs=0 must be a whole number in 1..1,024"),
    ({"n_timesteps": 1.5}, "whole number"),
    ({"normalize": "yes"}, "normalize must be"),
    ({"policy_kwargs": {"activation_fn": "sigmoid"}}, "activation_fn"),
    ({"reward": {"potential_shapng": {}}}, "'potential_shapng'; did you mean 'potential_shaping'"),
    ({"reward": {"potential_shaping": {"gamma": 0.9}}}, "algorithm's gamma"),
    ({"gamma": 1.5}, r"gamma=1.5 must be a number in \(0, 1\]"),
    ({"gamma": "high"}, r"gamma='high' must be a number"),
    ({"n_envs": True}, "n_envs=True is not a number"),
    ({"n_timesteps": float("inf")}, "n_timesteps=inf must be a whole number"),
    ({"n_timesteps": 10 ** 400}, r"n_timesteps=<int of 1329 bits> must be a whole number in 1\.\.1,000,000,000,000"),
    ({"n_envs": 5_000}, r"n_envs=5000 must be a whole number in 1\.\.1,024"),
    ({"normalize": "x" * 5_000}, r"normalize must be .*got 'x+\.\.\.x+'$"),
    ({"eval": {"every": 10}}, "unknown eval key"),
    ({"stagger_starts": "yes"}, "stagger_starts='yes' must be true or false"),
    ({"learning_rate": "lin_x"}, r"learning_rate='lin_x': expected a number or a linear schedule 'lin_<initial>'"),
    ({"learning_rate": "lin_-3e-4"}, "positive initial value"),
    ({"learning_rate": "lin_inf"}, "positive initial value"),
    ({"learning_rate": "lin_0"}, "positive initial value"),
    ({"learning_rate": "cos_3e-4"}, "linear schedule"),
    ({"clip_range": "lin_"}, r"clip_range='lin_'"),
    ({"stagger_starts": 1}, "stagger_starts=1 must be true or false"),
])
def test_bad_hyperparameters_are_refused_with_the_key_named(entry, message):
    with pytest.raises(ConfigError, match=message):
        entry_from_dict("ppo", "slave-only", entry)


def test_a_linear_schedule_decays_to_zero_over_the_budget(tmp_path):
    entry = entry_from_dict("ppo", "slave-only", {"learning_rate": "lin_3.0e-4", "clip_range": "lin_0.2",
                                                  "n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1})
    assert entry.to_dict()["learning_rate"] == "lin_3.0e-4"  # train.yaml keeps what the file says
    schedule = entry.sb3_algo_kwargs()["learning_rate"]
    assert [schedule(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([3e-4, 1.5e-4, 0.0])
    assert entry.sb3_algo_kwargs()["clip_range"](0.25) == pytest.approx(0.05)
    assert entry_from_dict("ppo", "slave-only", {"learning_rate": 1e-4}).sb3_algo_kwargs()["learning_rate"] == 1e-4
    # a training applies it: SB3 sets the rate before each update from the timesteps done, so the
    # two updates of a 64-step budget run at 1.5e-4 (32 done) and 0 (64 done)
    result = train("slave-only", out=tmp_path / "run", timesteps=64, hyperparams=entry, overrides=SHORT,
                   progress=False, eval_freq=0, log=lambda line: None)
    assert result.model.lr_schedule(0.5) == pytest.approx(1.5e-4)
    assert result.model.policy.optimizer.param_groups[0]["lr"] == 0.0
    assert yaml.safe_load((tmp_path / "run" / "train.yaml").read_text())["hyperparams"]["learning_rate"] == "lin_3.0e-4"


def test_stagger_starts_trains_on_the_batched_env():
    entry = entry_from_dict("ppo", "shared", {"n_envs": 4, "stagger_starts": True, "n_steps": 8, "batch_size": 16})
    assert entry.to_dict()["stagger_starts"] is True
    assert entry_from_dict("ppo", "shared", entry.to_dict()).stagger_starts
    assert "stagger_starts" not in entry_from_dict("ppo", "shared", {}).to_dict()  # earlier runs' train.yaml
    vec_env, _ = make_vec_env(entry, SHORT_CONFIG)  # auto batches it, below its threshold too
    assert vec_env.get_attr("stagger_starts") == [True] * 8 and vec_env.get_attr("backend")[0] == "mujoco.batch"
    vec_env.reset()
    # SB3's view of it: copy 0's first episode (50 steps) is truncated after 13 steps, as a time limit
    for step in range(1, 14):
        _, _, dones, infos = vec_env.step(np.zeros((8, 3), np.float32))
        assert dones.tolist() == [step == 13] * 2 + [False] * 6
    assert infos[0]["TimeLimit.truncated"] and infos[1]["TimeLimit.truncated"]
    vec_env.close()
    with pytest.raises(ConfigError, match="stagger_starts runs on the batched env"):
        make_vec_env(entry, SHORT_CONFIG, vec_env="dummy")
    with pytest.raises(ConfigError, match="stagger_starts needs the batched env, but the communication channel"):
        make_vec_env(entry_from_dict("ppo", "shared", {"stagger_starts": True, "communication_delay": 2}),
                     SHORT_CONFIG)


def test_unknown_learner_and_algo():
    with pytest.raises(ConfigError, match="unknown learner"):
        load_hyperparams("ppo", "slave")
    with pytest.raises(ConfigError, match="unknown algo"):
        load_hyperparams("dqn", "slave-only")


# ---------------------------------------------------------------------------- shared learner
def test_shared_observation_pads_and_tags():
    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=0)
    size = env.observation_space("master").shape[0]
    master = shared_observation(observations["master"], "master", size)
    slave = shared_observation(observations["slave"], "slave", size)
    assert master.shape == slave.shape == (size + 2,)
    np.testing.assert_array_equal(master[:size], observations["master"])
    np.testing.assert_array_equal(slave[:15], observations["slave"])
    np.testing.assert_array_equal(slave[15:size], 0.0)
    np.testing.assert_array_equal(master[size:], [1.0, 0.0])
    np.testing.assert_array_equal(slave[size:], [0.0, 1.0])


def test_shared_vec_env_matches_the_parallel_env_step_for_step():
    """Slots (2i, 2i+1) are copy i's master and slave, fed only their own observations; the
    vector env auto-resets with terminal_observation and TimeLimit.truncated."""
    make = lambda: cable_comanip_env.parallel_env(time_limit=0.2)  # noqa: E731
    vec = SharedPolicyVecEnv([make, make])
    reference = [make(), make()]
    vec.seed(7)
    obs = vec.reset()
    size = 18
    for i, env in enumerate(reference):
        observations, _ = env.reset(seed=7 + 2 * i)
        for k, agent in enumerate(AGENTS):
            np.testing.assert_array_equal(obs[2 * i + k], shared_observation(observations[agent], agent, size))
    assert vec.observation_space.contains(obs[0]) and vec.num_envs == 4
    rng = np.random.default_rng(0)
    for step in range(1, 11):
        actions = rng.uniform(-0.05, 0.05, (4, 3)).astype(np.float32)
        obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(reference):
            observations, ref_rewards, _, truncations, ref_infos = env.step(
                {agent: actions[2 * i + k] for k, agent in enumerate(AGENTS)})
            for k, agent in enumerate(AGENTS):
                slot = 2 * i + k
                assert rewards[slot] == np.float32(ref_rewards[agent])
                assert infos[slot]["cable_tension"] == ref_infos[agent]["cable_tension"]
                expected = shared_observation(observations[agent], agent, size)
                if step < 10:
                    np.testing.assert_array_equal(obs[slot], expected)
                    assert not dones[slot]
                else:  # time limit: done, truncated, the last observation kept, a fresh start returned
                    assert dones[slot] and infos[slot]["TimeLimit.truncated"]
                    np.testing.assert_array_equal(infos[slot]["terminal_observation"], expected)
                    assert not np.array_equal(obs[slot], expected)
    assert vec.get_attr("max_episode_steps") == [10] * 4
    vec.close()


def test_sb3_seed_and_learn_work_on_the_shared_vec_env():
    """PPO(seed=...) seeds it (SuperSuit's vector env fails there); two runs agree exactly."""
    from stable_baselines3 import PPO

    def run():
        vec, _ = make_vec_env(load_hyperparams("ppo", "shared"), overrides={"time_limit": 1.0}, seed=3, n_envs=1)
        model = PPO("MlpPolicy", vec, seed=3, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
        model.learn(128)
        return model.policy.state_dict()["action_net.weight"].numpy().copy()

    np.testing.assert_array_equal(run(), run())


# ---------------------------------------------------------------------------- learned policies
class _Echo:
    """A stand-in model: predict returns the first 3 (normalised) observation values."""

    def __init__(self, size):
        from gymnasium import spaces

        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.seen = []

    def predict(self, batch, deterministic=True):
        assert deterministic
        self.seen.append(batch.copy())
        return np.clip(batch[:, :3], -1, 1), None


def test_learned_policy_feeds_each_kind_what_it_was_trained_on():
    from baselines import AdmittancePolicy

    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=1)
    baseline = AdmittancePolicy(env).act(observations)

    slave_model = _Echo(15)
    actions = LearnedPolicy(slave_model, "slave-only").for_env(env)(observations)
    np.testing.assert_array_equal(slave_model.seen[0][0], observations["slave"])
    np.testing.assert_array_equal(actions["master"], baseline["master"])
    np.testing.assert_array_equal(actions["slave"], np.clip(observations["slave"][:3], -1, 1))

    shared_model = _Echo(20)
    LearnedPolicy(shared_model, "shared").for_env(env)(observations)
    np.testing.assert_array_equal(shared_model.seen[0][1], shared_observation(observations["slave"], "slave", 18))

    central_model = _Echo(39)
    LearnedPolicy(central_model, "centralized").for_env(env)(observations)
    np.testing.assert_allclose(central_model.seen[0][0], env.state())

    with pytest.raises(ValueError, match="shape"):
        LearnedPolicy(_Echo(18), "slave-only").for_env(env)
    with pytest.raises(ConfigError, match="unknown learner"):
        LearnedPolicy(_Echo(15), "slave")


def test_reward_wrappers_from_a_hyperparameter_entry_keep_the_metrics():
    reward = load_hyperparams("ppo", "slave-only").reward
    wrapped = make_parallel_env(reward=reward, gamma=0.99)
    plain = cable_comanip_env.parallel_env()
    actions = {a: np.full(3, 0.02, np.float32) for a in AGENTS}
    wrapped.reset(seed=5)
    plain.reset(seed=5)
    for _ in range(20):
        _, rewards, _, _, infos = wrapped.step(actions)
        _, _, _, _, plain_infos = plain.step(actions)
        for agent in AGENTS:
            assert infos[agent]["load_position_error"] == plain_infos[agent]["load_position_error"]
            assert rewards[agent] == sum(infos[agent]["reward_components"].values())
            assert set(infos[agent]["reward_components"]) >= {"position", "shaping", "termination_penalty"}


# ---------------------------------------------------------------------------- training, in-process
@pytest.mark.parametrize("algo, env_kind", PAIRS)
def test_train_writes_a_data_only_run_that_reloads_and_acts_as_the_trained_model(trained, algo, env_kind):
    result, lines = trained(algo, env_kind)
    out = result.run_dir
    assert any(line.startswith("eval @") for line in lines) and lines[-1].startswith("done:")
    for name in ("policy.pt", "normalization.json", "config.yaml", "train.yaml", "metadata.json",
                 "best/policy.pt", "best/normalization.json"):
        assert (out / name).is_file(), name
    assert not [p.name for p in out.rglob("*") if p.suffix in (".pkl", ".zip")]  # no pickles written
    settings = yaml.safe_load((out / "train.yaml").read_text())
    assert (settings["env"], settings["algo"], settings["seed"]) == (env_kind, algo, 3)
    assert settings["overrides"] == SHORT
    reloaded = entry_from_dict(algo, env_kind, settings["hyperparams"])
    assert reloaded.to_dict() == tiny_hyperparams(algo, env_kind).to_dict()
    # config.yaml is the exact config trained on.
    assert load_config(out / "config.yaml") == SHORT_CONFIG
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["run_format"] == 1 and "git_commit" in meta
    assert meta["versions"]["stable-baselines3"] and meta["versions"]["torch"]
    assert meta["versions"]["numba"]  # it compiles the task's numbers
    # The machine type training repeats on: torch's CPU kernels' instruction set names it.
    assert meta["machine"]["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert meta["machine"]["cpu"] and meta["machine"]["platform"]
    assert meta["timesteps"] == result.timesteps >= BUDGET
    assert meta["env_steps"] == meta["timesteps"] // (2 if base_kind(env_kind) in ("shared", "mappo") else 1)
    assert meta["evaluations"] == result.evaluations and meta["evaluations"][-1]["timesteps"] == result.timesteps

    run = load_run(out)
    assert (run.env_kind, run.algo, run.run_format) == (env_kind, algo, "data")
    model = result.model
    in_memory = LearnedPolicy(model, env_kind, model.get_vec_normalize_env())
    assert assert_same_actions(in_memory, run.policy, steps=20) == 20
    stats = run.policy.normalizer
    np.testing.assert_array_equal(stats.obs_mean, model.get_vec_normalize_env().obs_rms.mean)
    best = load_run(out / "best")  # its train.yaml and config.yaml are the run's
    assert best.env_kind == env_kind and best.settings == run.settings
    assert assert_same_actions(best.policy, best.policy, steps=5) == 5


def _weights_and_history(run_dir: Path):
    state = load_state_dict(run_dir / "policy.pt")
    normalization = json.loads((run_dir / "normalization.json").read_text())
    evaluations = json.loads((run_dir / "metadata.json").read_text())["evaluations"]
    # the wall time of each evaluation is the machine's, not the run's: everything else repeats
    return state, normalization, [{k: v for k, v in e.items() if k != "wall_seconds"} for e in evaluations]


@pytest.mark.parametrize("env_kind, n_envs, vec_env", [("slave-only", 2, "dummy"), ("shared", 2, "batched")])
def test_a_run_is_repeatable_bit_for_bit_from_its_seed(tmp_path, env_kind, n_envs, vec_env):
    """What makes a shipped run reproducible from its commit: the same seed, settings and code give the
    same weights, normalisation statistics and validation history to the last bit; another seed does not."""
    def run(name: str, seed: int):
        out = tmp_path / name
        train(env_kind, "ppo", out=out, timesteps=2 * BUDGET * n_envs, seed=seed, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", env_kind), progress=False, eval_freq=BUDGET * n_envs,
              eval_episodes=1, n_envs=n_envs, vec_env=vec_env, log=lambda line: None)
        return _weights_and_history(out)

    first, again, other = run("first", 4), run("again", 4), run("other", 5)
    assert first[0].keys() == again[0].keys()
    for name, tensor in first[0].items():
        assert torch.equal(tensor, again[0][name]), name
    assert first[1] == again[1] and first[2] == again[2]
    assert any(not torch.equal(tensor, other[0][name]) for name, tensor in first[0].items())


@pytest.mark.parametrize("env_kind", ["shared", "slave-only"])
def test_training_on_the_batched_env_equals_training_on_single_envs_bit_for_bit(tmp_path, env_kind):
    """The batched env's SB3 adapter is exact under learning, not only step by step: PPO trained on
    it gives the weights, normalisation statistics and validation history of the same training on
    the loop of single envs, to the last bit, over updates that span the copies' episode ends
    (50-step episodes, time-limit truncations bootstrapped from ``terminal_observation``)."""
    def run(vec_env: str):
        out = tmp_path / vec_env
        train(env_kind, "ppo", out=out, timesteps=8 * BUDGET * 2, seed=6, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", env_kind), progress=False, eval_freq=4 * BUDGET * 2,
              eval_episodes=1, n_envs=2, vec_env=vec_env, log=lambda line: None)
        assert json.loads((out / "metadata.json").read_text())["vec_env"] == vec_env
        return _weights_and_history(out)

    dummy, batched = run("dummy"), run("batched")
    assert dummy[0].keys() == batched[0].keys()
    for name, tensor in dummy[0].items():
        assert torch.equal(tensor, batched[0][name]), name
    assert dummy[1] == batched[1]
    assert len(dummy[2]) >= 2 and dummy[2] == batched[2]


def test_a_copied_best_policy_says_which_validation_chose_it(trained, tmp_path):
    """Shipping a run's ``best/`` as a run of its own (run_format.copy_run): the copy acts as ``best/``,
    its metadata names the checkpoint and its validation (the selection training made, replayed), and
    compare labels and groups it as the ``best`` checkpoint."""
    result, _ = trained("ppo", "slave-only")
    copy_run_files(result.run_dir / "best", tmp_path / "shipped-best")
    copy_run_files(result.run_dir, tmp_path / "shipped-final")
    best_meta = json.loads((tmp_path / "shipped-best" / "metadata.json").read_text())
    final_meta = json.loads((tmp_path / "shipped-final" / "metadata.json").read_text())
    task = SHORT_CONFIG.task
    chosen = best_validation(result.evaluations, task.success_position_tolerance, task.success_attitude_tolerance)
    assert best_meta["checkpoint"] == {"name": "best", "copied_from": str(result.run_dir),
                                       "timesteps": chosen["timesteps"]}
    assert final_meta["checkpoint"]["name"] == "final" and final_meta["checkpoint"]["timesteps"] == result.timesteps
    assert {k: v for k, v in best_meta.items() if k != "checkpoint"} == json.loads(
        (result.run_dir / "metadata.json").read_text())
    assert assert_same_actions(load_run(result.run_dir / "best").policy, load_run(tmp_path / "shipped-best").policy,
                               steps=10) == 10
    settings = load_run(tmp_path / "shipped-best").settings
    assert run_info(settings, tmp_path / "shipped-best").checkpoint == "best"
    assert run_info(settings, tmp_path / "shipped-final").checkpoint == "final"
    same_key = run_info(settings, result.run_dir / "best").group_key
    assert run_info(settings, tmp_path / "shipped-best").group_key == same_key
    copy_run_files(tmp_path / "shipped-best", tmp_path / "copy-of-copy")  # keeps the first record
    again = json.loads((tmp_path / "copy-of-copy" / "metadata.json").read_text())
    assert again["checkpoint"] == best_meta["checkpoint"]
    with pytest.raises(FileExistsError):
        copy_run_files(result.run_dir / "best", tmp_path / "shipped-best")


def test_the_best_validation_is_the_first_strict_improvement():
    records = [{"timesteps": 1, "success_rate": 0.0, "median_final_position_error": 0.1,
                "median_final_attitude_error": float("nan")},
               {"timesteps": 2, "success_rate": 0.0, "median_final_position_error": 0.1,
                "median_final_attitude_error": 0.1},
               {"timesteps": 3, "success_rate": 0.2, "median_final_position_error": 0.5,
                "median_final_attitude_error": 0.5},
               {"timesteps": 4, "success_rate": 0.2, "median_final_position_error": 0.5,
                "median_final_attitude_error": 0.5}]
    assert best_validation(records, 0.01, 0.02)["timesteps"] == 3
    assert best_validation([], 0.01, 0.02) is None
    assert selection_key(records[0], 0.01, 0.02) == (0.0, -math.inf)


def test_training_validation_and_held_out_seeds_never_overlap():
    assert MAX_TRAINING_SEED < VALIDATION_SEEDS[0] and VALIDATION_SEEDS[-1] < FIRST_HELD_OUT_SEED
    assert HELD_OUT_SEEDS[0] >= FIRST_HELD_OUT_SEED


def test_train_refuses_a_directory_that_already_holds_a_run(trained):
    result, _ = trained("ppo", "slave-only")
    with pytest.raises(FileExistsError, match="policy.pt exists"):
        train("slave-only", out=result.run_dir, timesteps=64, hyperparams=tiny_hyperparams("ppo", "slave-only"))
    old = result.run_dir.parent / "old-run"
    old.mkdir()
    (old / "model.zip").write_bytes(b"")
    with pytest.raises(FileExistsError, match="model.zip exists"):
        train("slave-only", out=old, timesteps=64, hyperparams=tiny_hyperparams("ppo", "slave-only"))


@pytest.mark.parametrize("kwargs, message", [
    ({"seed": 4_500}, "validation seeds"),
    ({"timesteps": 0}, r"timesteps=0 must be a whole number in 1\.\."),
    ({"timesteps": 10 ** 13}, r"timesteps=10000000000000 must be a whole number in 1\.\.1,000,000,000,000"),
    ({"eval_episodes": 0}, r"eval_episodes=0 must be a whole number in 1\.\.100"),
    ({"eval_freq": -1}, r"eval_freq=-1 must be a whole number in 0\.\."),
    ({"n_envs": 2_000}, r"n_envs=2000 must be a whole number in 1\.\.1,024"),
    ({"overrides": {"internal_forc": 1.0}}, "internal_forc"),
    ({"seed": 4_000, "n_envs": 1_001}, "validation seeds"),  # copy 1000 would reset with seed 5000
    ({"seed": 4_000, "n_envs": 501, "env_kind": "shared"}, "validation seeds"),  # two slots per copy
])
def test_train_refuses_bad_arguments_before_writing_anything(tmp_path, kwargs, message):
    out = tmp_path / "run"
    kwargs = dict(kwargs)  # the parameter is shared between runs: never edit it
    env_kind = kwargs.pop("env_kind", "slave-only")
    with pytest.raises(ValueError, match=message):
        train(env_kind, out=out, hyperparams=tiny_hyperparams("ppo", env_kind), progress=False,
              log=lambda line: None, **kwargs)
    assert not out.exists()


# ---------------------------------------------------------------------------- loading safely
def test_an_old_format_run_is_refused_without_unpickling(trained, tmp_path):
    """model.zip / vecnormalize.pkl without policy.pt: refused unless trust=True; the crafted
    pickle only runs (creates its marker) when trusted, so the refusal really skipped it."""
    result, _ = trained("ppo", "slave-only")
    old = tmp_path / "old"
    old.mkdir()
    for name in ("train.yaml", "config.yaml", "metadata.json"):
        shutil.copy(result.run_dir / name, old / name)
    result.model.save(old / "model.zip")
    marker = tmp_path / "marker"
    (old / "vecnormalize.pkl").write_bytes(pickle.dumps(_Marker(marker)))
    with pytest.raises(ValueError, match="old-format run directory.*unpickling.*trust=True.*--trust"):
        load_run(old)
    with pytest.raises(ValueError, match="old-format"):
        load_run(old, trust=False)
    assert not marker.exists()
    with pytest.raises(ValueError, match="holds a SimpleNamespace, not a VecNormalize"):
        load_run(old, trust=True)  # the old way, as asked: it unpickles (and then checks what it got)
    assert marker.exists()


def test_a_data_only_run_ignores_stray_pickles(trained, tmp_path):
    result, _ = trained("ppo", "shared")
    run_dir = copy_run(result, tmp_path / "run")
    marker = tmp_path / "marker"
    for name in ("vecnormalize.pkl", "model.zip", "best/vecnormalize.pkl"):
        (run_dir / name).write_bytes(pickle.dumps(_Marker(marker)))
    run = load_run(run_dir)
    load_run(run_dir / "best")
    assert not marker.exists()
    model = result.model
    assert_same_actions(LearnedPolicy(model, "shared", model.get_vec_normalize_env()), run.policy, steps=10)


def test_a_crafted_policy_file_is_refused_without_running_it(trained, tmp_path):
    result, _ = trained("ppo", "slave-only")
    run_dir = copy_run(result, tmp_path / "run")
    marker = tmp_path / "marker"
    torch.save({"weights": _Marker(marker)}, run_dir / "policy.pt")
    with pytest.raises(ValueError, match="not a data-only weights file"):
        load_run(run_dir)
    assert not marker.exists()
    torch.load(run_dir / "policy.pt", weights_only=False)  # the file is live: unrestricted loading runs it
    assert marker.exists()


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize("edit, error, message", [
    (lambda d: d["obs_rms"].update(var=[-1.0] * len(d["obs_rms"]["var"])), ValueError, "obs_rms.var must be >= 0"),
    (lambda d: d["obs_rms"].update(mean=d["obs_rms"]["mean"][:-1]), ValueError, "equally long"),
    (lambda d: d.update(clip_obs=0.0), ValueError, "clip_obs=0.0 must be > 0"),
    (lambda d: d.pop("epsilon"), ValueError, "epsilon must be a finite number"),
    (lambda d: d.update(norm_obs="yes"), ValueError, "norm_obs must be true or false"),
    (lambda d: d.update(format=5), ValueError, "format=5"),
    (lambda d: d.pop("force_error"), ValueError, "force_error is missing"),
    (lambda d: (d.pop("hidden"), d.update(format=2)), ValueError, "force_error is not a key of format 2"),
    (lambda d: d.pop("hidden"), ValueError, "hidden is missing"),
    (lambda d: d.update(format=3), ValueError, "hidden is not a key of format 3"),
    (lambda d: d.update(hidden={"blocks": ["forcing_input"], "columns": [12, 13, 14]}), ValueError,
     r"hidden.columns=\[12, 13, 14\]; this version's observation layout has those blocks at \[9, 10, 11\]"),
    (lambda d: d.update(hidden={"blocks": ["target"], "columns": [9]}), ValueError, "unknown block 'target'"),
    (lambda d: d.update(hidden={"blocks": [], "columns": []}), ValueError, "must name a block"),
    (lambda d: d.update(hidden={"blocks": ["velocity"]}), ValueError, "exactly blocks and columns"),
    (lambda d: d.update(hidden=["velocity"]), ValueError, "hidden must be null or an object"),
    (lambda d: d.update(force_error={"scale": 0.2, "measured": [6, 7, 8], "command": [9, 10, 11]}), ValueError,
     r"force_error.command=\[9, 10, 11\]; this version's observation layout has it at \[12, 13, 14\]"),
    (lambda d: d.update(force_error={"scale": 0.0, "measured": [6, 7, 8], "command": [12, 13, 14]}), ValueError,
     "force_error.scale must be > 0"),
    (lambda d: d.update(force_error={"scale": -0.2, "measured": [6, 7, 8], "command": [12, 13, 14]}), ValueError,
     r"force_error.scale=-0.2 must be >= 0"),
    (lambda d: d.update(force_error={"scale": "0.2", "measured": [6, 7, 8], "command": [12, 13, 14]}), ValueError,
     "force_error.scale must be a finite number"),
    (lambda d: d.update(force_error={"scale": 0.2}), ValueError, "exactly scale, measured and command"),
    (lambda d: d.update(force_error=0.2), ValueError, "force_error must be null or an object"),
    (lambda d: d.update(std_floor_relative=-0.1), ValueError, "std_floor_relative=-0.1 must be >= 0"),
    (lambda d: d.pop("std_floor_absolute"), ValueError, "std_floor_absolute must be a finite number"),
    (lambda d: d.update(format=1), ValueError, "std_floor_relative is not a key of format 1"),
])
def test_invalid_normalization_files_name_the_key(trained, tmp_path, edit, error, message):
    result, _ = trained("ppo", "slave-only")
    run_dir = copy_run(result, tmp_path / "run")
    _edit_json(run_dir / "normalization.json", edit)
    with pytest.raises(error, match=message):
        load_run(run_dir)


def test_nan_in_a_normalization_file_is_refused(trained, tmp_path):
    result, _ = trained("ppo", "slave-only")
    run_dir = copy_run(result, tmp_path / "run")
    path = run_dir / "normalization.json"
    path.write_text(path.read_text().replace('"count"', '"count": NaN, "ignored"', 1))
    with pytest.raises(ValueError, match="count must be a finite number"):
        load_run(run_dir)


def test_missing_or_mismatched_files_are_clear_errors(trained, tmp_path):
    result, _ = trained("ppo", "slave-only")
    with pytest.raises(FileNotFoundError, match="not a training run directory: policy.pt is missing"):
        load_run(tmp_path)
    run_dir = copy_run(result, tmp_path / "run")
    (run_dir / "normalization.json").unlink()
    with pytest.raises(FileNotFoundError, match="normalization.json is missing"):
        load_run(run_dir)
    run_dir = copy_run(result, tmp_path / "arch")
    settings = yaml.safe_load((run_dir / "train.yaml").read_text())
    settings["hyperparams"]["policy_kwargs"]["net_arch"] = [32, 32]
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings))
    with pytest.raises(ValueError, match="do not fit the architecture"):
        load_run(run_dir)
    settings["hyperparams"]["policy_kwargs"]["net_arch"] = [64, 64]
    settings["hyperparams"]["n_stepz"] = 64
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings))
    with pytest.raises(ConfigError, match="unknown key 'n_stepz'"):
        load_run(run_dir)
    run_dir = copy_run(result, tmp_path / "nan")
    state = torch.load(run_dir / "policy.pt", weights_only=True)
    name = next(iter(state))
    state[name] = torch.full_like(state[name], float("nan"))
    torch.save(state, run_dir / "policy.pt")
    with pytest.raises(ValueError, match="non-finite values"):
        load_run(run_dir)


def test_normalization_stats_apply_exactly_as_vec_normalize(trained):
    result, _ = trained("sac", "centralized")
    vec_normalize = result.model.get_vec_normalize_env()
    stats = NormalizationStats.from_vec_normalize(vec_normalize)
    again = NormalizationStats.from_dict(json.loads(json.dumps(stats.to_dict())))
    np.testing.assert_array_equal(again.obs_var, vec_normalize.obs_rms.var)  # JSON keeps float64 exactly
    batch = np.random.default_rng(0).normal(0.0, 3.0, (16, stats.obs_mean.size)).astype(np.float32)
    np.testing.assert_array_equal(again.normalize_obs(batch), vec_normalize.normalize_obs(batch))
    assert again.normalize_obs(batch).dtype == np.float32


def _old_format_run(result, old, pickled):
    """A run directory in the old (pickled) format: `result`'s settings, and its model as SB3's
    model.zip and vecnormalize.pkl in each of the subdirectories `pickled` ("" the run itself);
    best/ exists either way."""
    (old / "best").mkdir(parents=True)
    for name in ("train.yaml", "config.yaml", "metadata.json"):
        shutil.copy(result.run_dir / name, old / name)
    for directory in (old / sub for sub in pickled):
        result.model.save(directory / "model.zip")
        result.model.get_vec_normalize_env().save(str(directory / "vecnormalize.pkl"))
    return old


def test_convert_makes_an_old_run_data_only_and_it_acts_the_same(trained, tmp_path):
    result, _ = trained("sac", "slave-only")
    old = _old_format_run(result, tmp_path / "old", ("", "best"))
    record = convert_run(old, remove_old=True, check_steps=20)
    assert record["checked_env_steps"] == {"run": 20, "best": 20}
    assert set(record["from"]["run"]) == {"model.zip", "vecnormalize.pkl"}
    assert not list(old.rglob("*.pkl")) and not list(old.rglob("*.zip"))
    meta = json.loads((old / "metadata.json").read_text())
    assert meta["run_format"] == 1 and meta["converted"]["from"] == record["from"]
    assert meta["timesteps"] == result.timesteps  # the training record is kept
    model = result.model
    in_memory = LearnedPolicy(model, "slave-only", model.get_vec_normalize_env())
    for directory in (old, old / "best"):
        assert_same_actions(in_memory, load_run(directory).policy, steps=20)
    with pytest.raises(ValueError, match="nothing to convert"):
        convert_run(old)


def test_convert_is_all_or_nothing(trained, tmp_path):
    """best/ failing to load leaves the run exactly as it was: no half-converted directory."""
    result, _ = trained("ppo", "slave-only")
    old = _old_format_run(result, tmp_path / "old", ("",))
    (old / "best" / "model.zip").write_bytes(b"not a zip archive")
    before = {p.relative_to(old): p.read_bytes() for p in old.rglob("*") if p.is_file()}
    with pytest.raises(ValueError, match="zip"):  # SB3 on the broken archive
        convert_run(old, remove_old=True, check_steps=5)
    assert {p.relative_to(old): p.read_bytes() for p in old.rglob("*") if p.is_file()} == before


# ---------------------------------------------------------------------------- shipped runs
def test_pretrained_runs_are_data_only_small_and_act():
    runs = pretrained_runs()
    assert {load_run(path).env_kind for path in runs} >= {"slave-only", "shared"}
    for path in runs:
        files = [f for f in path.rglob("*") if f.is_file()]
        assert sum(f.stat().st_size for f in files) < 1_000_000  # bytes
        assert {f.name for f in files} == {"policy.pt", "normalization.json", "config.yaml", "train.yaml",
                                           "metadata.json"}
        meta = json.loads((path / "metadata.json").read_text())
        assert meta["git_commit"] and meta["versions"]["stable-baselines3"] and meta["run_format"] == 1
        if "converted" in meta:  # the first three runs, written as pickles and converted
            assert set(meta["converted"]["from"]["run"]) == {"model.zip", "vecnormalize.pkl"}
        else:  # trained in the data-only format, from a committed tree
            assert not meta["git_commit"].endswith("+dirty") and meta["run_format"] == 1
        settings = yaml.safe_load((path / "train.yaml").read_text())
        assert settings["scenario"] == "paper_regulation" and settings["seed"] < 5_000
        run = load_run(path)
        assert_same_actions(run.policy, run.policy, steps=3)


# ---------------------------------------------------------------------------- the standard-deviation floor
def _constant_in_training_stats(**floor) -> NormalizationStats:
    """Statistics as VecNormalize leaves them after 1e6 samples: entry 0 varied (mean 1.5 m, std
    0.2 m), entry 1 was the constant 4.0 N (its running variance ~1e-9, as a command's is)."""
    return NormalizationStats(obs_mean=np.array([1.5, 4.0]), obs_var=np.array([0.04, 1.6e-9]), obs_count=1e6,
                              ret_mean=0.0, ret_var=1.0, ret_count=1.0, norm_obs=True, norm_reward=True,
                              clip_obs=10.0, clip_reward=10.0, epsilon=1e-8, gamma=0.99, **floor)


def test_the_floor_keeps_a_changed_constant_input_off_the_clip():
    stats = _constant_in_training_stats()
    np.testing.assert_allclose(stats.floor(), [max(0.04 * 1.5, 0.01), 0.04 * 4.0])  # max(0.04 |mean|, 0.01)
    np.testing.assert_allclose(std_floor(np.array([0.0, -2.0]), 0.1, 0.5), [0.5, 0.5])
    observations = np.array([[1.7, 4.0 * 1.2]])  # the constant command 20 % larger
    normalized = stats.normalize_obs(observations)
    # entry 0: SB3's formula to the bit (its spread 0.2 m is above its floor 0.06 m)
    assert normalized[0, 0] == np.float32((1.7 - 1.5) / np.sqrt(0.04 + 1e-8))
    # entry 1: 0.8 N / (0.04 * 4 N) = 5 normalised units, not 0.8 / sqrt(1.6e-9 + 1e-8) ~ 8e3 clipped to 10
    assert normalized[0, 1] == pytest.approx(0.8 / 0.16, rel=1e-6)
    old = dataclasses.replace(stats, std_floor_relative=0.0, std_floor_absolute=0.0)  # SB3's formula
    assert old.normalize_obs(observations)[0, 1] == 10.0
    # the default floor of an entry that varies less than 1 % of its magnitude: the floor
    assert normalization_std(np.array([100.0]), np.array([0.25]), 1e-8)[0] == pytest.approx(4.0)


def test_format_1_to_3_files_read_and_format_4_round_trips():
    stats = _constant_in_training_stats(std_floor_relative=0.1, std_floor_absolute=0.02)
    data = stats.to_dict()
    assert data["format"] == 4 and data["std_floor_relative"] == 0.1 and data["std_floor_absolute"] == 0.02
    assert data["force_error"] is None and data["hidden"] is None
    again = NormalizationStats.from_dict(json.loads(json.dumps(data)))
    assert (again.std_floor_relative, again.std_floor_absolute, again.force_error_scale) == (0.1, 0.02, 0.0)
    three = {key: value for key, value in data.items() if key != "hidden"}
    three["format"] = 3  # before the hidden inputs: read with every input seen
    assert NormalizationStats.from_dict(three).to_dict() == again.to_dict()
    two = {key: value for key, value in three.items() if key != "force_error"}
    two["format"] = 2  # before the force-error input: read without it
    assert NormalizationStats.from_dict(two).to_dict() == again.to_dict()
    old = {key: value for key, value in two.items() if not key.startswith("std_floor")}
    old["format"] = 1
    read = NormalizationStats.from_dict(old)
    assert (read.std_floor_relative, read.std_floor_absolute) == (STD_FLOOR_RELATIVE, STD_FLOOR_ABSOLUTE)


def test_training_normalises_with_the_same_floored_formula():
    """FlooredVecNormalize (training) and NormalizationStats (a loaded run) give the same inputs; the
    slave's commands, constant in training, are divided by their floor."""
    hyperparams = tiny_hyperparams("ppo", "slave-only")
    vec_env, normalizer = make_vec_env(hyperparams, overrides=SHORT, n_envs=2, vec_env="dummy")
    assert isinstance(normalizer, FlooredVecNormalize)
    vec_env.reset()
    for _ in range(20):
        vec_env.step(np.zeros((2,) + vec_env.action_space.shape, np.float32))
    stats = NormalizationStats.from_vec_normalize(normalizer)
    assert (stats.std_floor_relative, stats.std_floor_absolute) == (STD_FLOOR_RELATIVE, STD_FLOOR_ABSOLUTE)
    commands = observation_layout(SHORT_CONFIG, "slave")
    constant = np.r_[commands["forcing_input"], commands["expected_cable_force"]]
    # constant in training: only VecNormalize's start (count 1e-4 at mean 0) gives them a spread, below the floor
    assert np.all(np.sqrt(normalizer.obs_rms.var[constant] + normalizer.epsilon) < stats.floor()[constant])
    mean = normalizer.obs_rms.mean  # each entry 5 % of its magnitude (and 0.01) off: ~1.25 floors
    spread = 0.05 * np.abs(mean) + 0.01
    batch = np.random.default_rng(0).normal(mean, spread, (16, mean.size)).astype(np.float32)
    np.testing.assert_array_equal(stats.normalize_obs(batch), normalizer.normalize_obs(batch))
    expected = (batch[:, constant] - stats.obs_mean[constant]) / stats.floor()[constant]
    np.testing.assert_allclose(normalizer.normalize_obs(batch)[:, constant], np.clip(expected, -10, 10), rtol=1e-5)
    assert 1.0 < np.abs(normalizer.normalize_obs(batch)[:, constant]).max() < 10  # not pinned at the clip
    np.testing.assert_allclose(normalizer.unnormalize_obs(normalizer.normalize_obs(batch)), batch, atol=1e-5)
    vec_env.close()
    with pytest.raises(ConfigError, match="std_floor_absolute=-1.0 must be >= 0"):
        make_vec_env(entry_from_dict("ppo", "slave-only", {**hyperparams.to_dict(), "normalize": {
            "std_floor_absolute": -1.0}}), overrides=SHORT, n_envs=1, vec_env="dummy")


# ---------------------------------------------------------------------------- the force-error input
def test_the_force_error_columns_are_every_agents_own_force_and_command():
    """FORCE_COLUMNS / COMMAND_COLUMNS are cable_force / expected_cable_force in every agent's layout
    (both roles, teams of 2 and 3, the slave that knows its target), and in the shared learner's."""
    for config in (SHORT_CONFIG, load_config("paper_regulation", num_robots=3, load={"shape": "plate"}),
                   load_config("paper_regulation", task__slave_knows_target_position=True)):
        for agent in config.agents:
            layout = observation_layout(config, agent)
            assert tuple(range(36)[layout["cable_force"]]) == FORCE_COLUMNS
            assert tuple(range(36)[layout["expected_cable_force"]]) == COMMAND_COLUMNS


def test_the_force_error_input_is_asinh_of_the_own_force_error():
    """The force columns become asinh((f - f̄) / s), clipped; every other column is the floored
    normalisation unchanged; unnormalising inverts both."""
    rng = np.random.default_rng(4)
    mean, var = rng.normal(0.0, 2.0, 15), rng.uniform(0.5, 9.0, 15)
    observations = rng.normal(mean, 3.0, (32, 15))
    observations[0, FORCE_COLUMNS] = observations[0, COMMAND_COLUMNS] + [0.0, 0.05, -1e4]
    plain = normalize_observations(observations, mean, var, 1e-8, 10.0)
    with_error = normalize_observations(observations, mean, var, 1e-8, 10.0, force_error_scale=0.2)
    other = [i for i in range(15) if i not in FORCE_COLUMNS]
    np.testing.assert_array_equal(with_error[:, other], plain[:, other])
    error = observations[:, FORCE_COLUMNS] - observations[:, COMMAND_COLUMNS]
    np.testing.assert_allclose(with_error[:, FORCE_COLUMNS], np.clip(np.arcsinh(error / 0.2), -10, 10), rtol=1e-14)
    assert with_error[0, 6] == 0.0 and with_error[0, 7] == pytest.approx(math.asinh(0.25), rel=1e-12)
    assert with_error[0, 8] == -10.0  # asinh(-5e4) = -11.5: clipped like every input
    assert with_error[0, 7] == pytest.approx(0.2474, abs=1e-4)  # 0.05 N: a quarter unit (0.01 without it)
    back = unnormalize_observations(with_error[1:], mean, var, 1e-8, force_error_scale=0.2)
    np.testing.assert_allclose(back, observations[1:], rtol=1e-10, atol=1e-10)
    unchanged = observations.copy()
    normalize_observations(observations, mean, var, 1e-8, 10.0, force_error_scale=0.2)
    np.testing.assert_array_equal(observations, unchanged)  # the caller's observations are not written


def test_training_and_a_loaded_run_apply_the_same_force_error_input(trained, tmp_path):
    """normalize.force_error_scale reaches training's normaliser, the run's normalization.json
    (format 4, with its columns) and the loaded policy, which acts as the training normaliser does."""
    entry = {**tiny_hyperparams("ppo", "slave-only").to_dict()}
    entry["normalize"] = {**entry["normalize"], "force_error_scale": 0.2}
    hyperparams = entry_from_dict("ppo", "slave-only", entry)
    vec_env, normalizer = make_vec_env(hyperparams, overrides=SHORT, n_envs=2, vec_env="dummy")
    assert normalizer.force_error_scale == 0.2
    raw = vec_env.reset()
    raw = normalizer.get_original_obs()
    normalized = normalizer.normalize_obs(raw)
    error = raw[:, FORCE_COLUMNS] - raw[:, COMMAND_COLUMNS]
    np.testing.assert_allclose(normalized[:, FORCE_COLUMNS], np.arcsinh(error / 0.2), rtol=1e-6, atol=1e-7)
    stats = NormalizationStats.from_vec_normalize(normalizer)
    data = json.loads(json.dumps(stats.to_dict()))
    assert data["format"] == 4
    assert data["force_error"] == {"scale": 0.2, "measured": [6, 7, 8], "command": [12, 13, 14]}
    again = NormalizationStats.from_dict(data)
    assert again.force_error_scale == 0.2
    np.testing.assert_array_equal(again.normalize_obs(raw), normalizer.normalize_obs(raw))
    vec_env.close()
    result = train("slave-only", "ppo", out=tmp_path / "run", timesteps=128, seed=3, overrides=SHORT,
                   hyperparams=hyperparams, progress=False, eval_freq=0, n_envs=1, log=lambda line: None)
    written = json.loads((result.run_dir / "normalization.json").read_text())
    assert written["force_error"]["scale"] == 0.2
    loaded = load_run(result.run_dir)
    assert loaded.policy.normalizer.force_error_scale == 0.2
    vec_normalize = result.model.get_vec_normalize_env()
    np.testing.assert_array_equal(loaded.policy.normalizer.normalize_obs(raw[:1]), vec_normalize.normalize_obs(raw[:1]))
    without, _ = trained("ppo", "slave-only")  # a run without it writes null and reads as off
    plain = json.loads((without.run_dir / "normalization.json").read_text())
    assert plain["format"] == 4 and plain["force_error"] is None and plain["hidden"] is None
    assert load_run(without.run_dir).policy.normalizer.force_error_scale == 0.0


@pytest.mark.parametrize("env_kind, scale, message", [
    ("slave-only", -0.1, r"normalize.force_error_scale=-0.1 must be >= 0"),
    ("slave-only", "0.2", "normalize.force_error_scale must be a finite number"),
    ("slave-only", float("inf"), "normalize.force_error_scale must be a finite number"),
    ("centralized", 0.2, "the centralized learner's input is the state"),
])
def test_a_bad_force_error_scale_is_refused_when_the_file_is_read(env_kind, scale, message):
    entry = {**tiny_hyperparams("ppo", "slave-only").to_dict()}
    entry["normalize"] = {**entry["normalize"], "force_error_scale": scale}
    with pytest.raises(ConfigError, match=message):
        entry_from_dict("ppo", env_kind, entry)


def test_the_centralized_learner_takes_a_zero_force_error_scale():
    entry = {**tiny_hyperparams("ppo", "centralized").to_dict()}
    entry["normalize"] = {**(entry["normalize"] or {}), "force_error_scale": 0.0}
    assert entry_from_dict("ppo", "centralized", entry).normalize["force_error_scale"] == 0.0


# ---------------------------------------------------------------------------- hidden inputs
def test_hidden_inputs_are_zero_and_every_other_input_unchanged():
    """The hidden blocks' normalised columns are 0 whatever the observation; the others (the
    force-error input included, which still takes the raw command) are as without hiding."""
    rng = np.random.default_rng(5)
    mean, var = rng.normal(0.0, 2.0, 15), rng.uniform(0.5, 9.0, 15)
    observations = rng.normal(mean, 30.0, (32, 15))
    hidden = hidden_columns(("forcing_input", "expected_cable_force"))
    assert hidden == tuple(range(9, 15)) and hidden_columns(("velocity",)) == (3, 4, 5)
    seen = normalize_observations(observations, mean, var, 1e-8, 10.0, force_error_scale=0.2)
    masked = normalize_observations(observations, mean, var, 1e-8, 10.0, force_error_scale=0.2, hidden=hidden)
    assert np.all(seen[:, list(hidden)] != 0.0) and np.all(masked[:, list(hidden)] == 0.0)
    np.testing.assert_array_equal(masked[:, :9], seen[:, :9])
    shifted = observations.copy()
    shifted[:, list(hidden)] += 5.0  # another command: invisible, but the force error moves with it
    other = normalize_observations(shifted, mean, var, 1e-8, 10.0, force_error_scale=0.2, hidden=hidden)
    np.testing.assert_array_equal(other[:, list(hidden)], 0.0)
    np.testing.assert_array_equal(other[:, :6], masked[:, :6])
    assert not np.array_equal(other[:, list(FORCE_COLUMNS)], masked[:, list(FORCE_COLUMNS)])


def test_training_and_a_loaded_run_hide_the_same_inputs(tmp_path):
    """normalize.hidden_inputs reaches training's normaliser, the run's normalization.json (the
    blocks and their columns) and the loaded policy, whose inputs equal training's."""
    entry = {**tiny_hyperparams("ppo", "slave-only").to_dict()}
    entry["normalize"] = {**entry["normalize"], "force_error_scale": 0.2,
                          "hidden_inputs": ["forcing_input", "expected_cable_force"]}
    hyperparams = entry_from_dict("ppo", "slave-only", entry)
    result = train("slave-only", "ppo", out=tmp_path / "run", timesteps=128, seed=3, overrides=SHORT,
                   hyperparams=hyperparams, progress=False, eval_freq=0, n_envs=1, log=lambda line: None)
    written = json.loads((result.run_dir / "normalization.json").read_text())
    assert written["hidden"] == {"blocks": ["forcing_input", "expected_cable_force"],
                                 "columns": [9, 10, 11, 12, 13, 14]}
    loaded = load_run(result.run_dir)
    assert loaded.policy.normalizer.hidden_inputs == ("forcing_input", "expected_cable_force")
    vec_normalize = result.model.get_vec_normalize_env()
    raw = vec_normalize.get_original_obs()
    inputs = loaded.policy.normalizer.normalize_obs(raw[:1])
    np.testing.assert_array_equal(inputs, vec_normalize.normalize_obs(raw[:1]))
    assert np.all(inputs[:, 9:15] == 0.0) and np.any(inputs[:, :9] != 0.0)


@pytest.mark.parametrize("env_kind, normalize, message", [
    ("slave-only", {"hidden_inputs": ["command"]}, "unknown block 'command'"),
    ("slave-only", {"hidden_inputs": "velocity"}, "must be a list of observation blocks"),
    ("slave-only", {"hidden_inputs": 0}, "must be a list of observation blocks"),
    ("slave-only", {"hidden_inputs": [3]}, "must be a list of observation blocks"),
    ("slave-only", {"hidden_inputs": ["velocity", "velocity"]}, "names a block twice"),
    ("slave-only", {"hidden_inputs": ["cable_force"], "force_error_scale": 0.2}, "carries the force-error input"),
    ("centralized", {"hidden_inputs": ["velocity"]}, "no agent observation blocks to hide"),
])
def test_bad_hidden_inputs_are_refused_when_the_file_is_read(env_kind, normalize, message):
    entry = {**tiny_hyperparams("ppo", "slave-only").to_dict()}
    entry["normalize"] = {**entry["normalize"], **normalize}
    with pytest.raises(ConfigError, match=message):
        entry_from_dict("ppo", env_kind, entry)


class _BothFormulas:
    """A loaded run's normaliser that also runs SB3's formula (no floor) and records the largest
    difference of the inputs and of the deterministic actions they give."""

    def __init__(self, stats: NormalizationStats, model) -> None:
        self.stats, self.model = stats, model
        self.old = dataclasses.replace(stats, std_floor_relative=0.0, std_floor_absolute=0.0)
        self.inputs = self.actions = 0.0
        self.pinned_old = self.pinned_new = 0

    def normalize_obs(self, batch: np.ndarray) -> np.ndarray:
        new, old = self.stats.normalize_obs(batch), self.old.normalize_obs(batch)
        self.inputs = max(self.inputs, float(np.abs(new - old).max()))
        self.pinned_new += int((np.abs(new) >= self.stats.clip_obs).sum())
        self.pinned_old += int((np.abs(old) >= self.stats.clip_obs).sum())
        if self.model.observation_space.shape == new.shape[1:]:  # not a frame stack
            act_new, _ = self.model.predict(new, deterministic=True)
            act_old, _ = self.model.predict(old, deterministic=True)
            self.actions = max(self.actions, float(np.abs(act_new - act_old).max()))
        return new


def _shipped_contenders():
    return [load_run(path) for path in pretrained_runs()] + [load_team(path) for path in pretrained_teams()]


def _roll_both_formulas(contender, overrides, steps: int):
    runs = list(contender.members.values()) if hasattr(contender, "members") else [contender]
    recorders = []
    for run in runs:
        run.policy.normalizer = _BothFormulas(run.policy.normalizer, run.policy.model)
        recorders.append(run.policy.normalizer)
    env = CableComanipEnv(load_config("paper_regulation", **overrides))
    observations, _ = env.reset(seed=FIRST_HELD_OUT_SEED)
    act = contender.policy_factory(env)
    for _ in range(steps):
        if not env.agents:
            break
        observations, *_ = env.step(act(observations))
    env.close()
    return recorders


def test_the_floor_leaves_the_shipped_runs_nominal_actions_alone():
    """At the nominal scenario the floor changes the shipped runs' inputs only on the entries that were
    constant in training, and there only by what SB3's formula made of the nominal commands' tiny
    offsets from their running means (float32 rounding; for the team's master, whose command entries
    have running variances up to 1.5e-7, ~1e-5 N): the inputs move by at most 1e-5 (slave-only; the
    shared learners: 0), 1e-3 (centralized) and 0.05 (the teams), the actions by at most 1e-6, 1e-4
    and 5e-3 (of their [-1, 1] range)."""
    for contender in _shipped_contenders():
        name = contender.path.name
        for recorder in _roll_both_formulas(contender, {}, steps=100):
            stats = recorder.stats
            varied = stats.obs_var > 1e-6
            assert np.all(stats.floor()[varied] < np.sqrt(stats.obs_var[varied] + stats.epsilon)), name
            bound = {"team": (0.05, 5e-3), "centralized": (1e-3, 1e-4)}.get(name.split("-")[1], (1e-5, 1e-6))
            assert recorder.inputs <= bound[0] and recorder.actions <= bound[1], (name, recorder.inputs,
                                                                                   recorder.actions)
            assert recorder.pinned_new == recorder.pinned_old == 0, name


def test_under_controller_mass_the_command_inputs_are_no_longer_pinned():
    """controller_mass_+20 changes no physics, only the commands (the slave's f_bar_z by 0.88 N): SB3's
    formula pinned them at +-10 on every step, the floored one does not."""
    config = load_config("paper_regulation")
    overrides = next(v for v in VARIANTS if v.name == "controller_mass_+20").overrides(config)
    layout = observation_layout(config, "slave")
    for path in pretrained_runs():
        run = load_run(path)
        if run.env_kind != "slave-only":
            continue
        stats = run.policy.normalizer
        env = CableComanipEnv(load_config("paper_regulation", **overrides))
        observation = env.reset(seed=FIRST_HELD_OUT_SEED)[0]["slave"][None]
        env.close()
        commands = np.r_[layout["forcing_input"], layout["expected_cable_force"]]
        old = dataclasses.replace(stats, std_floor_relative=0.0, std_floor_absolute=0.0)
        assert np.abs(old.normalize_obs(observation)[0, commands]).max() == 10.0  # the defect
        new = stats.normalize_obs(observation)[0, commands]
        assert 1.0 < np.abs(new).max() < 10.0, path.name  # 0.88 N / (0.04 * 4.99 N) = 4.4
        np.testing.assert_allclose(np.abs(new).max(), 0.8829 / (0.04 * 4.9885), rtol=2e-3)

def test_loading_a_run_leaves_the_callers_random_numbers_alone(trained):
    """Rebuilding the network draws initial weights; that must not shift the caller's torch stream."""
    result, _ = trained("ppo", "centralized")
    torch.manual_seed(0)
    expected = torch.rand(3)
    torch.manual_seed(0)
    load_run(result.run_dir)
    assert torch.equal(torch.rand(3), expected)


def _top_level_imports(path: Path):
    import ast

    tree = ast.parse(path.read_text())
    for node in tree.body:  # module level only: function-level imports run when called
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def _reaches_sb3_or_torch(modules):
    """The module-level imports of stable_baselines3 or torch that importing `modules` runs."""
    root = Path(cable_comanip_env.__file__).resolve().parent.parent
    seen, frontier, reached = set(), list(modules), set()
    while frontier:
        module = frontier.pop()
        if module in seen:
            continue
        seen.add(module)
        base = root / Path(*module.split("."))
        path = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
        if not path.is_file():
            continue  # a name imported from a module, not a module
        parts = module.split(".")
        frontier += [".".join(parts[:i]) for i in range(1, len(parts))]  # its packages' __init__ run first
        for name in _top_level_imports(path):
            top = name.split(".")[0]
            if top in ("stable_baselines3", "torch"):
                reached.add(f"{module} -> {name}")
            elif top in ("cable_comanip_env", "baselines"):
                frontier.append(name)
    return sorted(reached)


def test_the_cli_can_import_the_learning_names_it_needs_without_sb3_or_torch():
    """cable-comanip builds its train options from these modules, also where the train extra is missing."""
    cli_needs = ["cable_comanip_env.learning.algorithms", "cable_comanip_env.learning.hyperparams"]
    assert _reaches_sb3_or_torch(cli_needs) == []
    assert _reaches_sb3_or_torch(["cable_comanip_env.learning.policies"])  # the check sees what the others need


def test_a_run_records_the_commit_it_started_from(tmp_path, monkeypatch):
    """The commit is read before training: a checkout that moves during a long run does not relabel it."""
    import cable_comanip_env.learning.train as train_module

    out = tmp_path / "run"
    # the checkout "moves" once the run has begun (train.yaml written)
    monkeypatch.setattr(train_module, "git_commit", lambda: "b" * 40 if (out / "train.yaml").exists() else "a" * 40)
    train("slave-only", "ppo", out=out, timesteps=BUDGET, seed=0, overrides=SHORT,
          hyperparams=tiny_hyperparams("ppo", "slave-only"), progress=False, eval_freq=0, n_envs=1,
          log=lambda line: None)
    assert json.loads((out / "metadata.json").read_text())["git_commit"] == "a" * 40
