"""The quadrotor's compiled inner loop (``quadrotor.lee_substep``, with its mixer and motors): hand
values, the general attitude path, and copies that fly on. Its closed-loop numbers are the golden quadrotor
trajectories' (recorded with the former C loop and its Python specification; tests/test_golden.py)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env.core.airframes import AIRFRAMES
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.robots import quadrotor
from identical import assert_identical

H = 0.002


def _gains(mass=1.0, saturation=True, rotor_limit=10.0):
    """One robot's gains row: the hand gains below and the ``paper`` airframe's mixer (X, 0.2 m
    arms, 0.016 m), instant motors, no drag, the cable fed forward."""
    mixer = quadrotor.mixer_matrix(AIRFRAMES["paper"])
    return np.array([[mass, 36.0, 12.0, 0.5, 0.5, 0.5, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0, rotor_limit,
                      float(saturation), 1.0, 0.0, 1.0, 1.0, *mixer.ravel()]])


def _substep(command, mass=1.0, rotation=None, references=None, saturation=True):
    """One substep of one robot at the origin, at rest, with the given rotation (row-major 3x3),
    its rotors at 2 N: the rotor thrusts it commands (act + h ctrl, instant motors), the collective
    thrust and body torques they make (the allocation A of the mixer), and the references afterwards."""
    qpos, qvel, spring, ctrl = np.zeros(7), np.zeros(6), np.zeros(6), np.full(4, 7.0)
    act, applied = np.full(4, 2.0), np.zeros(6)
    xmat = (np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)).ravel().copy()
    addresses = np.array([[0, 1, 2, 0, 1, 2, 3, 4, 5, 0, 9, 0]], dtype=np.int64)
    refs = np.zeros((1, 6)) if references is None else np.array(references, dtype=float)
    quadrotor.lee_substep(qpos, qvel, xmat, spring, act, applied, ctrl, 0, addresses, _gains(mass, saturation),
                          np.array([command], dtype=float), refs, H, GRAVITY)
    rotors = act + H * ctrl
    wrench = quadrotor.allocation_matrix(AIRFRAMES["paper"]) @ rotors
    return rotors, wrench, refs


def test_a_hover_command_gives_the_weight_as_thrust_and_advances_the_reference():
    rotors, wrench, refs = _substep((0.0, 0.0, 0.0), mass=1.3)
    np.testing.assert_allclose(rotors, 1.3 * GRAVITY / 4.0, rtol=0.0, atol=1e-12)  # the hover trim per rotor
    np.testing.assert_allclose(wrench, [1.3 * GRAVITY, 0.0, 0.0, 0.0], rtol=0.0, atol=1e-12)
    assert refs.tolist() == [[0.0] * 6]
    _, _, refs = _substep((1.0, 0.0, 0.0))
    assert refs[0, 3] == H and math.isclose(refs[0, 0], H * H)


def test_each_rotor_is_clipped_to_its_range():
    np.testing.assert_allclose(_substep((0.0, 0.0, 100.0))[0], 10.0, rtol=0.0, atol=1e-12)  # T_max / 4
    np.testing.assert_allclose(_substep((0.0, 0.0, -3.0 * GRAVITY))[0], 0.0, rtol=0.0, atol=1e-12)  # never pulls
    # Without saturation the mixer is linear: the rotors pull (a negative thrust).
    rotors, wrench, _ = _substep((0.0, 0.0, -3.0 * GRAVITY), saturation=False)
    np.testing.assert_allclose(wrench[0], -2.0 * GRAVITY, rtol=1e-12)


@pytest.mark.parametrize("command", [(0.0, 0.0, -GRAVITY), (5.0, 0.0, -GRAVITY)])
def test_the_general_attitude_path(command):
    """F = 0 (gravity cancelled: keep the current body z) or F along e1 (heading from e2): R_d is a
    rotation, and a level robot's torques are what it says."""
    rotors, wrench, _ = _substep(command, saturation=False)
    assert np.all(np.isfinite(rotors))
    force = (command[0], command[1], command[2] + GRAVITY)  # m (u + g e3), m = 1
    rotation = quadrotor.desired_attitude(*force, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(np.array(rotation).reshape(3, 3) @ np.array(rotation).reshape(3, 3).T, np.eye(3),
                               atol=1e-12)
    if command[0] == 0.0:  # F vanishes: R_d keeps the level body z, no attitude error, no torque
        np.testing.assert_allclose(wrench[1:], 0.0, rtol=0.0, atol=1e-12)
    else:  # F along e1: R_d = [e2, e3, e1] (heading from e2), far from level: every axis torques
        assert np.array(rotation).reshape(3, 3)[:, 2].tolist() == [1.0, 0.0, 0.0]
        # -K_R e_R with e_R = vee of the 120-degree turn, halved gains 0.5
        np.testing.assert_allclose(wrench[1:], 0.5, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copy_flies_on_as_the_original(duplicate):
    """A copy's inner loop attaches to the copy's MjData and continues the references."""
    env = cable_comanip_env.parallel_env(robot_model="quadrotor")
    env.reset(seed=5)
    actions = {a: np.full(3, 0.2) for a in env.agents}
    env.step(actions)
    twin = duplicate(env)
    for _ in range(5):
        assert_identical(twin.step(actions), env.step(actions), "copy")
    assert twin.physics.robot_model.references() == env.physics.robot_model.references()
