"""The batched env (``cable_comanip_env.batched_env``) against the single env it batches.

Every copy must run exactly the episodes of a single ``parallel_env(info_format="numeric")``
reset with seed ``s + i`` and then reset without a seed after each episode: the MuJoCo states and
the observations bit for bit (the batch is documented bit-identical to a loop of ``mj_step``; the
positions and velocities are the state's numbers and the cable forces, computed from it with
MuJoCo's formulas, have rounded to the same float32 in every run so far), rewards and infos to
1e-10 (NumPy and Python float arithmetic round differently in the last bits; 1e-10 is far above
that and far below any physical difference).

Quadrotors (``robot_model="quadrotor"``) run their inner loop over the copies on inputs the batch
computes from the state (the attitude from the quaternion, the cable forces by the spring's
formula), which equal the single env's MuJoCo read-outs to rounding (~1e-16 relative) rather than
bit for bit; those differences stay at rounding size along the trajectories (about 5e-15 m in the
positions after 1,000 steps of the baseline, 1e-13 in the infos under random pushes). So their
tolerances are :data:`QUADROTOR_TOLERANCE` on rewards and infos and, on observations, one float32
rounding step (a position off by 1e-15 may round to the neighbouring float32).
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.envs.batched import BatchedCableEnv, staggered_lengths
from cable_comanip_env.task.kernels import clip_finite_commands
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.sim.batched_physics import default_threads
from cable_comanip_env.sim.readouts import quaternion_rotation

AGENTS = ("master", "slave")
TOLERANCE = 1e-10
#: Rewards and infos of quadrotor copies against single envs (see the module docstring): four orders
#: of magnitude above the differences measured, six below a millimetre or a millinewton.
QUADROTOR_TOLERANCE = 1e-9
#: Observations of quadrotor copies: one float32 step of the value (2^-23 relative), or 1e-9 absolute.
QUADROTOR_OBS_RTOL, QUADROTOR_OBS_ATOL = 2.0 ** -23, 1e-9
TARGET = {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, math.pi / 8, math.pi / 7]}


def _assert_rows_equal(batched: dict, single: dict, row: int, what: str, tolerance: float = TOLERANCE) -> None:
    """One copy's numeric infos against a single env's (same keys, same values)."""
    assert set(single) <= set(batched), f"{what}: missing keys {set(single) - set(batched)}"
    for key, value in single.items():
        got = batched[key][row]
        # A plain comparison first (this runs some 20,000 times per test; numpy.testing's costs 0.1-0.3 ms
        # a call), numpy.testing's for anything else: its verdict and message decide.
        if (type(value) is float and abs(float(got) - value) <= tolerance) or (type(value) in (bool, int)
                                                                             and got == value):
            continue
        np.testing.assert_allclose(got, value, rtol=0, atol=tolerance, err_msg=f"{what}: {key}")


def _run_against_singles(scenario: str, overrides: dict, num_envs: int = 3, steps: int = 150, seed: int = 7,
                         scale: float = 1.5, num_threads=None, policy: str = "random") -> int:
    """Step a batched env and one single env per copy with the same actions (random ones with
    sustained pushes, or ``policy="baseline"``: the admittance baseline on the batch's observations
    plus 0.2 of random noise); return how many episodes ended (so that callers can require resets
    to have been exercised). Quadrotor scenarios are compared to their tolerances."""
    batched = cable_comanip_env.batched_env(num_envs, scenario, num_threads=num_threads, **overrides)
    singles = [CableComanipEnv(scenario, info_format="numeric", **overrides) for _ in range(num_envs)]
    tolerance, obs_rtol, obs_atol = TOLERANCE, 0.0, 0.0
    if overrides.get("robot_model") == "quadrotor":
        tolerance, obs_rtol, obs_atol = QUADROTOR_TOLERANCE, QUADROTOR_OBS_RTOL, QUADROTOR_OBS_ATOL

    def same_observations(got, want, what):
        if obs_rtol == obs_atol == 0.0 and np.array_equal(got, want):  # the fast verdict of the common case
            return
        np.testing.assert_allclose(got, want, rtol=obs_rtol, atol=obs_atol, err_msg=what)

    agents = tuple(batched.possible_agents)
    observations, infos = batched.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=seed + i)
        for agent in agents:
            same_observations(observations[agent][i], obs[agent], "reset")
            _assert_rows_equal(infos[agent], info[agent], i, "reset", tolerance)
    baseline = AdmittancePolicy(batched._template) if policy == "baseline" else None
    rng = np.random.default_rng(0)
    ended = 0
    push = {a: np.zeros((num_envs, 3)) for a in agents}
    for t in range(steps):
        if baseline is not None:
            actions = {a: (u + 0.2 * rng.uniform(-1.0, 1.0, u.shape)).astype(np.float32)
                       for a, u in baseline.act_batch(observations).items()}
        else:
            if t % 15 == 0:  # a sustained push in a random direction now and then: terminations
                push = {a: rng.choice([-1.0, 0.0, 0.0, 1.0], (num_envs, 3)) for a in agents}
            actions = {a: (rng.uniform(-scale, scale, (num_envs, 3)) + push[a]).astype(np.float32) for a in agents}
        observations, rewards, terminations, truncations, infos = batched.step(actions)
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, info = env.step({a: actions[a][i] for a in agents})
            done = terminated["master"] or truncated["master"]
            for agent in agents:
                assert terminations[agent][i] == terminated[agent] and truncations[agent][i] == truncated[agent]
                assert abs(rewards[agent][i] - reward[agent]) <= tolerance
                assert infos[agent]["_final_obs"][i] == done if "_final_obs" in infos[agent] else not done
                if done:
                    same_observations(infos[agent]["final_obs"][i], obs[agent], f"final step {t}")
                    _assert_rows_equal(infos[agent]["final_info"], info[agent], i, f"final step {t}", tolerance)
                else:
                    same_observations(observations[agent][i], obs[agent], f"step {t}")
                    _assert_rows_equal(infos[agent], info[agent], i, f"step {t}", tolerance)
            if done:
                ended += 1
                obs, info = env.reset()
                for agent in agents:
                    same_observations(observations[agent][i], obs[agent], f"autoreset at step {t}")
                    _assert_rows_equal(infos[agent], info[agent], i, f"autoreset at step {t}", tolerance)
    batched.close()
    return ended


# ------------------------------------------------------------------------------- equality
@pytest.mark.parametrize("scenario, overrides", [
    ("paper_regulation", {}),
    ("paper_noise", {}),
    ("paper_regulation", {"reward": {"action_rate": 0.1, "tension_band": 0.2, "storage": 0.5}}),
    ("paper_regulation", {"reward": {"action_rate": 0.1, "tension_band": 0.2, "storage": 0.5, "mode": "individual"}}),
    ("paper_regulation", {"time_limit": 0.7, "internal_force": 0.0}),
    ("paper_regulation", {"gains": {"slave": {"inertia": [[1.0, 0.2, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 1.0]]}}}),
    ("paper_noise", {"disturbances": {"observation_delay": 0.04, "force_delay": 0.02, "force_bias": [0.1, 0.0, -0.2],
                                      "force_bias_std": 0.3}}),
    ("paper_regulation", {"disturbances": {"force_delay": 0.06}}),
    ("paper_regulation", {"num_robots": 3, "load": {"shape": "plate"}}),
    ("paper_regulation", {"num_robots": 4, "load": {"shape": "point"}, "reward": {"mode": "individual"}}),
    ("paper_regulation", {"num_robots": 3, "load": {"shape": "beam"}, "internal_force": -1.0}),
])
def test_each_copy_equals_a_single_env(scenario, overrides):
    """The batched env's copies (one MuJoCo batch, the task's kernels on the batch) against single
    envs (one copy each) with the same seeds and actions."""
    batched = cable_comanip_env.batched_env(1, scenario, **overrides)
    assert batched.backend == "mujoco.batch" and batched.fallback_reason is None
    assert _run_against_singles(scenario, overrides) >= 3  # episodes ended and copies were reset


@pytest.mark.parametrize("overrides, policy", [
    ({"robot_model": "quadrotor"}, "random"),
    ({"robot_model": "quadrotor", "time_limit": 1.0, "internal_force": 1.5}, "baseline"),
    # motors with rising and falling time constants, body drag, a "+" layout, unclamped rotors on one robot
    ({"robot_model": "quadrotor", "robots": {"master": {"airframe": "hummingbird"},
                                             "slave": {"airframe": "hummingbird", "rotor_saturation": False}}},
     "random"),
])
def test_each_quadrotor_copy_equals_a_single_env(overrides, policy):
    """Quadrotors on the batch: every copy's inner loop before every substep; each copy against a
    single env with the same seed and actions, through terminations (random pushes) or time limits
    (the baseline), and the autoresets after them."""
    batched = cable_comanip_env.batched_env(1, "paper_regulation", **overrides)
    assert batched.backend == "mujoco.batch" and batched.fallback_reason is None
    assert batched._physics is not None and batched._physics.inner_loop is not None
    assert _run_against_singles("paper_regulation", overrides, policy=policy) >= 3


def test_quadrotor_thrusts_are_the_rotor_thrusts_the_last_substep_applied():
    batched = cable_comanip_env.batched_env(2, robot_model="quadrotor")
    batched.reset(seed=0)
    _, _, _, _, infos = batched.step({a: np.full((2, 3), 0.3, np.float32) for a in AGENTS})
    physics = batched._physics
    assert physics is not None
    first = physics.template.robot_model.thrust_activations
    thrusts = np.stack([physics.batch.bind("act")[:, i:i + 4].sum(axis=1) for i in first], axis=1)
    for k, agent in enumerate(AGENTS):
        np.testing.assert_array_equal(infos[agent]["thrust"], thrusts[:, k])
        assert (infos[agent]["thrust"] > 5.0).all()  # each robot carries its weight and its cable's pull


def test_quadrotor_inputs_agree_with_mujocos_own():
    """The inner loop's attitude and cable forces, computed from the state rows, against MuJoCo's
    xmat and spring forces of the same states."""
    batched = cable_comanip_env.batched_env(3, robot_model="quadrotor")
    batched.reset(seed=2)
    rng = np.random.default_rng(3)
    for _ in range(20):
        batched.step({a: rng.uniform(-1, 1, (3, 3)) for a in AGENTS})
    physics = batched._physics
    assert physics is not None
    template = physics.template
    readouts = physics.readouts()
    for i in range(3):
        data = batched.batch.get_data(i)
        mujoco.mj_forward(batched.model, data)
        for k, agent in enumerate(AGENTS):
            q = template._robot_q_list[3 * k] + 3
            rotation = np.array(quaternion_rotation(*data.qpos[q:q + 4])).reshape(3, 3)
            np.testing.assert_allclose(rotation, data.body(agent).xmat.reshape(3, 3), rtol=0, atol=1e-14)
        spring = -data.qfrc_spring[template._robot_v_list].reshape(-1, 3)
        np.testing.assert_allclose(readouts.cable_forces[i], spring, rtol=0, atol=1e-12)
        assert np.abs(spring).max() > 1.0


def _steps_after_holding_copy_0(env, reference, seed):
    """Step two identical batched envs of 2 copies alike, except that `env` holds copy 0 for one
    step (a different action, which copy 1 takes); then yield 4 pairs of (env's, reference's)
    observations of further steps alike: copy 0 must go on as the reference's, copy 1 not."""
    env.reset(seed=seed)
    reference.reset(seed=seed)
    actions = [{a: np.full((2, 3), u, np.float32) for a in AGENTS} for u in (0.4, -0.3, 0.2)]
    env.step(actions[0])
    reference.step(actions[0])
    env.step(actions[1], hold=np.array([True, False]))  # copy 0 skips this step
    for _ in range(4):
        yield env.step(actions[2])[0], reference.step(actions[2])[0]


