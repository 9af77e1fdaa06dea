"""The quadrotor's compiled inner loop (cable_comanip_env/sim/robots/_lee_loop.c) gives the Python
inner loop's controls and references bit for bit, and leaves the general attitude path (a desired
force that vanishes or points along e1) to the Python code, changing nothing."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.compiled import PURE_PYTHON_VARIABLE
from cable_comanip_env.sim.robots import quadrotor
from identical import assert_identical, have_c_compiler

needs_loop = pytest.mark.skipif(quadrotor.LeeLoop is None, reason="the compiled inner loop is not built")


def test_the_loop_is_built_where_a_compiler_is():
    if not have_c_compiler():
        pytest.skip("no C compiler: the quadrotor runs its Python inner loop")
    assert quadrotor.LeeLoop is not None, "reinstall with `pip install -e .` and read the build hook's warning"
    env = cable_comanip_env.parallel_env(robot_model="quadrotor")
    env.reset(seed=0)
    assert env.physics.robot_model._compiled is not None


def _episodes(monkeypatch, python: bool, seed: int, scale: float, steps: int = 600):
    """Everything an episode hands out, and the controls and references after every step."""
    if python:
        monkeypatch.setenv(PURE_PYTHON_VARIABLE, "1")
    else:
        monkeypatch.delenv(PURE_PYTHON_VARIABLE, raising=False)
    env = cable_comanip_env.parallel_env(robot_model="quadrotor")
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)]
    assert (env.physics.robot_model._compiled is None) == python
    for _ in range(steps):
        out.append(env.step({a: rng.uniform(-scale, scale, 3) for a in env.agents}))
        out.append((env.physics.data.ctrl.copy(), env.physics.robot_model.references()))
        if not env.agents:
            out.append(env.reset())
    return out


@needs_loop
@pytest.mark.parametrize("scale", [0.3, 1.0, 3.0])
def test_episodes_match_the_python_inner_loop(monkeypatch, scale):
    assert_identical(_episodes(monkeypatch, False, 2, scale), _episodes(monkeypatch, True, 2, scale), "quadrotor")


def _loop(mass=1.0):
    """A LeeLoop of one robot on arrays of its own (state at the origin, level, at rest)."""
    qpos, qvel, spring, ctrl = np.zeros(7), np.zeros(6), np.zeros(6), np.full(4, 7.0)
    xmat = np.eye(3).ravel().copy()
    plan = [(0, 1, 2, 0, 1, 2, 3, 4, 5, 0, 9, mass, 36.0, 12.0, 0.5, 0.5, 0.5, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0,
             40.0)]
    loop = quadrotor.LeeLoop(plan, qpos, qvel, xmat, spring, ctrl, 0, 0.002, GRAVITY, 1e-9)
    return loop, ctrl


@needs_loop
@pytest.mark.parametrize("command", [(0.0, 0.0, -GRAVITY), (5.0, 0.0, -GRAVITY)])
def test_the_general_attitude_path_is_left_to_python(command):
    """F = 0 (hovering cancelled) or F along e1: the loop declines and writes nothing."""
    loop, ctrl = _loop()
    references = [[0.0] * 6]
    assert loop.run([command], references) is False
    assert references == [[0.0] * 6] and np.all(ctrl == 7.0)


@needs_loop
def test_a_hover_command_gives_the_weight_as_thrust():
    loop, ctrl = _loop(mass=1.3)
    references = [[0.0] * 6]
    assert loop.run([(0.0, 0.0, 0.0)], references) is True
    assert ctrl[0] == 1.3 * GRAVITY and np.all(ctrl[1:] == 0.0)
    assert references == [[0.0] * 6]
    loop.run([(1.0, 0.0, 0.0)], references)
    assert references[0][3] == 0.002 and math.isclose(references[0][0], 0.002 * 0.002)


@needs_loop
@pytest.mark.parametrize("call", [
    lambda q: quadrotor.LeeLoop([], *q),
    lambda q: quadrotor.LeeLoop([(0,) * 23], *q),
    lambda q: quadrotor.LeeLoop([(0, 1, 2, 0, 1, 2, 3, 4, 5, 50, 59) + (1.0,) * 13], *q),  # xmat address
    lambda q: quadrotor.LeeLoop([(0, 1, 2, 0, 1, 2, 3, 4, 5, 0, 9) + (1.0,) * 13], *q[:5], 10, *q[6:]),  # ctrl
])
def test_the_loop_refuses_bad_arguments(call):
    arrays = (np.zeros(7), np.zeros(6), np.eye(3).ravel().copy(), np.zeros(6), np.zeros(4), 0, 0.002, GRAVITY, 1e-9)
    with pytest.raises(ValueError):
        call(arrays)
    with pytest.raises(ValueError):
        quadrotor.LeeLoop([(0, 1, 2, 0, 1, 2, 3, 4, 5, 0, 9) + (1.0,) * 13], np.zeros(7, np.float32), *arrays[1:])
    loop, _ = _loop()
    with pytest.raises(TypeError):
        loop.run([(0.0, 0.0, 0.0)], [[0.0] * 6, [0.0] * 6])  # one entry per robot
    with pytest.raises(ValueError):
        loop.run([(0.0, 0.0)], [[0.0] * 6])


@needs_loop
@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copy_flies_its_own_robots(monkeypatch, duplicate):
    """A copy's loop is rebuilt on the copy's MjData (the variable is read when a loop attaches)."""
    monkeypatch.delenv(PURE_PYTHON_VARIABLE, raising=False)
    env = cable_comanip_env.parallel_env(robot_model="quadrotor")
    env.reset(seed=5)
    actions = {a: np.full(3, 0.2) for a in env.agents}
    env.step(actions)
    twin = duplicate(env)
    twin.physics.robot_model._attach(twin.physics.data)  # compiled, on the twin's arrays
    monkeypatch.setenv(PURE_PYTHON_VARIABLE, "1")
    reference = duplicate(env)  # attaches at its first substep: the Python inner loop
    before = env.physics.data.qpos.copy()
    for _ in range(5):
        assert_identical(twin.step(actions), reference.step(actions), "copy")
    assert twin.physics.robot_model._compiled is not None and reference.physics.robot_model._compiled is None
    np.testing.assert_array_equal(env.physics.data.qpos, before)
