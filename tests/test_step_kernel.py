"""The compiled step kernel (cable_comanip_env/task/_step_kernel.c) hands out what the Python path
hands out, bit for bit: every observation, reward, flag and info (types, key order and values),
the physics it leaves behind, on random actions, every termination kind, divergence, slow-path
inputs, the clients' formats, randomised plants and copies of the env."""

from __future__ import annotations

import copy
import pickle
import shlex
import shutil
import sysconfig

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.task import step_kernel
from cable_comanip_env.task.step_kernel import PURE_PYTHON_VARIABLE, kernel_parameters, kernel_support
from cable_comanip_env.task.termination import TerminationReason


def _have_compiler() -> bool:
    compiler = shlex.split(sysconfig.get_config_var("CC") or "cc")[:1]
    return bool(compiler) and shutil.which(compiler[0]) is not None


needs_kernel = pytest.mark.skipif(step_kernel.StepKernel is None, reason="the step kernel is not built")


def test_the_kernel_is_built_where_a_compiler_is():
    if not _have_compiler():
        pytest.skip("no C compiler: the package installs without its kernel (the Python path)")
    assert step_kernel.StepKernel is not None, ("the C step kernel was not built: reinstall with "
                                                "`pip install -e .` and read the build hook's warning")
    env = cable_comanip_env.parallel_env()
    assert env.step_kernel is not None and env.kernel_fallback_reason is None


def _pair(scenario="paper_regulation", **overrides):
    """The same env twice: the first on the kernel, the second on the Python path."""
    fast = cable_comanip_env.parallel_env(scenario, **overrides)
    slow = cable_comanip_env.parallel_env(scenario, **overrides)
    assert fast.step_kernel is not None, fast.kernel_fallback_reason
    slow.step_kernel = None
    return fast, slow