def test_held_copies_keep_their_sensor_buffers():
    """A held copy's delayed measurements stay with its state: afterwards it measures on as if the
    held step had not happened."""
    overrides = {"disturbances": {"observation_delay": 0.06, "force_bias_std": 0.2}}
    env = cable_comanip_env.batched_env(2, **overrides)
    reference = cable_comanip_env.batched_env(2, **overrides)
    assert env.backend == "mujoco.batch"
    for observations, want in _steps_after_holding_copy_0(env, reference, seed=8):
        for agent in AGENTS:
            np.testing.assert_array_equal(observations[agent][0], want[agent][0])
    assert not np.array_equal(observations["master"][1], want["master"][1])  # copy 1 did take the other step


def test_held_quadrotor_copies_keep_their_inner_loop():
    """A held copy's references stay with its state: afterwards it flies on as if the held step
    had not happened (a copy whose references moved on would not)."""
    env = cable_comanip_env.batched_env(2, robot_model="quadrotor")
    reference = cable_comanip_env.batched_env(2, robot_model="quadrotor")
    *_, (observations, want) = _steps_after_holding_copy_0(env, reference, seed=6)  # the last of the steps
    for agent in AGENTS:
        np.testing.assert_array_equal(observations[agent][0], want[agent][0])
    np.testing.assert_array_equal(env.state()[0], reference.state()[0])
    assert not np.array_equal(env.state()[1], reference.state()[1])  # copy 1 did take the other step


