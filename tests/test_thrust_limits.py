"""The rest thrusts under a wrong believed load mass, and the thresholds where a limited thrust
runs out (``core.thrust_limits``): against Theorem 1's forces, against their own defining
equation, and against quadrotor simulations on both sides of the slave's threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env import ConfigError
from cable_comanip_env.core import statics
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.core.thrust_limits import mass_thresholds, rest_thrusts
from cable_comanip_env.tools.experiments.base import SENSITIVITY_SETUP

E3 = np.array([0.0, 0.0, 1.0])


def _config(slave_thrust_to_weight=1.75, master_thrust_to_weight=4.0, **overrides):
    robots = {"master": {"thrust_to_weight": master_thrust_to_weight},
              "slave": {"thrust_to_weight": slave_thrust_to_weight}}
    return load_config("paper_regulation", robots=robots, **overrides)


def test_at_the_true_mass_the_rest_thrusts_hold_theorem_1s_cable_forces():
    config = _config()
    forces = statics.equilibrium(config).cable_forces
    thrusts = rest_thrusts(config, 1.0)
    for thrust, robot, force in zip((thrusts.master, thrusts.slave), config.robots, forces):
        assert thrust == pytest.approx(float(np.linalg.norm(robot.mass * GRAVITY * E3 + force)), rel=1e-12)
    # the quadrotors' measured hover thrusts at the paper's equilibrium (docs/quadrotor.md)
    assert (round(thrusts.master, 3), round(thrusts.slave, 3)) == (13.916, 14.795)
    assert thrusts.slave_limit == pytest.approx(1.75 * config.robots[1].mass * GRAVITY, rel=1e-15)


@pytest.mark.parametrize("thrust_to_weight", [1.6, 1.65, 1.75, 2.5])
def test_the_thresholds_are_where_the_rest_thrust_meets_the_limit(thrust_to_weight):
    config = _config(thrust_to_weight, thrust_to_weight)
    low, high = mass_thresholds(config)
    at_high = rest_thrusts(config, high)
    assert at_high.slave == pytest.approx(at_high.slave_limit, rel=1e-12)
    assert rest_thrusts(config, 0.99 * high).slave < at_high.slave_limit < rest_thrusts(config, 1.01 * high).slave
    if low is not None:
        at_low = rest_thrusts(config, low)
        assert at_low.master == pytest.approx(at_low.master_limit, rel=1e-12)
        assert rest_thrusts(config, 1.01 * low).master < at_low.master_limit < rest_thrusts(config, 0.99 * low).master


def test_the_paper_scenario_thresholds():
    """A thrust-to-weight of about 1.65 puts the slave's threshold near the paper's Fig. 8 (1.3)."""
    assert mass_thresholds(_config(1.75)).high == pytest.approx(1.512, abs=1e-3)
    assert mass_thresholds(_config(1.65)).high == pytest.approx(1.291, abs=1e-3)
    assert mass_thresholds(_config(1.6)).high == pytest.approx(1.180, abs=1e-3)
    default = mass_thresholds(load_config("paper_regulation"))
    assert default.low is None and default.high > 6.0  # 4 m g: no threshold in the paper's sweep


def _rest_of(mass_ratio, slave, setup):
    """A quadrotor run with the slave's section `slave`, the scenario overrides `setup` and the
    believed load mass `mass_ratio` m_L: the last step's thrusts [N], the slave's rotor thrusts [N]
    and the robots' largest speed over its last 2 s."""
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots={"slave": slave},
                                         controller={"load": {"mass": mass_ratio * 0.9}}, **setup)
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=0)
    speeds = []
    while env.agents:
        observations, _, terminations, _, infos = env.step(policy.act(observations))
        assert not any(terminations.values()), infos["slave"]["termination_reason"]
        speeds.append(float(np.abs(env.physics.state_vector()[6:12]).max()))
    rotors = env.physics.robot_model.rotor_thrusts(env.physics.data)[1]
    return infos["master"]["thrust"], infos["slave"]["thrust"], rotors, max(speeds[-100:])


@pytest.mark.parametrize("slave, setup, step", [
    ({"thrust_to_weight": 1.75}, {"time_limit": 60.0}, 0.1),
    ({"airframe": "paper_fig8"}, SENSITIVITY_SETUP, 0.05),
], ids=["thrust_to_weight_1.75", "paper_fig8"])
def test_simulated_quadrotors_hold_the_rest_below_the_slaves_threshold_and_lose_it_above(slave, setup, step):
    """One sweep step each side of Dm*_slave: with the slave at thrust-to-weight 1.75 from the
    default start (Dm* = 1.512, steps of 0.1), and with the ``paper_fig8`` airframe (1.65) in the
    ``mass_sensitivity`` experiment's setup (Dm* = 1.304, its sweep's steps of 0.05). Below, the
    robots come to rest with the predicted thrusts (to 0.01 N); above, the slave's rotors run at
    their limit T_max / 4 (the collective giving way to the attitude: their sum within 5 % of
    T_max) and the robots keep moving."""
    config = load_config("paper_regulation", robots={"slave": slave}, **setup)
    high = mass_thresholds(config).high
    below, above = round(high - step, 2), round(high + step, 2)
    master, thrust, _, speed = _rest_of(below, slave, setup)
    predicted = rest_thrusts(config, below)
    print(f"Dm* = {high:.3f}: at {below} speed {speed:.2g} m/s, thrusts {master:.4f} {thrust:.4f} N "
          f"(predicted {predicted.master:.4f} {predicted.slave:.4f})")
    assert speed < 5e-3
    assert master == pytest.approx(predicted.master, abs=0.01) and thrust == pytest.approx(predicted.slave, abs=0.01)
    assert thrust < predicted.slave_limit - 0.1
    _, thrust, rotors, speed = _rest_of(above, slave, setup)
    print(f"at {above}: speed {speed:.2g} m/s, slave thrust {thrust:.4f} N of {predicted.slave_limit:.4f}, "
          f"rotors {rotors}")
    assert rotors.max() == pytest.approx(predicted.slave_limit / 4, rel=1e-9)
    assert 0.95 * predicted.slave_limit < thrust <= predicted.slave_limit * (1 + 1e-12)
    assert speed > 0.05


@pytest.mark.parametrize("ratio", [0.0, -1.0, math.nan, math.inf, True, "1.2"])
def test_a_bad_mass_ratio_is_refused(ratio):
    with pytest.raises(ValueError, match="mass_ratio"):
        rest_thrusts(_config(), ratio)


@pytest.mark.parametrize("value", [0.5, 0.999, 101.0, math.nan, "much"])
def test_a_thrust_to_weight_that_cannot_hover_or_is_absurd_is_refused_naming_the_field(value):
    with pytest.raises(ConfigError, match="thrust_to_weight"):
        _config(value)


def test_a_limit_that_cannot_hold_the_internal_force_sideways_is_refused():
    config = _config(1.0, task={"internal_force": 40.0})
    with pytest.raises(ValueError, match="horizontal part"):
        mass_thresholds(config)


def test_the_quadrotors_thrust_limit_is_the_configured_one():
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots={"slave": {"thrust_to_weight": 1.75}})
    model, config = env.model, env.config
    limits = [model.actuator_actrange[4 * i + k][1] for i in range(2) for k in range(4)]
    expected = [4.0 * config.robots[0].mass * GRAVITY / 4] * 4 + [1.75 * config.robots[1].mass * GRAVITY / 4] * 4
    np.testing.assert_allclose(limits, expected, rtol=1e-15)