def assert_identical(a, b, path="step"):
    """Equal types, key orders, dtypes and values (NaN equal to NaN), recursively."""
    assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), f"{path}: keys {list(a)} != {list(b)}"
        for key in a:
            assert_identical(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, f"{path}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        np.testing.assert_array_equal(a, b, err_msg=path)
    elif isinstance(a, float):
        assert a == b or (a != a and b != b), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def _step_both(fast, slow, actions, label):
    out_fast, out_slow = fast.step(actions), slow.step(actions)
    assert_identical(out_fast, out_slow, label)
    np.testing.assert_array_equal(fast.physics.data.qpos, slow.physics.data.qpos)
    np.testing.assert_array_equal(fast.physics.data.ctrl, slow.physics.data.ctrl)
    np.testing.assert_array_equal(fast.state(), slow.state())
    assert fast.agents == slow.agents
    return out_fast


def _random_actions(rng, agents, scale, step):
    # float32 and float64 arrays, strided views too: the kernel's fast inputs
    if step % 3 == 0:
        return {a: rng.uniform(-scale, scale, 6)[::2] for a in agents}
    dtype = np.float32 if step % 3 == 1 else np.float64
    return {a: rng.uniform(-scale, scale, 3).astype(dtype) for a in agents}


@needs_kernel
@pytest.mark.parametrize("overrides", [
    {},
    {"reward": {"tension_band": 0.2, "storage": 0.5}},
    {"reward": {"tension_band": 0.2, "storage": 0.5, "mode": "individual"}},
    {"reward": {"mode": "individual", "effort": 0.3}},
    {"internal_force": -1.0, "time_limit": 0.7, "target_rpy": [0.0, 0.2, -0.4]},
    {"randomization": {"load_mass": 0.3, "anchors": 0.05, "stiffness": 0.2}},
])
def test_random_episodes_match_the_python_path(overrides):
    fast, slow = _pair(**overrides)
    rng = np.random.default_rng(7)
    assert_identical(fast.reset(seed=3), slow.reset(seed=3), "reset")
    episodes = 0
    for step in range(1500):
        scale = 3.0 if step % 400 > 300 else 1.0  # bursts of saturated commands end episodes
        _step_both(fast, slow, _random_actions(rng, fast.agents, scale, step), f"step {step}")
        if not fast.agents:
            episodes += 1
            assert_identical(fast.reset(), slow.reset(), "reset")
    assert episodes >= 2  # the comparison went through episode ends and resets


def _random_start(rng, env, spread, close):
    """A random exact start: robots up to `spread` [m] from the load (within 8 cm of each other if
    `close`), random velocities."""
    load = env.target.load_position + rng.uniform(-0.3, 0.3, 3)
    robots = load + rng.uniform(-spread, spread, (2, 3))
    if close:
        robots[1] = robots[0] + rng.uniform(-0.08, 0.08, 3)
    return {"initial_state": {
        "load_position": load, "load_rpy": rng.uniform(-0.3, 0.3, 3),
        "robot_positions": {"master": robots[0], "slave": robots[1]},
        "robot_velocities": {"master": rng.normal(0.0, 2.5, 3), "slave": rng.normal(0.0, 2.5, 3)},
        "load_velocity": rng.normal(0.0, 1.5, 3), "load_angular_velocity": rng.normal(0.0, 2.0, 3)}}


@needs_kernel
def test_every_termination_kind_matches_the_python_path():
    """Random starts end by every failure the task knows: robots anywhere around the load, close
    together, or beyond the robots' box (shrunk here: the shipped box lies beyond the breaking
    length of the cables, so a cable breaks first)."""
    rng = np.random.default_rng(11)
    seen = set()
    for small_box in (False, True):
        fast, slow = _pair()
        if small_box:
            for env in (fast, slow):
                check = env.task.check_termination
                check.robot_low, check.robot_high = [-1.0, -1.0, -0.5], [1.5, 1.5, 2.0]
                check._robot_box = (tuple(check.robot_low), tuple(check.robot_high))
            fast.step_kernel = step_kernel.StepKernel(kernel_parameters(fast.task, fast.physics))
        for episode in range(150):
            options = _random_start(rng, fast, 1.6, close=episode % 3 == 0)
            assert_identical(fast.reset(options=options), slow.reset(options=options), f"reset {episode}")
            for step in range(40):
                _, _, _, _, infos = _step_both(fast, slow, _random_actions(rng, fast.agents, 1.0, step),
                                               f"episode {episode} step {step}")
                if not fast.agents:
                    seen.add(infos["master"]["termination_reason"])
                    break
    expected = {reason.value for reason in TerminationReason} - {TerminationReason.NON_FINITE_STATE.value}
    assert expected <= seen, f"not reached: {sorted(expected - seen)}"


@needs_kernel
def test_a_diverged_state_ends_as_on_the_python_path():
    fast, slow = _pair()
    for env in (fast, slow):
        env.reset(seed=0)
        env.step({a: np.zeros(3, np.float32) for a in env.agents})
        env.physics.data.qvel[:] = 1.0e300  # a state MuJoCo refuses (it resets its data)
    out = _step_both(fast, slow, {a: np.zeros(3, np.float32) for a in fast.agents}, "diverged")
    assert out[4]["master"]["termination_reason"] == "non_finite_state" and fast.agents == []


@needs_kernel
@pytest.mark.parametrize("make_actions", [
    lambda: {"master": [0.1, -0.2, 0.3], "slave": (0.0, 0.5, -2.0)},           # lists, tuples
    lambda: {"master": np.array([0.1, 0.2, 0.3], np.float16), "slave": np.zeros(3)},  # float16
    lambda: {"master": np.array([1, 0, -1]), "slave": np.zeros(3, np.float32)},  # integers
    lambda: dict(reversed(list({"master": np.full(3, 0.4), "slave": np.full(3, -0.4)}.items()))),  # key order
])
def test_other_action_inputs_take_the_python_path_with_the_same_result(make_actions):
    fast, slow = _pair()
    fast.reset(seed=1)
    slow.reset(seed=1)
    for step in range(3):
        _step_both(fast, slow, make_actions(), f"step {step}")


@needs_kernel
@pytest.mark.parametrize("actions, message", [
    ({"master": np.array([np.nan, 0.0, 0.0], np.float32), "slave": np.zeros(3, np.float32)}, "not finite"),
    ({"master": np.array([0.0, np.inf, 0.0]), "slave": np.zeros(3)}, "not finite"),
    ({"master": np.zeros(3, np.float32)}, "slave"),
    ({"master": np.zeros(3), "slave": np.zeros(3), "pilot": np.zeros(3)}, "pilot"),
    ({"master": np.zeros(4), "slave": np.zeros(3)}, "master"),
])
def test_bad_actions_are_refused_and_change_nothing(actions, message):
    env = cable_comanip_env.parallel_env()
    env.reset(seed=2)
    env.step({a: np.full(3, 0.2, np.float32) for a in env.agents})
    before = (env.physics.data.qpos.copy(), env.physics.data.ctrl.copy(), env._steps, env.state())
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    after = (env.physics.data.qpos.copy(), env.physics.data.ctrl.copy(), env._steps, env.state())
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)


