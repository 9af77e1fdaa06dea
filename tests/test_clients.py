"""Every MARL client out of the box: PettingZoo's own tests, TorchRL, SuperSuit -> SB3, async vector envs.

The env keywords under test: ``info_format="numeric"`` (infos of numbers and arrays only, fixed keys),
``observation_format="shared"`` (one observation space for both agents: zero padding plus a one-hot
agent id) and ``max_cycles`` (PettingZoo's name for the episode length). The optional libraries'
tests skip when the library is absent; the heavy ones are marked ``clients``.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.envs.numeric_infos import NumericInfos
from cable_comanip_env.envs.registration import GYM_IDS
from cable_comanip_env.envs.rendering import available_render_modes
from cable_comanip_env.envs.shared_observations import SharedObservations
from cable_comanip_env.task.termination import TerminationReason
from gl import needs_gl  # tests/gl.py: the frame tests' skip condition

TARGET = {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, math.pi / 8, math.pi / 7]}
FORMATS = [{"info_format": "numeric"}, {"observation_format": "shared"},
           {"info_format": "numeric", "observation_format": "shared"}]


def _actions(env, rng):
    return {a: rng.uniform(-0.3, 0.3, 3).astype(np.float32) for a in env.possible_agents}


# ----------------------------------------------------------------------------- max_cycles
def test_pettingzoo_max_cycles_test():
    max_cycles_test(cable_comanip_env)


@pytest.mark.parametrize("max_cycles, overrides", [(1, {}), (7, {}), (250, {}), (3, {"control_period": 0.04}),
                                                   (5, {"scenario": "paper_transport"}), (np.int64(6), {})])
def test_max_cycles_is_the_number_of_steps(max_cycles, overrides):
    overrides = dict(overrides)
    env = cable_comanip_env.parallel_env(overrides.pop("scenario", "paper_regulation"), max_cycles=max_cycles,
                                         **overrides)
    assert env.max_episode_steps == max_cycles
    assert env.config.task.time_limit == pytest.approx(max_cycles * env.config.task.control_period, rel=1e-12)
    env.reset(seed=0)
    steps, truncated = 0, {}
    while env.agents:
        _, _, terminated, truncated, _ = env.step({a: np.zeros(3, np.float32) for a in env.agents})
        steps += 1
        assert not any(terminated.values())
    assert steps == max_cycles and all(truncated.values())


def test_max_cycles_through_the_aec_env_and_the_views():
    aec = cable_comanip_env.env(max_cycles=3)
    aec.reset(seed=0)
    assert aec.unwrapped.max_episode_steps == 3
    view = gym.make("CableComanip/SlaveOnly-v0", max_cycles=4)
    assert view.unwrapped.max_episode_steps == 4


def test_max_cycles_for_a_long_episode_is_exact():
    for steps in (10**6 + 1, 49_999_999, 5 * 10**7):  # up to the longest time limit, 1e6 s of 0.02 s steps
        env = cable_comanip_env.parallel_env(max_cycles=steps)
        assert env.max_episode_steps == steps
    with pytest.raises(ValueError, match=r"max_cycles=50000001 control steps of 0.02 s .* at most 1e\+06 s"):
        cable_comanip_env.parallel_env(max_cycles=5 * 10**7 + 1)


@pytest.mark.parametrize("overrides", [{"time_limit": 3.0}, {"task__time_limit": 3.0}, {"task": {"time_limit": 3.0}}])
def test_max_cycles_with_a_time_limit_is_refused(overrides):
    with pytest.raises(ValueError, match="max_cycles=4 and a time_limit"):
        cable_comanip_env.parallel_env(max_cycles=4, **overrides)


@pytest.mark.parametrize("value", [0, -3, 2.5, 4.0, True, "4", 10**8 + 1, [4]])
def test_bad_max_cycles_is_refused(value):
    with pytest.raises(ValueError, match="max_cycles="):
        cable_comanip_env.parallel_env(max_cycles=value)


@pytest.mark.parametrize("keyword, value", [("info_format", "json"), ("info_format", None),
                                            ("observation_format", "padded"), ("observation_format", 3),
                                            ("info_format", "x" * 10_000)])
def test_bad_formats_are_refused(keyword, value):
    with pytest.raises(ValueError, match=f"{keyword}=") as error:
        cable_comanip_env.parallel_env(**{keyword: value})
    assert len(str(error.value)) < 200


def test_unknown_overrides_are_still_refused_with_max_cycles():
    with pytest.raises(ValueError, match="unknown override"):
        cable_comanip_env.parallel_env(max_cycles=4, max_cycle=5)


# ----------------------------------------------------------------------------- PettingZoo's tests
@pytest.mark.parametrize("formats", FORMATS)
def test_pettingzoo_api_tests(formats):
    parallel_api_test(cable_comanip_env.parallel_env(**formats), num_cycles=200)
    api_test(cable_comanip_env.env(**formats), num_cycles=50)


@pytest.mark.parametrize("formats", FORMATS)
def test_pettingzoo_seed_tests(formats):
    parallel_seed_test(lambda: cable_comanip_env.parallel_env(**formats), num_cycles=50)
    seed_test(lambda: cable_comanip_env.env(**formats), num_cycles=50)


# ----------------------------------------------------------------------------- numeric infos
def _is_numeric(value) -> bool:
    return (type(value) in (float, int, bool)
            or isinstance(value, np.ndarray) and value.dtype.kind in "biuf")


def _check_numeric(infos, keys):
    for agent, info in infos.items():
        assert list(info) == keys, agent
        for key, value in info.items():
            assert _is_numeric(value), (agent, key, type(value))
            assert np.isfinite(value).all(), (agent, key, value)


def _compare(numeric, readable, terms):
    """The numeric info holds the readable one's values, flattened and coded."""
    for agent in readable:
        expected = {k: v for k, v in readable[agent].items() if k not in ("termination_reason", "reward_terms")}
        for key, value in expected.items():
            assert numeric[agent][key] == value, (agent, key)
        reason = readable[agent]["termination_reason"]
        assert cable_comanip_env.TERMINATION_REASONS[numeric[agent]["termination_code"]] == (reason or "none")
        assert {f"reward_term_{n}": v for n, v in readable[agent]["reward_terms"].items()} == {
            k: numeric[agent][k] for k in numeric[agent] if k.startswith("reward_term_")}
        assert len(terms) == len(readable[agent]["reward_terms"])


