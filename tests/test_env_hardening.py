"""Regression tests for the env's hardening: each refused input raises ValueError and changes
nothing; each accepted one keeps NaN and inf out of observations, rewards, infos and state()."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core.statics import SingularEquilibriumError

AGENTS = ("master", "slave")


def zeros():
    return {a: np.zeros(3, np.float32) for a in AGENTS}


def all_finite(observations, rewards, infos, state) -> bool:
    numbers = [float(r) for r in rewards.values()]
    for info in infos.values():
        for key, value in info.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                numbers.append(float(value))
            if key == "reward_terms":
                numbers.extend(value.values())
    arrays = list(observations.values()) + [state]
    return all(math.isfinite(x) for x in numbers) and all(np.isfinite(a).all() for a in arrays)


def snapshot(env):
    return (env.data.qpos.copy(), env.data.qvel.copy(), env.data.ctrl.copy(), env.data.time, list(env.agents),
            env._rng.bit_generator.state)


def assert_unchanged(before, after):
    for a, b in zip(before[:3], after[:3]):
        np.testing.assert_array_equal(a, b)
    assert before[3:] == after[3:]


# ---------------------------------------------------------------------------------- divergence
def test_a_blow_up_in_the_first_substep_ends_as_non_finite_state():
    """Cables far too stiff for the step (forced into the compiled model, past the config's
    stability check), the master 5 cm off equilibrium: MuJoCo resets its data in the first
    substep. That is a divergence, not a robot collision of an all-zero state."""
    env = cable_comanip_env.parallel_env()
    env.model.tendon_stiffness[:] = 1.0e12
    target = env.target
    robots = target.robot_positions.copy()
    robots[0] += [0.05, 0.0, 0.0]
    observations, infos = env.reset(options={"initial_state": {
        "load_position": target.load_position, "load_rpy": env.config.task.target_rpy,
        "robot_positions": {"master": robots[0], "slave": robots[1]}}})
    observations, rewards, terminations, truncations, infos = env.step(zeros())
    assert terminations == {"master": True, "slave": True} and not any(truncations.values())
    assert infos["master"]["termination_reason"] == "non_finite_state"
    assert all_finite(observations, rewards, infos, env.state())
    assert rewards == {"master": 0.0, "slave": 0.0}
    assert env.agents == []


def test_a_non_finite_end_keeps_finite_metrics():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step(zeros())
    env.physics.data.qvel[:] = 1.0e300  # a state MuJoCo will refuse
    observations, rewards, terminations, _, infos = env.step(zeros())
    assert infos["slave"]["termination_reason"] == "non_finite_state"
    assert math.isfinite(infos["master"]["storage"]) and math.isfinite(infos["slave"]["cable_tension"])
    assert all_finite(observations, rewards, infos, env.state())


# ---------------------------------------------------------------------------------- reset
@pytest.mark.parametrize("key, value", [
    ("load_position", [1e300, 0.0, 0.0]),
    ("load_velocity", [0.0, 0.0, 1e300]),
    ("load_angular_velocity", [0.0, 1e10, 0.0]),
    ("load_rpy", [0.0, 1e20, 0.0]),
    ("load_position", [10 ** 400, 0, 0]),
    ("load_position", [1 + 2j, 0, 0]),
    ("load_position", {"x": 1}),
    ("load_position", ["0.1", "0.2", "0.3"]),
    ("load_position", [True, False, True]),
])
def test_reset_refuses_huge_or_non_real_values_and_changes_nothing(key, value):
    env = cable_comanip_env.parallel_env()
    env.reset(seed=3)
    env.step(zeros())
    before = snapshot(env)
    initial = {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, 0.3, 0.4], key: value}
    with pytest.raises(ValueError, match=key):
        env.reset(seed=7, options={"initial_state": initial})
    assert_unchanged(before, snapshot(env))


def test_reset_error_messages_quote_values_short():
    env = cable_comanip_env.parallel_env()
    with pytest.raises(ValueError) as error:
        env.reset(options={"initial_state": {"load_position": list(range(10_000)), "load_rpy": [0, 0, 0]}})
    assert len(str(error.value)) < 300


@pytest.mark.parametrize("seed", [None, 11])
def test_a_refused_reset_does_not_touch_the_generator(seed):
    """A start pose at which Theorem 1 is singular (vertical beam, t_L = m_L g / 2) is refused;
    afterwards the env draws exactly what an env without the refused reset draws."""
    half_weight = 0.5 * 0.9 * 9.81
    singular = {"initial_state": {"load_position": [0.3, 0.3, 0.2], "load_rpy": [0.0, math.pi / 2, 0.0]}}
    reference = cable_comanip_env.parallel_env(internal_force=half_weight)
    probed = cable_comanip_env.parallel_env(internal_force=half_weight)
    reference.reset(seed=1)
    probed.reset(seed=1)
    with pytest.raises(SingularEquilibriumError):
        probed.reset(seed=seed, options=singular)
    expected, _ = reference.reset()
    actual, _ = probed.reset()
    for agent in AGENTS:
        np.testing.assert_array_equal(actual[agent], expected[agent])


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_reset_refuses_a_bad_seed(seed):
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    before = snapshot(env)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
    assert_unchanged(before, snapshot(env))


# ---------------------------------------------------------------------------------- actions
@pytest.mark.parametrize("bad", [
    [10 ** 400, 0, 0],
    np.array([1 + 1j, 0, 0]),
    [1j, 0, 0],
    {"x": 1.0, "y": 0.0, "z": 0.0},
    ["0.1", "0.2", "0.3"],
    np.array(["0.1", "0.2", "0.3"]),
    np.array(["2020-01-01", "2020-01-02", "2020-01-03"], dtype="datetime64[D]"),
    np.zeros(3, dtype=[("a", float)]),
    np.array([True, False, True]),
    [object(), 0.0, 0.0],
    "abc",
    None,
    np.float32(0.5),
    [np.nan, 0.0, 0.0],
    [0.0, -np.inf, 0.0],
])
def test_refused_actions_change_nothing(bad):
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step(zeros())
    before = snapshot(env)
    actions = zeros()
    actions["slave"] = bad
    with pytest.raises(ValueError, match="slave"):
        env.step(actions)
    assert_unchanged(before, snapshot(env))  # ctrl included: a refused action writes nothing


def test_huge_finite_actions_are_clipped_not_refused():
    """The finite check is per component: [1e308, 1e308, 0] is finite and clips to [1, 1, 0]."""
    clipped, huge = cable_comanip_env.parallel_env(), cable_comanip_env.parallel_env()
    clipped.reset(seed=0)
    huge.reset(seed=0)
    a = clipped.step({"master": np.array([1.0, 1.0, 0.0]), "slave": np.zeros(3)})
    b = huge.step({"master": np.array([1e308, 1e308, 0.0]), "slave": np.zeros(3)})
    for agent in AGENTS:
        np.testing.assert_array_equal(a[0][agent], b[0][agent])
        assert a[1][agent] == b[1][agent]
    assert b[4]["master"]["reward_terms"]["effort"] == pytest.approx(1.0)  # team mean of 2 and 0


def test_integer_and_float16_actions_are_accepted():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    env.step({"master": np.array([0, 0, 1]), "slave": np.zeros(3, np.float16)})
    env.step({"master": [0, 0, 1], "slave": (0.0, 0.0, 0.0)})


def test_mujoco_compile_errors_come_out_as_config_errors(monkeypatch):
    """A model MuJoCo refuses (here: a malformed MJCF forced through the builder) is a ConfigError
    that says MuJoCo refused it, not a bare MuJoCo ValueError."""
    from cable_comanip_env.core.validation import ConfigError
    from cable_comanip_env.sim import scene

    monkeypatch.setattr(scene, "build_mjcf", lambda config, robot_model=None: "<mujoco><worldbody><body>")
    with pytest.raises(ConfigError, match="MuJoCo could not compile"):
        cable_comanip_env.parallel_env()