@needs_kernel
@pytest.mark.parametrize("formats", [{"info_format": "numeric"}, {"observation_format": "shared"}])
def test_the_clients_formats_match_the_python_path(formats):
    fast, slow = _pair(**formats)
    rng = np.random.default_rng(5)
    assert_identical(fast.reset(seed=9), slow.reset(seed=9), "reset")
    for step in range(200):
        _step_both(fast, slow, _random_actions(rng, fast.agents, 1.0, step), f"step {step}")
        if not fast.agents:
            assert_identical(fast.reset(), slow.reset(), "reset")


@needs_kernel
@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copy_steps_its_own_physics(duplicate):
    env = cable_comanip_env.parallel_env(randomization={"load_mass": 0.3})
    env.reset(seed=4)
    twin = duplicate(env)
    assert twin.step_kernel is not None and twin.step_kernel is not env.step_kernel
    original = env.physics.data.qpos.copy()
    reference = copy.deepcopy(env)
    reference.step_kernel = None  # the Python path on the same state
    actions = {a: np.full(3, 0.3, np.float32) for a in env.agents}
    assert_identical(twin.step(actions), reference.step(actions), "copy")
    np.testing.assert_array_equal(env.physics.data.qpos, original)  # the copy's kernel wrote its own MjData


@pytest.mark.parametrize("scenario, overrides, reason", [
    ("paper_noise", {}, "sensors"),
    ("paper_transport", {}, "reference moves"),
    ("paper_regulation", {"robot_model": "quadrotor"}, "double integrator"),
    ("paper_regulation", {"reward": {"action_rate": 0.1}}, "action rate"),
    ("paper_regulation", {"disturbances": {"load_force": [0.0, 0.0, 0.5]}}, "disturbances"),
    ("paper_regulation", {"gains": {"slave": {"inertia": [[1.0, 0.2, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 1.0]]}}},
     "diagonal"),
])
def test_configurations_beyond_the_kernel_run_the_python_path(scenario, overrides, reason):
    env = cable_comanip_env.parallel_env(scenario, **overrides)
    assert env.step_kernel is None and reason in env.kernel_fallback_reason
    assert kernel_support(env.task, env.physics) == env.kernel_fallback_reason


def test_the_environment_variable_switches_the_kernel_off(monkeypatch):
    monkeypatch.setenv(PURE_PYTHON_VARIABLE, "1")
    env = cable_comanip_env.parallel_env()
    assert env.step_kernel is None and PURE_PYTHON_VARIABLE in env.kernel_fallback_reason


@needs_kernel
@pytest.mark.parametrize("change, error", [
    (lambda p: p.pop("qpos"), KeyError),
    (lambda p: p.update(qpos=np.zeros(13, np.float32)), ValueError),
    (lambda p: p.update(qpos=[0.0] * 13), ValueError),
    (lambda p: p.update(robot_qpos=10 ** 6), ValueError),
    (lambda p: p.update(anchor_sensors=-1), ValueError),
    (lambda p: p.update(breaking=[1.0]), ValueError),
    (lambda p: p.update(agents=["master"]), ValueError),
    (lambda p: p.update(commands=[[0.0] * 40, [0.0] * 6]), ValueError),
])
def test_the_kernel_refuses_bad_parameters(change, error):
    env = cable_comanip_env.parallel_env()
    params = kernel_parameters(env.task, env.physics)
    change(params)
    with pytest.raises(error):
        step_kernel.StepKernel(params)


@needs_kernel
def test_assigning_another_physics_rebinds_the_kernel():
    from cable_comanip_env.sim.physics import CablePhysics
    from cable_comanip_env.sim.robots import make_robot_model

    env = cable_comanip_env.parallel_env()
    old_kernel = env.step_kernel
    env.physics = CablePhysics(env.config, make_robot_model("quadrotor"))
    assert env.step_kernel is None and "double integrator" in env.kernel_fallback_reason
    env.physics = CablePhysics(env.config, make_robot_model("double_integrator"))
    assert env.step_kernel is not None and env.step_kernel is not old_kernel
    fast, slow = env, cable_comanip_env.parallel_env()
    slow.step_kernel = None
    assert_identical(fast.reset(seed=6), slow.reset(seed=6), "reset")
    _step_both(fast, slow, {a: np.full(3, 0.1) for a in fast.agents}, "rebound")


