"""core.delay_margin: the linearised closed loop of the paper's regulation, its modes and its lag/delay margins.

Checked against closed forms (eq. (1)'s stiffness along and across a cable), the issue's mode
(~8.4 rad/s, damping ~0.08, vertical), and the simulation itself: from a small offset of the
target, the env's robots follow the linear loop's prediction period by period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import AdmittancePolicy
from cable_comanip_env.core import delay_margin as dm
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.frames import rotation_from_rpy
from cable_comanip_env.core.statics import equilibrium
from cable_comanip_env.envs.parallel import CableComanipEnv

TARGET_RPY = (0.0, math.pi / 8, math.pi / 7)
#: The start offset of the comparison with the simulation [m, rad].
OFFSET = 0.0025


@pytest.fixture(scope="module")
def loop() -> dm.LinearLoop:
    return dm.linearise(load_config("paper_regulation"))


def test_cable_stiffness_is_eq1_along_and_across(loop):
    """d f_i / d p_Ri = k n n^T + (t / |l|) (I - n n^T) (eq. (1) differentiated) to 1e-6 N/m."""
    config = load_config("paper_regulation")
    eq = equilibrium(config)
    n = 2
    for i in range(n):
        line = eq.robot_positions[i] - (eq.load_position + eq.load_rotation @ config.anchors_body[i])
        length = float(np.linalg.norm(line))
        unit = line / length
        tension = float(np.linalg.norm(eq.cable_forces[i]))
        k = config.cables[i].stiffness
        closed = k * np.outer(unit, unit) + tension / length * (np.eye(3) - np.outer(unit, unit))
        # rows dv_L/dt (after the robots' 6 N coordinates and p_L), columns p_Ri
        linear = config.load.mass * loop.a[6 * n + 3:6 * n + 6, 3 * i:3 * i + 3]
        assert np.allclose(linear, closed, atol=1e-6), (linear, closed)


def test_undelayed_mode_is_the_vertical_slave_cable_load_mode(loop):
    """The issue's mode: the least-damped oscillation of the continuous loop at 8.4 +- 0.2 rad/s,
    damping ratio 0.08 +- 0.01, mostly the slave's and the load's vertical motion."""
    values, vectors = np.linalg.eig(loop.closed)
    oscillating = np.flatnonzero(np.abs(values.imag) > 1e-9)
    index = oscillating[np.argmin(-values[oscillating].real / np.abs(values[oscillating]))]
    s = values[index]
    assert abs(abs(s) - 8.4) < 0.2 and abs(-s.real / abs(s) - 0.08) < 0.01, s
    assert abs(s - dm.continuous_modes(loop)[0]) < 1e-9 or abs(s.conjugate() - dm.continuous_modes(loop)[0]) < 1e-9
    full = np.abs(loop.basis @ vectors[:, index])
    positions = full[[0, 1, 2, 3, 4, 5, 12, 13, 14]]  # master xyz, slave xyz, load xyz
    positions = positions / positions.max()
    assert positions[5] == 1.0 and positions[8] > 0.5  # slave z, load z
    assert np.all(np.delete(positions, [5, 8]) < 0.3), positions


def test_margins(loop):
    """Without lag or delay the sampled loop is stable; the margins bracket the issue's ~40 ms."""
    assert dm.spectral_radius(loop) < 1.0
    lag = dm.critical_lag(loop)
    assert lag is not None and 0.030 < lag < 0.045, lag
    assert dm.spectral_radius(loop, lag - 1e-3) < 1.0 < dm.spectral_radius(loop, lag + 1e-3)
    assert dm.critical_delay(loop) == 2  # 20 ms stable, 40 ms not
    # past the crossing the growing mode is the ~8.4 rad/s one
    mode = dm.dominant_mode(loop, 0.05)
    assert mode.damping_ratio < 0 and abs(mode.frequency - 8.4) < 0.3


def test_bad_lag_or_delay_is_refused(loop):
    for kwargs in ({"lag": -0.01}, {"lag": math.nan}, {"delay_steps": 1.5}, {"delay_steps": -1},
                   {"delay_steps": True}):
        with pytest.raises(ValueError):
            dm.transition(loop, **kwargs)