@pytest.mark.parametrize("scenario, overrides, reason", [
    ("paper_transport", {}, "transport"),
    ("paper_regulation", {"disturbances": {"actuation_lag": 0.05}}, "actuation lag"),
])
def test_other_scenarios_run_on_the_loop_backend_with_the_same_results(scenario, overrides, reason):
    batched = cable_comanip_env.batched_env(2, scenario, **overrides)
    assert batched.backend == "loop" and reason in batched.fallback_reason
    _run_against_singles(scenario, {**overrides, "time_limit": 0.5}, num_envs=2, steps=40)


def test_the_shared_observation_format_pads_and_tags():
    batched = cable_comanip_env.batched_env(2, observation_format="shared")
    single = CableComanipEnv(observation_format="shared")
    observations, _ = batched.reset(seed=3)
    for i in range(2):
        obs, _ = single.reset(seed=3 + i)
        for agent in AGENTS:
            np.testing.assert_array_equal(observations[agent][i], obs[agent])
            assert batched.observation_space(agent) == single.observation_space(agent)
    assert batched.observation_layout("slave")["agent_id"] == single.observation_layout("slave")["agent_id"]


def test_threads_do_not_change_results():
    outputs = []
    for threads in (1, 2):
        env = cable_comanip_env.batched_env(5, num_threads=threads)
        env.reset(seed=1)
        rng = np.random.default_rng(2)
        for _ in range(30):
            observations, rewards, *_ = env.step({a: rng.uniform(-1, 1, (5, 3)) for a in AGENTS})
        outputs.append((observations, rewards, env.state()))
    for agent in AGENTS:
        np.testing.assert_array_equal(outputs[0][0][agent], outputs[1][0][agent])
        np.testing.assert_array_equal(outputs[0][1][agent], outputs[1][1][agent])
    np.testing.assert_array_equal(outputs[0][2], outputs[1][2])


