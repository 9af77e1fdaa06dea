"""The env reproduces golden trajectories recorded before its refactors.

``tests/golden/trajectories.npz`` was recorded by ``tests/golden/record.py`` at the commit it names
(the last commit before the layered core): the paper's scenario under the baseline and random
actions, every 5th step. ``tests/golden/features.npz`` was recorded by
``tests/golden/record_features.py`` at the last commit before the task was written once (06020a0,
whose four implementations agreed bit for bit): quadrotors, a transport, disturbances with sensor
delays and bias, a randomised plant, every reward term, a collision, the ``SlaveOnly-v0`` view
and the batched env on both of its backends (its quadrotors were the torque-level model:
:data:`LEGACY_QUADROTOR`). ``tests/golden/rotors.npz`` was recorded by
``tests/golden/record_rotors.py`` at the commit it names: the rotor-level quadrotor. Every stored
number (observations, rewards, numeric infos, ``state()``, physics read-outs) must replay within
:data:`TOLERANCE`. One exception was re-recorded on purpose: ``randomised_s4``'s ``info_*_storage``
(V of a plant with randomised anchors), when V's alignment term became the anchors' potential
U(R_L) - U(R̄_L) (issue 22), exact for any anchors
(``tests/test_n_robots.py::test_storage_derivative_is_minus_the_dissipation``), where the beam's
2 d t_L (1 - R_L e1 · R̄_L e1) is exact for the anchors ±d e1 only; it moved by 0.061 J.
Everything else is as recorded.

Why 1e-9 holds everywhere, including the episodes through the unstable equilibrium (t_L = -1 N,
the beam flips) and the random-action ones: the physics, the observations (MuJoCo's read-outs
rounded to float32) and therefore the policies' actions are the same operations as before, so
every trajectory is the same bit for bit; only the task's derived numbers (V, errors, rewards)
are now computed by other code (the compiled kernels), which may differ in the last bits
(rounding, ~1e-15 relative), far inside the tolerance, and never feed back into the dynamics.
A difference that did feed back (an observation off by one float32 ulp) would grow along the
unstable episodes and fail this test: it is the check that nothing but rounding changed.

One rounding does feed back: the start pose's quaternion and rotation are MuJoCo's
(``core.frames``, ``mju_euler2Quat``) since SciPy left the import path, 1e-16 from SciPy's. Every
episode still replays within 1e-9 but one that does not contract, :data:`GROWING`, which says what
grows there and bounds it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).parent / "golden"
TOLERANCE = 1e-9  # absolute, on every stored number (m, m/s, N, J, rad, reward units)


def _module(name):
    spec = importlib.util.spec_from_file_location(f"golden_{name}", GOLDEN / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


RECORDER = _module("record")
FEATURES = _module("record_features")
ROTORS = _module("record_rotors")
STORED = np.load(GOLDEN / "trajectories.npz")
STORED_FEATURES = np.load(GOLDEN / "features.npz")
STORED_ROTORS = np.load(GOLDEN / "rotors.npz")


#: Episodes that do not contract, with the relative tolerance their replay is held to (on top of
#: :data:`TOLERANCE`). ``rotors_random_s1``: random commands (0.3 of the range) drive the default
#: airframe's rotors in and out of saturation for its 4 s, and a difference of one rounding in the
#: start pose grows there about tenfold every 0.3 s: the start quaternion from MuJoCo's
#: ``mju_euler2Quat`` instead of SciPy's ``from_euler`` (they differ by 1e-16) replays it to 1e-14
#: at 1 s, 1e-11 at 2 s and 1e-7 relative (4e-7 N of thrust, 1e-6 J of V) at 4 s. The
#: tolerance is ten times that end value; a modelling change differs by whole per cent.
GROWING = {"rotors_random_s1": 1e-6}


def _compare(name, replayed, stored):
    stored_keys = sorted(k.split("/", 1)[1] for k in stored.files if k.startswith(f"{name}/"))
    assert sorted(replayed) == stored_keys
    for key in stored_keys:
        expected = stored[f"{name}/{key}"]
        actual = replayed[key]
        assert actual.shape == expected.shape, f"{name}/{key}: {actual.shape} != {expected.shape} (episode length?)"
        np.testing.assert_allclose(actual, expected, rtol=GROWING.get(name, 0.0), atol=TOLERANCE,
                                   err_msg=f"{name}/{key}")


@pytest.mark.parametrize("case", RECORDER.CASES, ids=[c[0] for c in RECORDER.CASES])
def test_reproduces_golden_trajectory(case):
    name, scenario, overrides, policy, seed, steps = case
    _compare(name, RECORDER.record_case(scenario, overrides, policy, seed, steps), STORED)


#: The quadrotor cases were recorded with the torque-level quadrotor (a collective thrust and three
#: body torques applied directly); the rotor-level model that replaced it is that model when its
#: rotors are not clamped (and its motors instant, no drag: the ``paper`` airframe), to rounding.
#: ``quadrotor_random_s1`` is not replayed: its random commands drove the torque-level model into
#: its per-axis torque limit (±200 J_i), which the rotor-level model does not have (unclamped, it
#: differs by up to 0.32 N of thrust); ``tests/golden/rotors.npz`` holds it as the rotor-level model flies it.
LEGACY_QUADROTOR = {"robots": {agent: {"rotor_saturation": False} for agent in ("master", "slave")}}
_FEATURE_CASES = [case for case in FEATURES.CASES if case[0] != "quadrotor_random_s1"]


@pytest.mark.parametrize("case", _FEATURE_CASES, ids=[c[0] for c in _FEATURE_CASES])
def test_reproduces_golden_feature_trajectory(case):
    name, scenario, overrides, policy, seed, steps = case
    if overrides.get("robot_model") == "quadrotor":
        overrides = {**overrides, **LEGACY_QUADROTOR}
    _compare(name, FEATURES.record_case(scenario, overrides, policy, seed, steps), STORED_FEATURES)


@pytest.mark.parametrize("case", ROTORS.CASES, ids=[c[0] for c in ROTORS.CASES])
def test_reproduces_golden_rotor_trajectory(case):
    """The rotor-level quadrotor as it was recorded (``tests/golden/record_rotors.py``): its
    default airframe (rotors saturating in these episodes) and hummingbirds (motors, drag)."""
    name, scenario, overrides, policy, seed, steps = case
    _compare(name, FEATURES.record_case(scenario, overrides, policy, seed, steps), STORED_ROTORS)


def test_reproduces_golden_view_trajectory():
    _compare("view_slave_only", FEATURES.record_view(), STORED_FEATURES)


@pytest.mark.parametrize("case", FEATURES.BATCHED_CASES, ids=[c[0] for c in FEATURES.BATCHED_CASES])
def test_reproduces_golden_batched_trajectory(case):
    name, scenario, overrides, num_envs, seed, steps = case
    _compare(name, FEATURES.record_batched(scenario, overrides, num_envs, seed, steps), STORED_FEATURES)


def test_golden_files_name_their_commits():
    assert len(str(STORED["recorded_at_commit"])) == 40
    assert str(STORED_FEATURES["recorded_at_commit"]).startswith("06020a0")
    assert len(str(STORED_ROTORS["recorded_at_commit"])) == 40
