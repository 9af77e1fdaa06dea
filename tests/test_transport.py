"""The transport reference: the quintic, the moving commands, and the baseline carrying the load."""

import math

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.frames import rotation_from_rpy
from cable_comanip_env.core.statics import equilibrium, quintic
from cable_comanip_env.task.references import ConstantReference, TransportReference, make_reference

BLOCKS = {"master": ["forcing_input", "expected_cable_force", "target_position"],
          "slave": ["forcing_input", "expected_cable_force"]}


def test_quintic_is_rest_to_rest_and_monotone():
    assert quintic(0.0) == (0.0, 0.0, 0.0) and quintic(1.0) == (1.0, 0.0, 0.0)
    for tau in (1e-9, 1.0 - 1e-9):  # the limits from inside
        s, ds, dds = quintic(tau)
        assert abs(ds) < 1e-15 and abs(dds) < 1e-7
    assert quintic(-1.0) == (0.0, 0.0, 0.0) and quintic(2.0) == (1.0, 0.0, 0.0)
    taus = np.linspace(0.0, 1.0, 2001)
    values = np.array([quintic(t) for t in taus])
    assert np.all(np.diff(values[:, 0]) > 0.0) and np.all(values[:, 1] >= 0.0)
    assert quintic(0.5)[0] == pytest.approx(0.5) and quintic(0.5)[1] == pytest.approx(1.875)
    h = 1e-6  # the derivatives are those of s
    for tau in (0.1, 0.37, 0.5, 0.81):
        assert quintic(tau)[1] == pytest.approx((quintic(tau + h)[0] - quintic(tau - h)[0]) / (2 * h), rel=1e-6)
        assert quintic(tau)[2] == pytest.approx((quintic(tau + h)[1] - quintic(tau - h)[1]) / (2 * h), rel=1e-5,
                                                abs=1e-8)


def _config(**overrides):
    # A transport that turns too, with a wrong belief (the commands come from the controller's model).
    settings = {"transport_duration": 4.0, "start_rpy": [0.1, 0.2, -0.3], "controller": {"load": {"mass": 1.0}}}
    settings.update(overrides)
    return load_config("paper_transport", **settings)


@pytest.mark.parametrize("feedforward", ["none", "admittance"])
def test_commands_start_at_the_start_pose_and_end_at_the_target(feedforward):
    config = _config(reference_feedforward=feedforward)
    reference = make_reference(config, BLOCKS)
    assert isinstance(reference, TransportReference) and reference.moving
    model = config.controller_model()
    start = equilibrium(config, config.task.start_position, rotation_from_rpy(config.task.start_rpy), model=model)
    target = equilibrium(config, model=model)
    master, slave = reference.commands_at(0.0)
    np.testing.assert_allclose(master, np.concatenate([start.forcing_inputs[0], start.cable_forces[0],
                                                       start.robot_positions[0]]), atol=1e-12)
    final_slave = np.concatenate([target.forcing_inputs[1], target.cable_forces[1]])
    np.testing.assert_allclose(slave, final_slave, atol=1e-12)
    for time in (4.0, 4.02, 100.0):
        master, slave = reference.commands_at(time)
        np.testing.assert_allclose(master, np.concatenate([target.forcing_inputs[0], target.cable_forces[0],
                                                           target.robot_positions[0]]), atol=1e-12)
        np.testing.assert_allclose(slave, final_slave, atol=1e-12)
    # Near the end the commands come continuously to the final ones (1 us before T: the
    # feed-forward M s'' / T^2 |P'| is ~2e-5 N).
    np.testing.assert_allclose(reference.commands_at(4.0 - 1e-6)[0], reference.commands_at(4.0)[0], atol=1e-4)
    # The slave never changes; the master does on the way.
    np.testing.assert_allclose(reference.commands_at(2.0)[1], final_slave, atol=0.0)
    assert np.abs(np.subtract(reference.commands_at(2.0)[0], reference.commands_at(4.0)[0])).max() > 0.1


def test_the_master_commands_are_theorem_1_at_the_quintic_pose():
    config = _config()
    reference = TransportReference(config, BLOCKS)
    task = config.task
    for time in (0.7, 2.0, 3.1):
        s = quintic(time / 4.0)[0]
        position = np.asarray(task.start_position) + s * (np.asarray(task.target_position) - task.start_position)
        rpy = np.asarray(task.start_rpy) + s * (np.asarray(task.target_rpy) - task.start_rpy)
        expected = equilibrium(config, position, rotation_from_rpy(rpy), model=config.controller_model())
        master = np.array(reference.commands_at(time)[0])
        np.testing.assert_allclose(master[:3], expected.forcing_inputs[0], atol=1e-12)
        np.testing.assert_allclose(master[3:6], expected.cable_forces[0], atol=1e-12)
        np.testing.assert_allclose(master[6:], expected.robot_positions[0], atol=1e-12)
        pose_position, pose_rotation = reference.pose(time)
        np.testing.assert_allclose(pose_position, position, atol=1e-12)
        np.testing.assert_allclose(pose_rotation, rotation_from_rpy(rpy), atol=1e-12)