def test_default_threads_are_one_per_4_copies_at_most_the_cpus(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert [default_threads(n) for n in (1, 3, 4, 7, 8, 32, 1024)] == [1, 1, 1, 1, 2, 2, 2]
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(16)), raising=False)
    assert [default_threads(n) for n in (8, 32, 64, 1024)] == [2, 8, 16, 16]
    assert cable_comanip_env.batched_env(32).num_threads == 8


def test_state_is_each_copys_single_env_state():
    batched = cable_comanip_env.batched_env(3)
    singles = [CableComanipEnv() for _ in range(3)]
    batched.reset(seed=4)
    for i, env in enumerate(singles):
        env.reset(seed=4 + i)
    actions = {a: np.full((3, 3), 0.3, np.float32) for a in AGENTS}
    for _ in range(5):
        batched.step(actions)
        for i, env in enumerate(singles):
            env.step({a: actions[a][i] for a in AGENTS})
    state = batched.state()
    assert state.shape == (3,) + batched.state_space.shape and state.dtype == np.float32
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(state[i], env.state())


# ------------------------------------------------------------------------------- seeds and resets
def test_seeds_per_copy_and_generators_that_continue():
    batched = cable_comanip_env.batched_env(3)
    first, _ = batched.reset(seed=[10, 20, 30])
    singles = [CableComanipEnv() for _ in range(3)]
    for i, seed in enumerate([10, 20, 30]):
        np.testing.assert_array_equal(first["master"][i], singles[i].reset(seed=seed)[0]["master"])
    again, _ = batched.reset()  # no seed: each copy's generator continues, as a single env's
    for i in range(3):
        np.testing.assert_array_equal(again["master"][i], singles[i].reset()[0]["master"])
    assert not np.array_equal(first["master"], again["master"])
    same, _ = batched.reset(seed=10)  # an int seeds copy i with 10 + i
    np.testing.assert_array_equal(same["master"][0], first["master"][0])


def test_reset_options_apply_to_every_copy():
    batched = cable_comanip_env.batched_env(2)
    observations, infos = batched.reset(options={"initial_state": TARGET})
    single = CableComanipEnv()
    obs, info = single.reset(options={"initial_state": TARGET})
    for i in range(2):
        np.testing.assert_array_equal(observations["slave"][i], obs["slave"])


@pytest.mark.parametrize("initial, reason", [
    ({"robot_positions": {"master": [0.7, 0.5, 4.0], "slave": [0.0, 0.0, 1.5]}}, "cable_broken"),
    ({"robot_positions": {"master": [0.6, 0.6, 1.0], "slave": [0.62, 0.6, 1.0]}}, "robot_collision"),
    ({"robot_positions": {"master": [0.3, 0.3, 0.25], "slave": [0.0, 0.0, 1.5]}}, "robot_hit_beam"),
    ({"load_position": [0.3, 0.3, 0.2], "load_velocity": [0.0, 0.0, 60.0]}, "overspeed"),
    ({"load_position": [9.9, 0.3, 0.2]}, "load_left_workspace"),
])
def test_terminations_match_the_single_env(initial, reason):
    options = {"initial_state": {**TARGET, **initial}}
    batched = cable_comanip_env.batched_env(2)
    single = CableComanipEnv(info_format="numeric")
    batched.reset(seed=0, options=options)
    single.reset(seed=0, options=options)
    for _ in range(20):
        zeros = {a: np.zeros(3, np.float32) for a in AGENTS}
        _, _, terminated, _, info = single.step(zeros)
        _, _, terminations, _, infos = batched.step({a: np.zeros((2, 3), np.float32) for a in AGENTS})
        np.testing.assert_array_equal(terminations["master"], [terminated["master"]] * 2)
        if terminated["master"]:
            break
    code = cable_comanip_env.TERMINATION_REASONS.index(reason)
    assert info["master"]["termination_code"] == code
    np.testing.assert_array_equal(infos["master"]["final_info"]["termination_code"], [code, code])
    assert infos["master"]["_final_obs"].all()
    assert (infos["master"]["termination_code"] == 0).all()  # the rows are the new episodes' resets