def test_termination_reasons_table():
    names = cable_comanip_env.TERMINATION_REASONS
    assert names[0] == "none" and len(set(names)) == len(names)
    assert set(names[1:]) == {reason.value for reason in TerminationReason}


@pytest.mark.parametrize("overrides", [{}, {"reward": {"action_rate": 0.1, "storage": 0.5}},
                                       {"reward": {"mode": "individual", "tension_band": 0.01}}])
def test_numeric_infos_match_the_readable_ones_with_fixed_keys(overrides):
    readable_env = cable_comanip_env.parallel_env(**overrides)
    numeric_env = cable_comanip_env.parallel_env(info_format="numeric", **overrides)
    terms = readable_env.task.reported_terms
    _, readable = readable_env.reset(seed=3)
    _, numeric = numeric_env.reset(seed=3)
    keys = list(numeric["master"])
    assert "termination_code" in keys and "termination_reason" not in keys and "reward_terms" not in keys
    assert [k for k in keys if k.startswith("reward_term_")] == [f"reward_term_{n}" for n in terms]
    _check_numeric(numeric, keys)
    _compare(numeric, readable, terms)
    rng = np.random.default_rng(0)
    for _ in range(30):
        actions = _actions(readable_env, rng)
        out_readable = readable_env.step(actions)
        out_numeric = numeric_env.step(actions)
        for part in range(4):  # observations, rewards, terminations, truncations: unchanged
            for agent in readable_env.possible_agents:
                np.testing.assert_array_equal(out_numeric[part][agent], out_readable[part][agent])
        _check_numeric(out_numeric[4], keys)
        _compare(out_numeric[4], out_readable[4], terms)
    assert isinstance(readable["master"]["reward_terms"], dict)  # the default stays readable