@needs_kernel
def test_finish_batch_refuses_bad_arrays():
    env = cable_comanip_env.batched_env(3)
    env.reset(seed=0)
    kernel, physics = env.step_kernel, env._physics
    assert kernel is not None
    states, commands, time = physics.batch.state, np.zeros((3, 6)), np.full(3, 0.02)
    q0, v0 = physics.state_qpos_column, physics.state_qvel_column
    bad_calls = [
        (states.astype(np.float32), q0, v0, commands, time),
        (states, q0, v0, np.zeros((2, 6)), time),           # rows disagree
        (states, q0, v0, np.zeros((3, 5)), time),
        (states, q0, v0, commands, np.zeros(3, np.float32)),
        (states, q0, 10 ** 6, commands, time),               # columns outside the rows
        (states, -1, v0, commands, time),
        (np.asfortranarray(np.zeros((3, states.shape[1]))), q0, v0, commands, time),
    ]
    for call in bad_calls:
        with pytest.raises(ValueError):
            kernel.finish_batch(*call)
    with pytest.raises(TypeError):
        kernel.finish_batch(states, q0, v0, commands)
    observations, rewards, codes, infos = kernel.finish_batch(states, q0, v0, commands, time)
    assert [o.shape for o in observations] == [(3, 18), (3, 15)] and codes.dtype == np.int64
    assert infos[0]["storage"] is infos[1]["storage"] and infos[0]["time"] is time


# ------------------------------------------------------------ a view's scripted partner in the kernel

def _view_pair(view_id, **overrides):
    """The same single-learner view twice: the first with its admittance partner in the kernel,
    the second with the partner acting in Python (the parallel env's kernel still runs the task)."""
    import gymnasium as gym

    fast, slow = gym.make(view_id, **overrides).unwrapped, gym.make(view_id, **overrides).unwrapped
    assert fast._scripted_token is not None
    slow._scripted_token = None
    return fast, slow


def _learner_actions(rng, step):
    """The kernel's fast inputs (float32, float64, strided), in and beyond [-1, 1]."""
    if step % 3 == 0:
        return rng.uniform(-1.5, 1.5, 6)[::2]
    return rng.uniform(-1.5, 1.5, 3).astype(np.float32 if step % 3 == 1 else np.float64)


@needs_kernel
@pytest.mark.parametrize("view_id", ["CableComanip/SlaveOnly-v0", "CableComanip/MasterOnly-v0"])
@pytest.mark.parametrize("overrides", [{}, {"info_format": "numeric"},
                                       {"robots__master__max_acceleration": 0.3,
                                        "robots__slave__max_acceleration": 0.3}])
def test_a_views_scripted_partner_in_the_kernel_matches_the_python_partner(view_id, overrides):
    """Every step of three episodes, bit for bit, the parallel env's step never called on the fast
    view, and the partner's saturation count the same (low acceleration limits saturate it)."""
    fast, slow = _view_pair(view_id, **overrides)

    def refuse(actions):
        raise AssertionError("the fast view stepped the parallel env the usual way")

    fast.parallel_env.step = refuse
    rng = np.random.default_rng(11)
    for episode in range(3):
        assert_identical(fast.reset(seed=episode), slow.reset(seed=episode), "reset")
        for step in range(3000):
            action = _learner_actions(rng, step)
            out = fast.step(action)
            assert_identical(out, slow.step(action), f"episode {episode}, step {step}")
            np.testing.assert_array_equal(fast.parallel_env.physics.data.ctrl, slow.parallel_env.physics.data.ctrl)
            if out[2] or out[3]:
                break
        assert fast.partner_policy.saturated == slow.partner_policy.saturated
    if overrides.get("robots__master__max_acceleration"):
        assert fast.partner_policy.saturated > 0