def test_a_diverging_copy_ends_with_finite_numbers(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    batched = cable_comanip_env.batched_env(3)
    single = CableComanipEnv(info_format="numeric")
    batched.reset(seed=0)
    single.reset(seed=1)
    zeros = {a: np.zeros((3, 3), np.float32) for a in AGENTS}
    batched.step(zeros)
    single.step({a: zeros[a][1] for a in AGENTS})
    batched._physics.qvel[1] = 1.0e300  # a state MuJoCo will refuse, in copy 1 only
    single.data.qvel[:] = 1.0e300
    observations, rewards, terminations, truncations, infos = batched.step(zeros)
    obs, reward, terminated, _, info = single.step({a: zeros[a][1] for a in AGENTS})
    code = cable_comanip_env.TERMINATION_REASONS.index("non_finite_state")
    np.testing.assert_array_equal(terminations["slave"], [False, True, False])
    for agent in AGENTS:
        assert infos[agent]["final_info"]["termination_code"][1] == code == info[agent]["termination_code"]
        _assert_rows_equal(infos[agent]["final_info"], info[agent], 1, "diverged")
        np.testing.assert_array_equal(infos[agent]["final_obs"][1], obs[agent])
        assert rewards[agent][1] == 0.0 == reward[agent]
        assert np.isfinite(observations[agent]).all() and np.isfinite(rewards[agent]).all()
        assert all(np.isfinite(np.asarray(v, float)).all() for v in infos[agent]["final_info"].values())
    assert np.isfinite(batched.state()).all()
    batched.step(zeros)  # the diverged copy was reset and runs on


# ------------------------------------------------------------------------------- the interface
def test_interface_exposes_the_batch():
    env = cable_comanip_env.batched_env(4, num_threads=2)
    assert isinstance(env, BatchedCableEnv)
    assert env.num_envs == 4 and env.num_threads == 2 and env.frame_skip == 10 and env.dt == pytest.approx(0.02)
    assert env.model.nq == CableComanipEnv().model.nq
    assert env.metadata["autoreset_mode"] == "same_step"
    assert env.possible_agents == list(AGENTS)
    assert env.observation_space("master").shape == (18,) and env.action_space("slave").shape == (3,)
    observations, infos = env.reset(seed=0)
    assert observations["slave"].shape == (4, 15) and observations["slave"].dtype == np.float32
    assert all(value.shape == (4,) for value in infos["master"].values())
    _, rewards, terminations, truncations, infos = env.step({a: np.zeros((4, 3)) for a in AGENTS})
    assert rewards["master"].shape == (4,) and terminations["slave"].dtype == bool
    assert truncations["slave"].shape == (4,) and "final_obs" not in infos["master"]
    assert all(np.asarray(value).dtype.kind in "biuf" for value in infos["master"].values())  # numbers only
    assert "mujoco.batch" in repr(env)
    env.close()


def test_max_cycles_truncates_every_copy():
    env = cable_comanip_env.batched_env(2, max_cycles=3)
    env.reset(seed=0)
    for step in range(3):
        _, _, terminations, truncations, infos = env.step({a: np.zeros((2, 3)) for a in AGENTS})
    assert truncations["master"].all() and not terminations["master"].any()
    assert infos["master"]["_final_obs"].all() and (infos["master"]["time"] == 0.0).all()


@pytest.mark.parametrize("num_envs, length, expected", [
    (4, 20, [5, 10, 15, 20]), (3, 10, [4, 7, 10]), (1, 7, [7]), (5, 3, [1, 2, 2, 3, 3]),
])
def test_staggered_lengths_spread_the_first_episodes_evenly(num_envs, length, expected):
    np.testing.assert_array_equal(staggered_lengths(num_envs, length), expected)


def test_staggered_lengths_of_the_training_layout():
    lengths = staggered_lengths(32, 2000)  # 32 copies of the paper's 40-s episode at 50 Hz
    assert lengths[0] == 63 and lengths[-1] == 2000 and (lengths >= 1).all()
    assert set(np.diff(lengths)) == {62, 63}  # L / N = 62.5 steps apart
    assert np.allclose(lengths, np.arange(1, 33) * 62.5, atol=0.5)


def test_stagger_starts_truncates_each_first_episode_early_and_then_runs_the_single_env():
    """Copy i's first episode is the single env's with seed s + i, truncated after ceil((i + 1) L / N)
    steps; its later episodes are the single env's next ones (reset without a seed), full length."""
    num_envs, length, seed = 4, 12, 3
    batched = cable_comanip_env.batched_env(num_envs, stagger_starts=True, max_cycles=length)
    singles = [CableComanipEnv(info_format="numeric", max_cycles=length) for _ in range(num_envs)]
    assert batched.stagger_starts
    observations, _ = batched.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(observations["master"][i], obs["master"])
    first = staggered_lengths(num_envs, length)  # 3, 6, 9, 12
    elapsed = np.zeros(num_envs, int)
    ends = [[] for _ in range(num_envs)]
    rng = np.random.default_rng(1)
    for t in range(1, 3 * length + 1):
        actions = {a: rng.uniform(-0.3, 0.3, (num_envs, 3)) for a in AGENTS}
        observations, rewards, terminations, truncations, infos = batched.step(actions)
        assert not terminations["master"].any()
        for i, env in enumerate(singles):
            obs, reward, _, truncated, info = env.step({a: actions[a][i] for a in AGENTS})
            elapsed[i] += 1
            cut = truncations["master"][i]
            # the single env truncates at its own limit only; the batched copy also at its staggered first one
            assert cut == (truncated["master"] or (not ends[i] and elapsed[i] == first[i]))
            assert abs(rewards["master"][i] - reward["master"]) <= TOLERANCE
            if cut:
                ends[i].append(t)
                np.testing.assert_array_equal(infos["master"]["final_obs"][i], obs["master"])
                np.testing.assert_allclose(infos["master"]["final_info"]["time"][i], info["master"]["time"])
                obs, _ = env.reset()
                elapsed[i] = 0
            np.testing.assert_array_equal(observations["master"][i], obs["master"])
    # every copy's first episode ends at its staggered length, the later ones L steps apart
    assert ends == [[first[i] + k * length for k in range(3) if first[i] + k * length <= 3 * length]
                    for i in range(num_envs)]
    batched.reset(seed=seed)  # a new reset staggers again
    for _ in range(first[0]):
        *_, truncations, _ = batched.step({a: np.zeros((num_envs, 3)) for a in AGENTS})
    assert truncations["master"].tolist() == [True, False, False, False]


def test_without_stagger_every_copy_runs_the_full_length():
    env = cable_comanip_env.batched_env(3, max_cycles=4)
    assert not env.stagger_starts
    env.reset(seed=0)
    for _ in range(3):
        *_, truncations, _ = env.step({a: np.zeros((3, 3)) for a in AGENTS})
        assert not truncations["master"].any()


# ------------------------------------------------------------------------------- bad input
def _snapshot(env: BatchedCableEnv):
    return (env._physics.batch.state.copy(), [o.copy() for o in env._observations], env._steps.copy(),
            [rng.bit_generator.state for rng in env._rngs], env._limits.copy())


def _assert_unchanged(env, before):
    after = _snapshot(env)
    np.testing.assert_array_equal(before[0], after[0])
    for a, b in zip(before[1], after[1]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(before[2], after[2])
    assert before[3] == after[3]
    np.testing.assert_array_equal(before[4], after[4])


@pytest.mark.parametrize("actions, match", [
    ({"master": np.zeros((3, 3))}, "missing"),
    ({"master": np.zeros((3, 3)), "slave": np.zeros((3, 3)), "ghost": np.zeros((3, 3))}, "unknown"),
    ({"master": np.zeros((2, 3)), "slave": np.zeros((3, 3))}, "shape"),
    ({"master": np.zeros((3, 3)), "slave": np.zeros(3)}, "shape"),
    ({"master": np.full((3, 3), np.nan), "slave": np.zeros((3, 3))}, "not finite"),
    ({"master": np.zeros((3, 3)), "slave": np.full((3, 3), np.inf)}, "not finite"),
    ({"master": np.full((3, 3), "a"), "slave": np.zeros((3, 3))}, "real numbers"),
    ({"master": np.zeros((3, 3), complex), "slave": np.zeros((3, 3))}, "real numbers"),
    ({"master": [[object()] * 3] * 3, "slave": np.zeros((3, 3))}, "real numbers"),
    (np.zeros((3, 2, 3)), "dict"),
])
def test_bad_actions_are_refused_and_change_nothing(actions, match):
    env = cable_comanip_env.batched_env(3)
    env.reset(seed=0)
    before = _snapshot(env)
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    _assert_unchanged(env, before)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, [1, 2], [1, 2, -3], [0.5, 1, 2], object()])
def test_bad_seeds_are_refused_and_change_nothing(seed):
    env = cable_comanip_env.batched_env(3)
    env.reset(seed=0)
    before = _snapshot(env)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
    _assert_unchanged(env, before)