def test_expm_matches_closed_forms():
    theta = np.array([0.3, -1.2, 2.0])
    skew = np.array([[0.0, -theta[2], theta[1]], [theta[2], 0.0, -theta[0]], [-theta[1], theta[0], 0.0]])
    assert np.allclose(dm.expm(skew), dm._rotation(theta), atol=1e-12)
    assert np.allclose(dm.expm(np.diag([-40.0, 0.0, 3.0])), np.diag(np.exp([-40.0, 0.0, 3.0])), rtol=1e-12)


def _log_rotation(rotation: np.ndarray) -> np.ndarray:
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rotation) - 1.0) / 2.0)))
    axis = 0.5 * np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0],
                           rotation[1, 0] - rotation[0, 1]])
    return axis * (angle / math.sin(angle)) if angle > 1e-12 else axis


def _compare(disturbances, model_lag, model_delay, seconds=4.0, offset=OFFSET):
    """Max |sim - linear| and max |sim deviation| of the robots' observed positions [m] from a
    small start offset (`offset` m in x and -z, `offset` rad in pitch and -yaw) at rest at the start
    pose's equilibrium."""
    start_position = (0.3 + offset, 0.3, 0.2 - offset)
    start_rpy = (0.0, TARGET_RPY[1] + offset, TARGET_RPY[2] - offset)
    env = CableComanipEnv("paper_regulation", start_position=start_position, start_rpy=start_rpy,
                          time_limit=seconds, disturbances=disturbances)
    try:
        config = env.config
        loop = dm.linearise(config)
        target = equilibrium(config)
        start = equilibrium(config, load_position=start_position, load_rotation=rotation_from_rpy(start_rpy))
        full = np.zeros(loop.basis.shape[0])
        full[:6] = (start.robot_positions - target.robot_positions).ravel()
        full[12:15] = np.asarray(start_position) - target.load_position
        full[18:21] = _log_rotation(target.load_rotation.T @ start.load_rotation)
        x0 = loop.basis.T @ full
        transition = dm.transition(loop, model_lag, model_delay)
        n, m = x0.size, 6
        z = np.zeros(transition.shape[0])
        z[:n] = x0
        for j in range(model_delay):  # the sensors' history starts full of the first measurement
            z[n + m + j * m:n + m + (j + 1) * m] = loop.gain @ x0
        policy = AdmittancePolicy(env)
        layouts = {agent: env.observation_layout(agent) for agent in env.possible_agents}
        observations, _ = env.reset(seed=0)
        simulated, linear = [], []
        for _ in range(round(seconds / loop.period)):
            simulated.append(np.concatenate([observations[a][layouts[a]["position"]] for a in env.possible_agents])
                             - target.robot_positions.ravel())
            linear.append((loop.basis @ z[:n])[:6])
            observations, *_ = env.step(policy.act(observations))
            z = transition @ z
    finally:
        env.close()
    simulated_array, linear_array = np.array(simulated), np.array(linear)
    delay = round(disturbances.get("observation_delay", 0.0) / 0.02)
    if delay:  # an observation `delay` periods old
        linear_array = np.vstack([np.repeat(linear_array[:1], delay, axis=0), linear_array[:-delay]])
    return float(np.max(np.abs(simulated_array - linear_array))), float(np.max(np.abs(simulated_array)))


@pytest.mark.parametrize("disturbances, lag, delay", [({}, 0.0, 0), ({"actuation_lag": 0.03}, 0.03, 0),
                                                      ({"observation_delay": 0.02}, 0.0, 1)])
def test_linear_loop_follows_the_simulation(disturbances, lag, delay):
    """From a 2.5 mm / 2.5 mrad offset the sampled linear loop predicts the env's robot positions
    period by period within 0.5 % of their motion over 4 s (measured 0.1 %: about 0.08 % does not
    shrink with the offset, MuJoCo's 2 ms integration against the exact sampled model, the rest is
    second order in the offset); the model without the lag or the delay misses by 0.9 % and 1.9 %."""
    error, motion = _compare(disturbances, lag, delay)
    assert error < 0.005 * motion, (error, motion)
    if disturbances:
        wrong, _ = _compare(disturbances, 0.0, 0)
        assert wrong > 3 * error, (wrong, error)
