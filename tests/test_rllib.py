"""RLlib out of the box: its ``ParallelPettingZooEnv`` wraps the shipped env; PPO trains (new API stack).

Two set-ups: ONE policy for both agents (``observation_format="shared"``: the agents' local spaces differ,
18 and 15, so the shared policy sees the padded, id-tagged observation) and TWO policies (one per agent, local
observations). Then RLlib's render path, and examples/train_rllib.py on a local Ray with two env runners.
Everything is tiny (a few hundred env steps, one hidden layer of 16). Skipped without ``ray[rllib]``
(the ``rllib`` extra).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # noqa: E402
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.rllib.utils.pre_checks.env import check_multiagent_environments  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

import cable_comanip_env  # noqa: E402

pytestmark = pytest.mark.clients

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "train_rllib.py"
EPISODE = 25  # control steps per episode: several episodes end within one tiny train batch
BATCH = 200  # env steps per PPO iteration


def _make(config: dict) -> ParallelPettingZooEnv:
    """The env creator of the README: the shipped env, RLlib's wrapper, nothing else (env_config = keywords)."""
    return ParallelPettingZooEnv(cable_comanip_env.parallel_env(**config))


@pytest.fixture(scope="module")
def local_ray():
    """One small local Ray for this module's in-process tests, shut down even when a test fails."""
    # address="local": a Ray of its own, never a cluster that `ray start` left running on the machine.
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
    register_env("cable_comanip_test", _make)
    try:
        yield
    finally:
        ray.shutdown()


def _ppo(policies, mapping, observation_format: str) -> PPOConfig:
    return (
        PPOConfig()
        .environment("cable_comanip_test", env_config={"observation_format": observation_format,
                                                       "max_cycles": EPISODE})
        .env_runners(num_env_runners=0, rollout_fragment_length=BATCH)
        .multi_agent(policies=set(policies), policy_mapping_fn=mapping)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={p: RLModuleSpec() for p in policies}),
                   model_config=DefaultModelConfig(fcnet_hiddens=[16]))
        .training(train_batch_size_per_learner=BATCH, minibatch_size=100, num_epochs=1)
        .learners(num_learners=0)
        .debugging(seed=0)
    )


def _weights(algo, module_id: str) -> np.ndarray:
    state = algo.get_module(module_id).get_state()
    return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in state.values()])


def _train(config: PPOConfig, modules):
    """Two PPO iterations; returns the results and each module's weights before and after."""
    algo = config.build_algo()
    try:
        before = {m: _weights(algo, m) for m in modules}
        results = [algo.train() for _ in range(2)]
        after = {m: _weights(algo, m) for m in modules}
        spaces = {m: algo.get_module(m).observation_space.shape for m in modules}
    finally:
        algo.stop()
    return results, before, after, spaces


def _check_learned(results, before, after):
    last = results[-1]
    assert last["num_env_steps_sampled_lifetime"] >= 2 * BATCH
    runners = last["env_runners"]
    assert runners["num_episodes_lifetime"] >= 2 * BATCH // EPISODE - 2
    assert math.isfinite(runners["episode_return_mean"])
    assert set(runners["agent_episode_returns_mean"]) == {"master", "slave"}
    for module, weights in before.items():
        assert np.all(np.isfinite(after[module]))
        assert not np.array_equal(weights, after[module]), f"PPO did not update the {module} policy"


# ----------------------------------------------------------------------------------------- the wrapper
@pytest.mark.parametrize("observation_format, sizes", [("local", {"master": 18, "slave": 15}),
                                                        ("shared", {"master": 20, "slave": 20})])
def test_parallel_pettingzoo_env_wraps_the_env(observation_format, sizes):
    env = _make({"observation_format": observation_format, "max_cycles": 3})
    check_multiagent_environments(env)  # RLlib's own pre-check of a MultiAgentEnv
    assert {a: s.shape for a, s in env.observation_space.items()} == {a: (n,) for a, n in sizes.items()}
    assert {a: s.shape for a, s in env.action_space.items()} == {"master": (3,), "slave": (3,)}
    obs, _ = env.reset(seed=1)
    steps, done = 0, False
    while not done:
        obs, rewards, terminated, truncated, infos = env.step({a: env.action_space[a].sample() for a in obs})
        steps += 1
        assert set(rewards) == {"master", "slave"} and all(math.isfinite(r) for r in rewards.values())
        done = terminated["__all__"] or truncated["__all__"]
    assert steps == 3 and truncated["__all__"] and not terminated["__all__"]
    env.close()