def test_bad_options_are_refused_and_change_nothing():
    env = cable_comanip_env.batched_env(3)
    env.reset(seed=0)
    before = _snapshot(env)
    with pytest.raises(ValueError):
        env.reset(options={"initial_state": {"load_position": [np.nan, 0, 0], "load_rpy": [0, 0, 0]}})
    _assert_unchanged(env, before)


@pytest.mark.parametrize("kwargs, match", [
    ({"num_envs": 0}, "num_envs"), ({"num_envs": -2}, "num_envs"), ({"num_envs": True}, "num_envs"),
    ({"num_envs": 2.0}, "num_envs"), ({"num_envs": 10**9}, "num_envs"), ({"num_envs": "4"}, "num_envs"),
    ({"num_envs": 2, "num_threads": 0}, "num_threads"), ({"num_envs": 2, "num_threads": 1.5}, "num_threads"),
    ({"num_envs": 2, "observation_format": "global"}, "observation_format"),
    ({"num_envs": 2, "no_such_field": 1.0}, "no_such_field"),
    ({"num_envs": 2, "max_cycles": 0}, "max_cycles"),
    ({"num_envs": 2, "stagger_starts": "yes"}, "stagger_starts"),
    ({"num_envs": 2, "stagger_starts": 1}, "stagger_starts"),
])
def test_bad_constructor_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cable_comanip_env.batched_env(**kwargs)