def test_the_admittance_feedforward_is_m_a_plus_b_v_of_the_commanded_position():
    """pi_A1 - (K p̄_R1 + f̄_1) = M_A1 p̈̄_R1 + B_A1 ṗ̄_R1, against central differences in time of
    the commanded p̄_R1 (step 1e-3 s; agreement to 1e-5)."""
    config = _config(reference_feedforward="admittance")
    reference = TransportReference(config, BLOCKS)
    gains = config.gains[0]
    inertia, damping, stiffness = (np.asarray(m) for m in (gains.inertia, gains.damping, gains.stiffness))
    h = 1e-3
    for time in (0.5, 1.3, 2.0, 3.6):
        position = [np.array(reference.commands_at(t)[0][6:]) for t in (time - h, time, time + h)]
        velocity = (position[2] - position[0]) / (2 * h)
        acceleration = (position[2] - 2 * position[1] + position[0]) / h ** 2
        master = np.array(reference.commands_at(time)[0])
        extra = master[:3] - (stiffness @ master[6:] + master[3:6])
        np.testing.assert_allclose(extra, inertia @ acceleration + damping @ velocity, atol=1e-5)
        assert np.linalg.norm(extra) > 0.1  # the feed-forward is not negligible here
    plain = TransportReference(_config(), BLOCKS)
    master = np.array(plain.commands_at(2.0)[0])
    np.testing.assert_allclose(master[:3], stiffness @ master[6:] + master[3:6], atol=1e-12)


def test_commands_are_cached_per_time_and_final_after_t():
    reference = TransportReference(_config(), BLOCKS)
    first = reference.commands_at(1.0)
    assert reference.commands_at(1.0) is first
    assert reference.commands_at(4.0) is reference.commands_at(50.0)
    assert reference.commands("slave", 1.0) == reference.commands_at(1.0)[1]
    assert reference.commands("master") == reference.commands_at(4.0)[0]


def test_reference_errors_are_to_the_pose_at_t():
    reference = TransportReference(_config(), BLOCKS)
    position, rotation = reference.pose(1.5)
    axis = rotation[:, 0]
    assert reference.reference_errors(position, axis, 1.5) == pytest.approx((0.0, 0.0), abs=1e-7)
    offset = position + np.array([0.0, 0.3, 0.4])
    tilted = rotation_from_rpy([0.0, 0.0, 0.2]) @ axis
    errors = reference.reference_errors(offset, tilted, 1.5)
    assert errors[0] == pytest.approx(0.5)
    assert errors[1] == pytest.approx(math.acos(float(tilted @ axis)))
    target = reference.target
    assert reference.reference_errors(target.load_position, target.load_rotation[:, 0], 9.0) == pytest.approx(
        (0.0, 0.0), abs=1e-7)


def test_no_transport_gives_constant_commands_and_a_transport_needs_one():
    config = load_config("paper_regulation")
    assert isinstance(make_reference(config, BLOCKS), ConstantReference)
    with pytest.raises(ValueError, match="transport_duration > 0"):
        TransportReference(config, BLOCKS)


def _carry(duration, feedforward, **overrides):
    """The baseline carries the load: peak errors to the moving reference until T + 5 s and the
    final errors to the target at the 60 s time limit."""
    env = cable_comanip_env.parallel_env("paper_transport", transport_duration=duration,
                                         reference_feedforward=feedforward, **overrides)
    policy = AdmittancePolicy(env)
    observations, infos = env.reset(seed=0)
    assert infos["master"]["reference_position_error"] < 1e-9  # starts at rest on the reference
    commands = []
    peak_position = peak_attitude = 0.0
    while env.agents:
        observations, _, terminations, _, infos = env.step(policy.act(observations))
        info = infos["master"]
        assert not any(terminations.values()), info["termination_reason"]
        commands.append(observations["master"][-3:].copy())
        if info["time"] <= duration + 5.0:
            peak_position = max(peak_position, info["reference_position_error"])
            peak_attitude = max(peak_attitude, info["reference_attitude_error"])
    assert policy.saturated == {"master": 0, "slave": 0}
    # The observed commanded master position moved with the reference and ended at the target's.
    np.testing.assert_allclose(commands[-1], env.unwrapped.task.target.robot_positions[0], atol=1e-5)
    assert np.linalg.norm(commands[0] - commands[-1]) > 6.0
    return peak_position, math.degrees(peak_attitude), info


@pytest.mark.parametrize("duration, feedforward, position_bound, attitude_bound", [
    # Measured peaks (m, deg): 30 s 0.729 / 17.2 (none), 0.220 / 17.5 (admittance);
    # 4 s 3.59 / 67.4 (none), 0.903 / 78.9 (admittance). Bounds ~10 % above.
    (30.0, "none", 0.8, 19.0), (30.0, "admittance", 0.25, 19.5),
    (4.0, "none", 3.9, 75.0), (4.0, "admittance", 1.0, 87.0)])
def test_the_baseline_carries_the_load_to_the_final_pose(duration, feedforward, position_bound, attitude_bound):
    peak_position, peak_attitude, info = _carry(duration, feedforward)
    assert peak_position < position_bound and peak_attitude < attitude_bound
    # Measured at 60 s: 1.7e-3 m / 0.23 deg (30 s), 3.7e-3 m / 0.50 deg (4 s), either feed-forward.
    assert info["load_position_error"] < 0.02 and info["load_attitude_error"] < math.radians(5.0)
    assert info["is_success"]


def test_the_admittance_feedforward_at_least_halves_the_position_lag():
    for duration in (30.0, 4.0):
        without, _, _ = _carry(duration, "none")
        with_feedforward, _, _ = _carry(duration, "admittance")
        assert with_feedforward < 0.5 * without