# ------------------------------------------------------------------------------------------- training
def test_ppo_with_one_shared_policy(local_ray):
    config = _ppo(["shared"], lambda agent_id, *args, **kwargs: "shared", "shared")
    results, before, after, spaces = _train(config, ["shared"])
    _check_learned(results, before, after)
    assert spaces == {"shared": (20,)}
    # Both agents fed the one module: it saw two agent steps per env step.
    runners = results[-1]["env_runners"]
    assert set(runners["num_module_steps_sampled"]) == {"shared"}
    assert runners["num_module_steps_sampled"]["shared"] == 2 * runners["num_env_steps_sampled"]


def test_ppo_with_one_policy_per_agent(local_ray):
    config = _ppo(["master", "slave"], lambda agent_id, *args, **kwargs: agent_id, "local")
    results, before, after, spaces = _train(config, ["master", "slave"])
    _check_learned(results, before, after)
    assert spaces == {"master": (18,), "slave": (15,)}
    runners = results[-1]["env_runners"]
    assert set(runners["num_module_steps_sampled"]) == {"master", "slave"}


# ------------------------------------------------------------------------------------------ rendering
def test_render_through_the_wrapper_and_an_env_runner():
    """RLlib's wrapper calls ``par_env.render(self.render_mode)``; its vector env calls each sub-env's render()."""
    wrapped = _make({"render_mode": "rgb_array", "max_cycles": 5})
    wrapped.reset(seed=0)
    frame = wrapped.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0
    wrapped.close()
    assert _make({}).render() is None  # no render_mode: nothing drawn, no error

    register_env("cable_comanip_render", _make)
    config = (PPOConfig().environment("cable_comanip_render", env_config={"render_mode": "rgb_array",
                                                                          "observation_format": "shared"})
              .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
              .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[16]))
              .env_runners(num_envs_per_env_runner=2))
    runner = MultiAgentEnvRunner(config=config)  # what an EnvRunner actor builds; no Ray needed for it
    try:
        episodes = runner.sample(num_timesteps=6, random_actions=True)
        assert sum(len(e) for e in episodes) >= 6
        frames = runner.env.unwrapped.render()  # what RLlib's rendering callbacks call
    finally:
        runner.stop()
    assert len(frames) == 2
    assert all(f.shape == (480, 640, 3) and f.dtype == np.uint8 for f in frames)


# ------------------------------------------------------------------------- the script, with env runners
def _session_processes(sid: int) -> list:
    """Pids of the live processes of a session (field 6 of /proc/<pid>/stat), zombies excluded."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="the leftover-process check reads /proc")
def test_train_rllib_script_with_two_env_runners(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, str(SCRIPT), "--policies", "per-agent", "--num-env-runners", "2", "--num-cpus", "2",
               "--iterations", "1", "--max-cycles", str(EPISODE), "--train-batch-size", str(BATCH),
               "--minibatch-size", "100", "--num-epochs", "1", "--hidden", "16", "--output", str(out)]
    # Its own session: every process Ray starts for it is findable, and killable, afterwards.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, cwd=tmp_path)
    try:
        output, _ = process.communicate(timeout=480)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    deadline = time.monotonic() + 30  # ray.shutdown() has returned; the raylet's children exit just after
    while _session_processes(process.pid) and time.monotonic() < deadline:
        time.sleep(0.5)
    leftovers = _session_processes(process.pid)
    for pid in leftovers:
        os.kill(pid, signal.SIGKILL)
    assert process.returncode == 0, output[-3000:]
    assert not leftovers, f"the script left Ray processes behind: {leftovers}"

    summary = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert summary["settings"]["num_env_runners"] == 2 and summary["cluster_cpus"] == 2
    (row,) = summary["iterations"]
    assert row["env_steps"] >= BATCH and row["agent_steps"] == 2 * row["env_steps"]
    assert math.isfinite(row["episode_return_mean"]) and row["episodes"] >= 1
    assert set(row["agent_episode_returns_mean"]) == {"master", "slave"}
    assert all(math.isfinite(v) for v in row["agent_episode_returns_mean"].values())
    assert row["env_steps_per_s"] > 0 and row["seconds"] > 0
    assert (out / "checkpoint" / "rllib_checkpoint.json").is_file()
    assert "iteration 1: return" in output


def test_train_rllib_script_refuses_bad_arguments(tmp_path):
    for bad, message in ((["--iterations", "0"], "--iterations must be at least 1"),
                         (["--num-env-runners", "-1"], "--num-env-runners must be at least 0"),
                         (["--address", "auto", "--num-cpus", "2"], "--num-cpus is for the local Ray only"),
                         (["--policies", "mixed"], "invalid choice"),
                         (["--scenario", "no_such_scenario"], "no_such_scenario")):
        done = subprocess.run([sys.executable, str(SCRIPT), *bad, "--output", str(tmp_path)], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 2 and message in done.stderr, (bad, done.stderr[-500:])
    assert not any(tmp_path.iterdir())
    help_text = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True, timeout=60)
    assert help_text.returncode == 0 and "--num-env-runners" in help_text.stdout and "--address" in help_text.stdout