def test_step_before_reset_and_unknown_agents():
    env = cable_comanip_env.batched_env(2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({a: np.zeros((2, 3)) for a in AGENTS})
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("ghost")


# ------------------------------------------------------------------------------- read-outs and final states
def test_computed_read_outs_agree_with_mujocos_own():
    """The anchors, beam axis and cable forces the batch computes from the state (no extra MuJoCo
    stage) agree with MuJoCo's sensors and spring forces of the same states, to rounding."""
    batched = cable_comanip_env.batched_env(4)
    batched.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(40):
        batched.step({a: rng.uniform(-1, 1, (4, 3)) for a in AGENTS})
    readouts = batched._physics.readouts()
    for i in range(4):
        mujoco_data = batched.batch.get_data(i)
        mujoco.mj_forward(batched.model, mujoco_data)
        template = CableComanipEnv().physics
        template.data = mujoco_data  # a single env's named read-outs, on copy i's MjData
        np.testing.assert_allclose(readouts.anchors[i], template.anchor_positions(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(readouts.load_axis[i], template.load_rotation()[:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(readouts.cable_forces[i], template.cable_forces(), rtol=0, atol=1e-10)
        assert np.abs(readouts.cable_forces[i]).max() > 1.0  # taut cables: the comparison means something


def test_final_state_is_the_single_envs_last_state():
    batched = cable_comanip_env.batched_env(2, time_limit=0.1)
    singles = [CableComanipEnv(time_limit=0.1) for _ in range(2)]
    batched.reset(seed=3)
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    actions = {a: np.full((2, 3), 0.5, np.float32) for a in AGENTS}
    for _ in range(batched.max_episode_steps):
        _, _, _, truncations, infos = batched.step(actions)
        for i, env in enumerate(singles):
            env.step({a: actions[a][i] for a in AGENTS})
    assert truncations["master"].all()
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(infos["master"]["final_state"][i], env.state())
    assert infos["slave"]["final_state"] is infos["master"]["final_state"]
    assert not np.array_equal(batched.state()[0], singles[0].state())  # the copies run their next episodes


def test_held_copies_stay_and_a_bad_hold_is_refused():
    env = cable_comanip_env.batched_env(3, time_limit=0.2)
    reference = cable_comanip_env.batched_env(3, time_limit=0.2)
    try:
        first, _ = env.reset(seed=4)
        start = env.state()
        reference.reset(seed=4)
        actions = {a: np.full((3, 3), 0.2, np.float32) for a in env.possible_agents}
        for bad in (np.zeros(2, bool), np.zeros(3, int), np.ones((3, 1), bool)):
            with pytest.raises(ValueError, match="hold"):
                env.step(actions, hold=bad)
        observations, rewards, terminated, truncated, infos = env.step(actions, hold=np.array([False, True, False]))
        want = reference.step(actions)
        for agent in env.possible_agents:
            np.testing.assert_array_equal(observations[agent][1], first[agent][1])  # copy 1 did not move
            np.testing.assert_array_equal(observations[agent][[0, 2]], want[0][agent][[0, 2]])
            assert rewards[agent][1] == 0.0 and not terminated[agent][1] and not truncated[agent][1]
            assert infos[agent]["time"][1] == 0.0 and infos[agent]["time"][0] > 0.0
        np.testing.assert_array_equal(env.state()[1], start[1])
        np.testing.assert_array_equal(env.state()[[0, 2]], reference.state()[[0, 2]])
    finally:
        env.close()
        reference.close()


def test_the_compiled_clip_is_numpys_and_refuses_non_finite_commands_untouched():
    """`clip_finite_commands` (the action law's clip: both envs' and the reward rules') against ``np.clip`` on
    random commands, with -0.0, the bounds themselves and huge finite values; a NaN or +-inf
    anywhere returns False and leaves every entry as it was."""
    rng = np.random.default_rng(5)
    for shape in [(1, 2, 3), (64, 2, 3), (7, 6, 3), (1, 3, 2, 3)]:  # (1, payees, robots, 3): a rule's
        commands = rng.uniform(-3.0, 3.0, shape)
        commands.flat[:4] = [-0.0, 1.0, -1.0, 1e308]
        want = np.clip(commands, -1.0, 1.0)
        assert clip_finite_commands(commands)
        assert commands.tobytes() == want.tobytes()  # bit for bit, the sign of -0.0 included
    for bad in (np.nan, np.inf, -np.inf):
        commands = rng.uniform(-3.0, 3.0, (5, 3, 3))
        commands[4, 2, 1] = bad
        before = commands.copy()
        assert not clip_finite_commands(commands)
        np.testing.assert_array_equal(commands, before)


def test_every_path_clips_through_the_one_compiled_clip():
    """The single env, the batched env, both reward-rule paths and the rollouts' effort call
    `clip_finite_commands`; no module of the package clips actions with ``np.clip`` on its own
    (grep: the law lives once; the point-mass robot's clamp of MuJoCo's ``ctrl`` is MuJoCo's)."""
    import re
    from pathlib import Path

    import cable_comanip_env

    root = Path(cable_comanip_env.__file__).parent
    callers = {path.relative_to(root).as_posix() for path in root.rglob("*.py")
               if "clip_finite_commands(" in path.read_text()}
    assert {"envs/parallel.py", "envs/batched.py", "envs/batched_rewards.py", "envs/reward_wrappers.py",
            "analysis/rollout.py", "task/kernels.py"} <= callers
    for path in root.rglob("*.py"):
        for line in path.read_text().splitlines():
            if re.search(r"np\.clip\([^)]*actions", line):
                raise AssertionError(f"{path.relative_to(root)} clips actions itself: {line.strip()}")


def test_the_rows_split_over_two_threads_give_the_one_thread_numbers_bit_for_bit():
    """At 2 threads the read-outs and kernels after a batch step run on two row halves at once
    (:class:`~cable_comanip_env.sim.row_split.RowSplitter`); every number equals the one-thread
    env's to the bit, over steps with resets (short episodes) and 6 robots."""
    kw = dict(num_robots=6, load={"shape": "plate"}, task__time_limit=0.3)
    one, two = (BatchedCableEnv(39, "paper_regulation", num_threads=t, **kw) for t in (1, 2))
    assert (one._rows.threads, two._rows.threads) == (1, 2)
    two._rows.min_rows = 32  # split these 39 copies (19 and 20) as a large batch would be
    calls = []
    run = two._rows.run
    two._rows.run = lambda work, rows: (calls.append(rows), run(work, rows))[1]
    outputs = [env.reset(seed=3) for env in (one, two)]
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = {a: rng.uniform(-1.2, 1.2, (one.num_envs, 3)) for a in one.possible_agents}
        first, second = one.step(actions), two.step(actions)
        for a in one.possible_agents:
            assert first[0][a].tobytes() == second[0][a].tobytes()
            assert first[1][a].tobytes() == second[1][a].tobytes()
            for key, value in first[4][a].items():
                other = second[4][a][key]
                pairs = [(value[k], other[k]) for k in value] if isinstance(value, dict) else [(value, other)]
                for mine, theirs in pairs:  # final_info: a dict of arrays
                    assert np.asarray(mine).tobytes() == np.asarray(theirs).tobytes(), key
    assert outputs and len(calls) == 40 and set(calls) == {one.num_envs}
    one.close(), two.close()


def test_the_row_splitter_runs_both_halves_reraises_and_restarts_after_fork():
    from cable_comanip_env.sim.row_split import MIN_SPLIT_ROWS, RowSplitter

    seen = []
    splitter = RowSplitter(2)
    splitter.run(lambda a, b: seen.append((a, b)), 2 * MIN_SPLIT_ROWS)
    assert sorted(seen) == [(0, MIN_SPLIT_ROWS), (MIN_SPLIT_ROWS, 2 * MIN_SPLIT_ROWS)]
    seen.clear()
    splitter.run(lambda a, b: seen.append((a, b)), MIN_SPLIT_ROWS - 1)  # too few rows: one call here
    assert seen == [(0, MIN_SPLIT_ROWS - 1)]

    def fail_first_half(a, b):
        if a == 0:
            raise ArithmeticError("worker half")

    with pytest.raises(ArithmeticError, match="worker half"):
        splitter.run(fail_first_half, MIN_SPLIT_ROWS)
    splitter._pid = -2  # as in a forked child: the pool is made again, not reused
    old = splitter._pool
    splitter.run(lambda a, b: seen.append((a, b)), MIN_SPLIT_ROWS)
    assert splitter._pool is not old and (0, MIN_SPLIT_ROWS // 2) in seen
    splitter.close()
    assert RowSplitter(1).threads == 1 and RowSplitter(8).threads == 2