@pytest.mark.parametrize("initial, reason", [
    ({"robot_positions": {"master": [0.7, 0.5, 4.0], "slave": [0.0, 0.0, 1.5]}}, "cable_broken"),
    ({"robot_positions": {"master": [0.6, 0.6, 1.0], "slave": [0.62, 0.6, 1.0]}}, "robot_collision"),
])
def test_numeric_infos_of_a_termination(initial, reason):
    env = cable_comanip_env.parallel_env(info_format="numeric")
    _, infos = env.reset(options={"initial_state": {**TARGET, **initial}})
    keys = list(infos["master"])
    for _ in range(20):
        _, _, terminated, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
        if not env.agents:
            break
    assert all(terminated.values())
    _check_numeric(infos, keys)
    assert infos["slave"]["termination_code"] == cable_comanip_env.TERMINATION_REASONS.index(reason)
    _, infos = env.reset(seed=1)  # the next episode: the same keys again
    _check_numeric(infos, keys)
    assert infos["master"]["termination_code"] == 0


def test_numeric_infos_of_a_diverged_step(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    env = cable_comanip_env.parallel_env(info_format="numeric")
    _, infos = env.reset(seed=0)
    keys = list(infos["master"])
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    env.data.qvel[:] = 1e12
    _, rewards, terminated, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(terminated.values())
    _check_numeric(infos, keys)
    code = cable_comanip_env.TERMINATION_REASONS.index("non_finite_state")
    assert all(info["termination_code"] == code for info in infos.values())


def test_numeric_infos_refuse_what_has_no_numeric_form():
    convert = NumericInfos(["position_error"])
    with pytest.raises(ValueError, match="'label' has no numeric form"):
        convert({"master": {"label": "text", "termination_reason": None, "reward_terms": {"position_error": 1.0}}})
    with pytest.raises(ValueError, match="unknown termination_reason 'exploded'"):
        convert({"master": {"termination_reason": "exploded"}})
    with pytest.raises(ValueError, match="do not match the env's terms"):
        convert({"master": {"reward_terms": {"effort": 1.0}}})
    out = convert({"master": {"n": np.int32(3), "x": np.float32(0.5), "ok": np.bool_(True), "v": (1.0, 2.0)}})
    assert out["master"] == {"n": 3, "x": 0.5, "ok": True, "v": pytest.approx(np.array([1.0, 2.0]))}
    assert [type(v) for v in out["master"].values()] == [int, float, bool, np.ndarray]


# ----------------------------------------------------------------------------- shared observations
def test_shared_observations_pad_and_tag_without_leaking():
    local = cable_comanip_env.parallel_env()
    shared = cable_comanip_env.parallel_env(observation_format="shared")
    space = shared.observation_space("master")
    assert shared.observation_space("slave") == space and space.shape == (20,) and space.dtype == np.float32
    sizes = {a: local.observation_space(a).shape[0] for a in local.possible_agents}
    assert sizes == {"master": 18, "slave": 15}
    assert shared.observation_layout("slave")["agent_id"] == slice(18, 20)
    layout = shared.observation_layout("master")
    assert layout["target_position"] == local.observation_layout("master")["target_position"] == slice(15, 18)
    assert "target_position" not in shared.observation_layout("slave")
    observations_local, _ = local.reset(seed=5)
    observations_shared, _ = shared.reset(seed=5)
    rng = np.random.default_rng(1)
    for step in range(40):
        for i, agent in enumerate(local.possible_agents):
            obs, own = observations_shared[agent], observations_local[agent]
            assert obs.dtype == np.float32 and space.contains(obs), (step, agent)
            np.testing.assert_array_equal(obs[:sizes[agent]], own)
            np.testing.assert_array_equal(obs[sizes[agent]:18], 0.0)  # the slave learns no target position
            np.testing.assert_array_equal(obs[18:], np.eye(2, dtype=np.float32)[i])
        actions = _actions(local, rng)
        observations_local = local.step(actions)[0]
        observations_shared = shared.step(actions)[0]


def test_shared_observations_are_the_shared_learners():
    pytest.importorskip("stable_baselines3")
    from cable_comanip_env.learning.shared import shared_observation, shared_observation_space  # needs SB3

    env = cable_comanip_env.parallel_env(observation_format="shared")
    local = cable_comanip_env.parallel_env()
    assert env.observation_space("slave") == shared_observation_space(local)
    observations, _ = env.reset(seed=2)
    observations_local, _ = local.reset(seed=2)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(observations[agent], shared_observation(observations_local[agent], agent, 18))


def test_shared_observations_are_new_arrays():
    pad = SharedObservations({"a": gym.spaces.Box(-1, 1, (2,)), "b": gym.spaces.Box(-2, 2, (3,))}, ["a", "b"])
    first = pad({"a": np.array([0.5, -0.5], np.float32), "b": np.array([1.0, 2.0, -2.0], np.float32)})
    np.testing.assert_array_equal(first["a"], [0.5, -0.5, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(first["b"], [1.0, 2.0, -2.0, 0.0, 1.0])
    np.testing.assert_array_equal(pad.space.low, [-2, -2, -2, 0, 0])
    np.testing.assert_array_equal(pad.space.high, [2, 2, 2, 1, 1])
    first["a"][:] = 9.0
    second = pad({"a": np.zeros(2, np.float32)})
    np.testing.assert_array_equal(second["a"], [0, 0, 0, 1, 0])


def test_the_baseline_runs_on_shared_observations():
    shared = cable_comanip_env.parallel_env(observation_format="shared")
    local = cable_comanip_env.parallel_env()
    policy_shared, policy_local = AdmittancePolicy(shared), AdmittancePolicy(local)
    observations_shared, _ = shared.reset(seed=4)
    observations_local, _ = local.reset(seed=4)
    for _ in range(20):
        actions = {a: policy_shared.agents[a](observations_shared[a]) for a in shared.possible_agents}
        for agent, action in actions.items():
            np.testing.assert_array_equal(action, policy_local.agents[agent](observations_local[agent]))
        observations_shared = shared.step(actions)[0]
        observations_local = local.step(actions)[0]


def test_views_accept_the_client_keywords():
    view = gym.make("CableComanip/SlaveOnly-v0", observation_format="shared", info_format="numeric")
    observation, info = view.reset(seed=0)
    assert observation.shape == (20,) and view.observation_space.contains(observation)
    assert info["termination_code"] == 0


# ----------------------------------------------------------------------------- TorchRL
@pytest.mark.clients
def test_torchrl_pettingzoo_wrapper_with_no_user_code():
    pytest.importorskip("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # optional client

    env = PettingZooWrapper(env=cable_comanip_env.parallel_env(info_format="numeric"))
    rollout = env.rollout(6)
    assert rollout.batch_size[0] == 6
    for agent, size in (("master", 18), ("slave", 15)):
        info = rollout["next", agent, "info"]
        assert (info["termination_code"] == 0).all()
        assert info["time"][-1].item() == pytest.approx(6 * 0.02)
        assert rollout["next", agent, "observation"].shape[-1] == size
        assert {"reward_term_position_error", "reward_term_effort", "is_success"} <= set(info.keys())
    env.close()


@pytest.mark.clients
def test_torchrl_with_shared_observations():
    pytest.importorskip("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # optional client

    env = PettingZooWrapper(env=cable_comanip_env.parallel_env(info_format="numeric", observation_format="shared"),
                            group_map={"robots": ["master", "slave"]})
    rollout = env.rollout(4)
    observation = rollout["next", "robots", "observation"]
    assert observation.shape[-2:] == (2, 20)
    assert (observation[..., 0, 18] == 1).all() and (observation[..., 1, 19] == 1).all()
    env.close()


# ----------------------------------------------------------------------------- SuperSuit -> SB3
@pytest.mark.clients
def test_supersuit_to_sb3_ppo_learns_with_shared_observations():
    supersuit = pytest.importorskip("supersuit")
    stable_baselines3 = pytest.importorskip("stable_baselines3")
    import torch  # comes with stable-baselines3

    torch.manual_seed(0)
    env = cable_comanip_env.parallel_env(observation_format="shared", max_cycles=50)
    vec = supersuit.pettingzoo_env_to_vec_env_v1(env)
    vec = supersuit.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    assert vec.num_envs == 4 and vec.observation_space.shape == (20,)
    # SuperSuit's vector env has no seed(): SB3 must not be given one (seed=None).
    model = stable_baselines3.PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=2, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters()))
    observations = vec.reset()
    assert observations.shape == (4, 20) and np.isfinite(observations).all()
    actions, _ = model.predict(observations, deterministic=True)
    assert actions.shape == (4, 3)
    vec.close()


def test_supersuit_refuses_the_local_format_so_the_option_is_needed():
    supersuit = pytest.importorskip("supersuit")
    with pytest.raises(AssertionError, match="observation spaces"):
        supersuit.pettingzoo_env_to_vec_env_v1(cable_comanip_env.parallel_env())


# ----------------------------------------------------------------------------- forked workers after rendering
_FORK_SCRIPT = textwrap.dedent("""
    import os, sys
    import cable_comanip_env
    from cable_comanip_env.envs import fork_safety
    if sys.argv[1] == "render":
        env = cable_comanip_env.parallel_env(render_mode="rgb_array")
        env.reset(seed=0)
        assert env.render().shape == (480, 640, 3)
    pid = os.fork()
    if pid == 0:
        try:
            fork_safety.check_gl_usable()
        except RuntimeError as error:
            print("refused:", error, flush=True)
            os._exit(3)
        os._exit(0)
    _, status = os.waitpid(pid, 0)
    sys.exit(os.waitstatus_to_exitcode(status))
""")


@pytest.mark.parametrize("parent, code", [("render", 3), ("no-render", 0)])
def test_fork_after_rendering_is_detected(parent, code):
    result = subprocess.run([sys.executable, "-c", _FORK_SCRIPT, parent], capture_output=True, text=True, timeout=120)
    assert result.returncode == code, result.stderr[-2000:]
    if code:
        assert "context='spawn'" in result.stdout


_ASYNC_SCRIPT = textwrap.dedent("""
    import sys
    import gymnasium as gym
    import cable_comanip_env

    def make():
        return gym.make("CableComanip/SlaveOnly-v0", render_mode="rgb_array")

    if __name__ == "__main__":
        parent = make()
        parent.reset(seed=0)
        parent.render()
        vec = gym.vector.AsyncVectorEnv([make, make], context=sys.argv[1])
        vec.reset(seed=0)
        try:
            frames = vec.render()
        except Exception as error:
            print("error:", error, flush=True)
            vec.close(terminate=True)
            sys.exit(3)
        print("frames:", [f.shape for f in frames], flush=True)
        vec.close()
""")


def _run_async(context: str, tmp_path, timeout: float) -> subprocess.CompletedProcess:
    """Run the script in its own process group; on a timeout kill the group (its hung workers too)."""
    script = tmp_path / "async_render.py"  # spawn re-imports __main__: it must be a file
    script.write_text(_ASYNC_SCRIPT)
    process = subprocess.Popen([sys.executable, str(script), context], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=tmp_path, start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


@pytest.mark.clients
def test_async_vector_env_with_spawn_renders_after_the_parent_rendered(tmp_path):
    result = _run_async("spawn", tmp_path, timeout=180)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "frames: [(480, 640, 3), (480, 640, 3)]" in result.stdout


@pytest.mark.clients
def test_async_vector_env_with_fork_after_the_parent_rendered_fails_clearly(tmp_path):
    try:
        result = _run_async("fork", tmp_path, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("the forked worker hung in render()")
    assert result.returncode == 3, result.stderr[-2000:]
    assert "context='spawn'" in result.stdout


# ----------------------------------------------------------------------------- the README's lines
@pytest.mark.clients
def test_the_readme_client_examples_run():
    pytest.importorskip("torchrl")
    pytest.importorskip("supersuit")
    pytest.importorskip("stable_baselines3")
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Clients\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"^```py\n(.*?)^```", section, flags=re.S | re.M)
    assert len(blocks) == 2 and "PettingZooWrapper" in blocks[0] and "concat_vec_envs_v1" in blocks[1]
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["rollout"].batch_size[0] == 10
    mappo = namespace["mappo"]  # the multi-agent PPO tutorial's env: one group of both agents
    assert mappo.group_map == {"agents": ["master", "slave"]}
    assert mappo.rollout(3)["agents", "observation"].shape == (3, 2, 20)
    assert namespace["vec"].observation_space.shape == (20,)


def test_readable_info_consumers_refuse_numeric_infos():
    """The reward wrappers and the rollout read termination_reason names and the reward_terms
    dict: built on numeric infos they say so instead of silently missing a failure."""
    from baselines import AdmittancePolicy
    from cable_comanip_env.analysis.rollout import rollout
    from cable_comanip_env.reward_wrappers import termination_penalty

    numeric = cable_comanip_env.parallel_env(info_format="numeric")
    for build in (lambda: termination_penalty(numeric),
                  lambda: rollout(numeric, AdmittancePolicy(numeric).act, seed=0)):
        with pytest.raises(ValueError, match="info_format='readable'"):
            build()


@pytest.mark.parametrize("env_id", ["CableComanip/SlaveOnly-v0", "CableComanip/Centralized-v0"])
def test_views_on_numeric_infos_give_numbers_only(env_id):
    """A view on numeric infos keeps numbers and arrays only, and still sees a divergence."""
    view = gym.make(env_id, info_format="numeric")
    view.reset(seed=0)
    _, _, _, _, info = view.step(np.zeros(view.action_space.shape, np.float32))
    assert all(isinstance(v, (int, float, np.ndarray, np.number)) for v in info.values()), info
    core = view.unwrapped.parallel_env
    core.physics.data.qvel[:] = 1.0e300
    _, reward, terminated, _, info = view.step(np.zeros(view.action_space.shape, np.float32))
    assert terminated and reward == 0.0
    assert cable_comanip_env.TERMINATION_REASONS[info["termination_code"]] == "non_finite_state"


# ----------------------------------------------------------------------------- threads
def _hold_inside(owner, name: str):
    """Patch ``owner.<name>`` so that its first call waits inside (until released); later calls pass."""
    original = getattr(owner, name)
    inside, release = threading.Event(), threading.Event()
    calls = []

    def waiting(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            inside.set()
            release.wait(timeout=30)
        return original(*args, **kwargs)

    setattr(owner, name, waiting)
    return inside, release


def _call_while_another_thread_steps(env, physics, actions, calls, inside_call="step"):
    """Start a step in a thread, held inside the physics' method `inside_call`; meanwhile make
    `calls` from this thread."""
    inside, release = _hold_inside(physics, inside_call)
    results = []
    worker = threading.Thread(target=lambda: results.append(env.step(actions)), daemon=True)
    worker.start()
    try:
        assert inside.wait(timeout=30), "the stepping thread never reached the physics"
        for call in calls:
            with pytest.raises(RuntimeError, match="not thread-safe.*one env per thread"):
                call()
    finally:
        release.set()
        worker.join(timeout=30)
    assert not worker.is_alive() and len(results) == 1  # the first thread's step ran undisturbed
    env.step(actions)  # and, once it is out, any thread may call again


def test_a_second_thread_in_the_parallel_env_gets_a_clear_error():
    env = cable_comanip_env.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    actions = {a: np.zeros(3, np.float32) for a in env.possible_agents}
    # The single env's step runs the physics and the task in one compiled call; it is held where
    # it writes the robots' commands, just before.
    _call_while_another_thread_steps(env, env.physics, actions,
                                     [lambda: env.step(actions), lambda: env.reset(seed=1), env.render],
                                     inside_call="write_commands")


def test_a_second_thread_in_the_batched_env_gets_a_clear_error():
    batch = cable_comanip_env.batched_env(2)
    batch.reset(seed=0)
    actions = {a: np.zeros((2, 3), np.float32) for a in batch.possible_agents}
    _call_while_another_thread_steps(batch, batch._physics, actions,
                                     [lambda: batch.step(actions), lambda: batch.reset(seed=1)])


_THREADS_SCRIPT = textwrap.dedent("""
    import sys, threading
    import numpy as np
    import cable_comanip_env

    batched = sys.argv[1] == "batched"
    env = (cable_comanip_env.batched_env(4, time_limit=0.5) if batched
           else cable_comanip_env.parallel_env(time_limit=0.5))
    env.reset(seed=0)
    shape = (4, 3) if batched else (3,)
    counts = {"ok": 0, "refused": 0}
    lock = threading.Lock()

    def work(k):
        rng = np.random.default_rng(k)
        for _ in range(300):
            try:
                if batched or env.agents:
                    env.step({a: rng.uniform(-1, 1, shape).astype(np.float32) for a in env.possible_agents})
                else:
                    env.reset()
                outcome = "ok"
            except RuntimeError as error:
                if "not thread-safe" not in str(error) and "finished episode" not in str(error):
                    raise
                outcome = "refused" if "not thread-safe" in str(error) else "ok"
            with lock:
                counts[outcome] += 1

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    print("counts:", counts["ok"] + counts["refused"], counts["refused"] > 0, flush=True)
""")


@pytest.mark.parametrize("kind", ["parallel", "batched"])
def test_threads_stepping_one_env_are_refused_without_a_crash(kind):
    result = subprocess.run([sys.executable, "-c", _THREADS_SCRIPT, kind], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, f"exit code {result.returncode}: {result.stderr[-2000:]}"
    assert "counts: 1200 " in result.stdout, result.stdout  # every call returned or was refused


# ----------------------------------------------------------------------------- headless conformance
@pytest.fixture
def headless(monkeypatch):
    """A machine without a display: MUJOCO_GL=egl, neither DISPLAY nor WAYLAND_DISPLAY (Linux)."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("a headless machine is modelled by Linux's display variables")


@needs_gl
def test_pettingzoo_render_test_passes_headless_with_default_arguments(headless):
    render_test(cable_comanip_env.env)


@needs_gl
@pytest.mark.parametrize("env_id", sorted(GYM_IDS))
def test_gymnasium_check_env_passes_headless_with_default_arguments(headless, env_id):
    check_env(gym.make(env_id, time_limit=1.0).unwrapped)


def test_human_is_listed_only_where_a_display_can_open_it(headless):
    assert available_render_modes({"DISPLAY": ":0"}, "linux") == ["rgb_array", "human"]
    assert available_render_modes({"WAYLAND_DISPLAY": "wayland-0"}, "linux") == ["rgb_array", "human"]
    assert available_render_modes({}, "darwin") == available_render_modes({}, "win32") == ["rgb_array", "human"]
    assert available_render_modes({}, "linux") == ["rgb_array"]
    assert available_render_modes({"DISPLAY": ":0", "MUJOCO_GL": "egl"}, "linux") == ["rgb_array"]
    # Here (headless): not listed, still accepted, and render() says why it cannot open.
    env = cable_comanip_env.parallel_env(render_mode="human")
    view = gym.make("CableComanip/SlaveOnly-v0", render_mode="human")
    assert env.metadata["render_modes"] == view.metadata["render_modes"] == ["rgb_array"]
    assert cable_comanip_env.env().metadata["render_modes"] == ["rgb_array"]
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="MUJOCO_GL=egl.*rgb_array"):
        env.render()