@needs_kernel
def test_other_learner_inputs_and_bad_ones_take_the_python_path():
    fast, slow = _view_pair("CableComanip/SlaveOnly-v0")
    assert_identical(fast.reset(seed=2), slow.reset(seed=2), "reset")
    for step, action in enumerate(([0.1, -0.2, 0.3], (0.0, 0.4, -0.9), np.array([1, 0, -1]),
                                   np.array([0.2, 0.1, 0.0], np.float16))):
        assert_identical(fast.step(action), slow.step(action), f"step {step}")
    core = fast.parallel_env
    before = (core.physics.data.qpos.copy(), core.physics.data.ctrl.copy(), core._steps, fast.partner_policy.saturated)
    for bad in (np.array([np.nan, 0.0, 0.0], np.float32), np.array([0.0, np.inf, 0.0]), np.zeros(4)):
        with pytest.raises(ValueError):
            fast.step(bad)
    after = (core.physics.data.qpos.copy(), core.physics.data.ctrl.copy(), core._steps, fast.partner_policy.saturated)
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)


@needs_kernel
def test_a_partner_assigned_after_construction_acts_itself():
    import gymnasium as gym

    view = gym.make("CableComanip/SlaveOnly-v0").unwrapped
    calls = []
    view.partner_policy = lambda observation: calls.append(observation) or np.zeros(3, np.float32)
    view.reset(seed=1)
    for _ in range(3):
        view.step(np.zeros(3, np.float32))
    assert len(calls) == 3


@needs_kernel
def test_write_scripted_is_the_partners_own_call_on_any_observation():
    """The law itself, on observations far beyond any episode's (saturating), float32 and float64:
    the same ctrl as the partner's call through write_actions, and its saturation flag."""
    from baselines import AdmittancePolicy

    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    kernel, ctrl = env.step_kernel, env.physics.data.ctrl
    for partner, learner in (("master", "slave"), ("slave", "master")):
        agent = AdmittancePolicy(env).agents[partner]
        token = env.bind_scripted_partner(partner, *agent.diagonal_law())
        size = env.observation_space(partner).shape[0]
        rng = np.random.default_rng(3)
        flags = 0
        for trial in range(300):
            observation = (rng.normal(0.0, 10.0 ** rng.uniform(-2, 2), size)).astype(
                np.float32 if trial % 2 else np.float64)
            action = rng.uniform(-1.2, 1.2, 3).astype(np.float32)
            before = agent.saturated
            assert kernel.write_actions({learner: action, partner: agent(observation)})
            expected = ctrl.copy()
            ctrl[:] = 0.0
            flag = kernel.write_scripted(action, observation)
            np.testing.assert_array_equal(ctrl, expected, err_msg=f"{partner}, trial {trial}")
            assert flag == agent.saturated - before
            flags += flag
        assert 0 < flags < 300
        assert env.step_scripted(token - 1, action, observation) is None  # a replaced partner's token
    assert kernel.write_scripted(np.zeros(3), np.zeros(size + 1)) == -1
    unbound = cable_comanip_env.parallel_env().step_kernel  # no partner set: nothing to compute
    assert unbound.write_scripted(np.zeros(3), np.zeros(size)) == -1
    master_size = env.observation_space("master").shape[0]
    for starts in ([0, 3, 6, master_size - 2], [0, 3, 6, -1], [0, 1.5, 6, 9]):
        with pytest.raises(ValueError, match="starts"):
            kernel.set_partner(0, [1.0] * 3, [1.0] * 3, [1.0] * 3, 1.0, starts)
    with pytest.raises(ValueError, match="index"):
        kernel.set_partner(2, [1.0] * 3, [1.0] * 3, [1.0] * 3, 1.0, [0, 3, 6, 9])


@needs_kernel
@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copied_view_keeps_its_partner_in_its_own_kernel(duplicate):
    import gymnasium as gym

    view = gym.make("CableComanip/SlaveOnly-v0").unwrapped
    view.reset(seed=5)
    twin = duplicate(view)
    core, twin_core = view.parallel_env, twin.parallel_env
    assert twin_core.step_kernel is not core.step_kernel and twin_core._scripted_partner is not None

    def refuse(actions):
        raise AssertionError("the copy stepped its parallel env the usual way: its kernel lost the partner")

    twin_core.step = refuse
    reference = duplicate(view)
    reference._scripted_token = None
    for step in range(50):
        action = np.full(3, 0.05 * (step % 7) - 0.15, np.float32)
        assert_identical(twin.step(action), reference.step(action), f"step {step}")
