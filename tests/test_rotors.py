"""The rotor level of the quadrotor (:mod:`cable_comanip_env.sim.robots.quadrotor`): the mixer and
its saturation policy, the motors, the body drag, the cable feed-forward switch, the airframe
presets (:mod:`cable_comanip_env.core.airframes`) and Theorem 3 with each of them.

That the rotor model with its rotors unclamped and instant motors is the torque-level model it
replaced is tests/test_golden.py's ``quadrotor_tension_s0`` (replayed at 1e-9 with
``rotor_saturation: false``; measured 3e-14).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env import ConfigError
from cable_comanip_env.core.airframes import AIRFRAMES, airframe_robot
from cable_comanip_env.core.config import config_to_yaml, load_config
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.robots.quadrotor import (
    ROTORS,
    QuadrotorRobot,
    allocation_matrix,
    mix_rotors,
    mixer_matrix,
    motor_factor,
)
from cable_comanip_env.sim.scene import build_model

E3 = np.array([0.0, 0.0, 1.0])
TARGET = {"start_position": [0.3, 0.3, 0.2], "start_rpy": [0.0, math.pi / 8, math.pi / 7]}  # the target pose
PRESETS = sorted(AIRFRAMES)


def _robots(preset):
    """Both robots' sections for a preset: the vehicle whole (its own mass and inertia) if it has them."""
    return {agent: airframe_robot(preset) for agent in ("master", "slave")}


def _gains_row(preset, saturation=True):
    """The master's row of lee_substep's gains for a preset (bound on the paper scenario)."""
    config = load_config("paper_regulation", robot_model="quadrotor",
                         robots={agent: {**airframe_robot(preset), "rotor_saturation": saturation}
                                 for agent in ("master", "slave")})
    robot = QuadrotorRobot()
    robot.bind(build_model(config, robot), config.agents, config.robots)
    return robot._plan_gains[0].copy(), config.robots[0].rotors, robot._gains[0]


def _mix(row, wrench):
    out = np.empty(ROTORS)
    mix_rotors(*wrench, row, out)
    return out


# ---------------------------------------------------------------------------------- the mixer
@pytest.mark.parametrize("preset", PRESETS)
def test_the_mixer_inverts_the_allocation_below_saturation(preset):
    """Below saturation the rotor thrusts are M (f, τ), and A of them gives back f and τ (1e-12)."""
    row, airframe, gains = _gains_row(preset)
    allocation = allocation_matrix(airframe)
    np.testing.assert_allclose(allocation @ mixer_matrix(airframe), np.eye(4), rtol=0, atol=1e-12)
    rng = np.random.default_rng(1)
    limit = gains.rotor_limit
    checked = 0
    for _ in range(200):
        wrench = np.array([rng.uniform(0.5, 3.5) * limit, *rng.normal(scale=0.02, size=3) * limit])
        wrench[3] *= 0.1
        rotors = mixer_matrix(airframe) @ wrench
        if rotors.min() <= 0.0 or rotors.max() >= limit:
            continue
        checked += 1
        mixed = _mix(row, wrench)
        np.testing.assert_allclose(mixed, rotors, rtol=0, atol=1e-12)
        np.testing.assert_allclose(allocation @ mixed, wrench, rtol=0, atol=1e-12)
    assert checked > 100


@pytest.mark.parametrize("preset", PRESETS)
def test_beyond_the_thrust_limit_each_rotor_saturates_and_the_attitude_comes_first(preset):
    """Each rotor stays in [0, T_max / 4]; roll and pitch are served before the collective thrust,
    the collective before yaw; a roll-pitch demand beyond the rotors' spread keeps its direction."""
    row, airframe, gains = _gains_row(preset)
    allocation, limit = allocation_matrix(airframe), gains.rotor_limit
    # Thrust beyond T_max, no torque: every rotor at its limit.
    np.testing.assert_array_equal(_mix(row, [2.0 * gains.max_thrust, 0.0, 0.0, 0.0]), limit)
    np.testing.assert_array_equal(_mix(row, [-5.0, 0.0, 0.0, 0.0]), 0.0)
    # Thrust beyond T_max with a roll-pitch torque: the torques exact, the collective cut, one rotor at the limit.
    torque = (0.1 * limit * airframe.arm_length, -0.05 * limit * airframe.arm_length)
    mixed = _mix(row, [2.0 * gains.max_thrust, *torque, 0.0])
    wrench = allocation @ mixed
    np.testing.assert_allclose(wrench[1:3], torque, rtol=0, atol=1e-12)
    assert mixed.max() == pytest.approx(limit, abs=1e-12) and wrench[0] < gains.max_thrust
    # Hover with a yaw demand beyond the rotors' reach: roll, pitch and the collective exact, the yaw
    # cut (same sign) until a rotor reaches a bound.
    hover = 0.4 * gains.max_thrust
    mixed = _mix(row, [hover, 0.01, 0.02, 50.0])
    wrench = allocation @ mixed
    np.testing.assert_allclose(wrench[:3], [hover, 0.01, 0.02], rtol=0, atol=1e-12)
    assert 0.0 < wrench[3] < 50.0
    assert min(mixed.min(), limit - mixed.max()) == pytest.approx(0.0, abs=1e-12)
    # A roll-pitch demand no rotor spread can give: its direction kept, yaw dropped, all in range.
    mixed = _mix(row, [hover, 100.0, 50.0, 1.0])
    wrench = allocation @ mixed
    assert wrench[1] / wrench[2] == pytest.approx(2.0, rel=1e-12) and wrench[3] == pytest.approx(0.0, abs=1e-12)
    assert mixed.min() == pytest.approx(0.0, abs=1e-12) and mixed.max() == pytest.approx(limit, abs=1e-12)
    rng = np.random.default_rng(2)
    for _ in range(500):  # never out of range, whatever is asked
        mixed = _mix(row, [rng.uniform(-1, 3) * gains.max_thrust, *rng.normal(scale=5.0, size=3)])
        assert mixed.min() >= 0.0 and mixed.max() <= limit


def test_without_saturation_the_mixer_is_linear():
    row, airframe, _ = _gains_row("paper", saturation=False)
    wrench = [-3.0, 40.0, -20.0, 5.0]
    np.testing.assert_allclose(_mix(row, wrench), mixer_matrix(airframe) @ wrench, rtol=1e-15, atol=1e-13)


# ---------------------------------------------------------------------------------- hover trim
@pytest.mark.parametrize("preset", PRESETS)
def test_hover_trim_per_rotor(preset):
    """At rest at the Theorem-1 equilibrium with u = 0 (what the baseline commands there; through
    the env's float32 observations it commands ~1e-7 m/s² instead, ~1e-7 N per rotor), each rotor
    holds a quarter of |m g e3 + f_i| (to 1e-9 N) after 5 s, motors, drag and clamps included."""
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=_robots(preset), **TARGET)
    env.reset(seed=0)
    for _ in range(250):
        env.step({agent: np.zeros(3, np.float32) for agent in env.agents})
    rotors = env.physics.robot_model.rotor_thrusts(env.physics.data)
    for i, robot in enumerate(env.config.robots):
        needed = np.linalg.norm(robot.mass * GRAVITY * E3 + env.target.cable_forces[i]) / 4
        print(f"{preset} {env.config.agents[i]}: rotors {rotors[i]} N, trim {needed:.12f} N")
        np.testing.assert_allclose(rotors[i], needed, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------- motors, drag
def test_the_motors_step_response_is_first_order_with_their_time_constants():
    """Hummingbird motors (0.0125 s up, 0.025 s down): the master's rotors started at half their
    command rise as 1 - exp(-t / τ_up), the slave's started at 1.5 times fall as exp(-t / τ_down),
    to 1e-12 N, MuJoCo integrating the activation. The command is held: the state (and so the law's
    output) is put back after every substep, only the rotors' activations carry on."""
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=_robots("hummingbird"), **TARGET)
    env.reset(seed=0)
    physics = env.physics
    model, data, robot = physics.model, physics.data, physics.robot_model
    airframe = env.config.robots[0].rotors
    h = model.opt.timestep
    qpos, qvel, time = data.qpos.copy(), data.qvel.copy(), data.time
    command = data.act.copy()  # the trim: what the law commands in this state
    start = command * np.repeat([0.5, 1.5], 4)
    data.act[:] = start
    robot.write_commands(data.ctrl, [0.0] * 6)
    taus = np.repeat([airframe.motor_time_constant_up, airframe.motor_time_constant_down], 4)
    for n in range(1, 41):
        robot.inner_loop(model, data)
        mujoco.mj_step(model, data)
        expected = command + (start - command) * np.exp(-n * h / taus)
        np.testing.assert_allclose(data.act, expected, rtol=0, atol=1e-12, err_msg=f"substep {n}")
        data.qpos[:], data.qvel[:], data.time = qpos, qvel, time
        mujoco.mj_forward(model, data)
    assert motor_factor(0.0, h) == 1.0 and motor_factor(0.0125, h) == pytest.approx(1 - math.exp(-h / 0.0125))


def test_body_drag_is_minus_c_d_times_the_world_velocity():
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=_robots("hummingbird"))
    env.reset(seed=0)
    physics = env.physics
    data = physics.data
    dofs = [physics.robot_model.state_addresses(physics.model, agent)[1] for agent in env.config.agents]
    for dof in dofs:
        data.qvel[dof:dof + 3] = [0.4, -0.3, 0.2]
    physics.robot_model.inner_loop(physics.model, data)
    drag = env.config.robots[0].rotors.body_drag
    assert drag == pytest.approx(0.1425, abs=1e-4)  # RotorS's rotor drag at the hover speed
    for dof in dofs:
        np.testing.assert_allclose(data.qfrc_applied[dof:dof + 3], [-0.4 * drag, 0.3 * drag, -0.2 * drag], rtol=1e-15)
    # The paper airframe has none: qfrc_applied is never written.
    env = cable_comanip_env.parallel_env(robot_model="quadrotor")
    env.reset(seed=0)
    env.step({agent: np.full(3, 0.3, np.float32) for agent in env.agents})
    assert not env.physics.data.qfrc_applied.any()


def test_without_cable_feedforward_the_thrust_ignores_the_cable():
    """In trim at the equilibrium, the first substep's collective thrust (A of the rotor thrusts,
    unclamped) is |m g e3 + f_i| with the cable fed forward, and m g e3 . b3 without."""
    thrusts = {}
    for feedforward in (True, False):
        robots = {agent: {"cable_feedforward": feedforward, "rotor_saturation": False} for agent in ("master", "slave")}
        env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=robots, **TARGET)
        env.reset(seed=0)
        physics = env.physics
        data, robot = physics.data, physics.robot_model
        robot.write_commands(data.ctrl, [0.0] * 6)
        robot.inner_loop(physics.model, data)
        rotors = data.act + physics.model.opt.timestep * data.ctrl
        allocation = allocation_matrix(env.config.robots[0].rotors)
        thrusts[feedforward] = [float((allocation @ rotors[4 * i:4 * i + 4])[0]) for i in range(2)]
        body_z = [data.xmat[physics.model.body(agent).id].reshape(3, 3)[:, 2] for agent in env.config.agents]
    for i, robot_params in enumerate(env.config.robots):
        weight = robot_params.mass * GRAVITY * E3
        assert thrusts[True][i] == pytest.approx(np.linalg.norm(weight + env.target.cable_forces[i]), abs=1e-9)
        assert thrusts[False][i] == pytest.approx(weight @ body_z[i], abs=1e-9)


# ---------------------------------------------------------------------------------- config
def test_the_rotor_fields_come_from_the_airframe_unless_given():
    config = load_config("paper_regulation", robots={"slave": {"airframe": "paper_fig8"},
                                                     "master": {"airframe": "hummingbird", "arm_length": 0.25}})
    master, slave = config.robots
    assert slave.rotors.thrust_to_weight == 1.65 and slave.thrust_to_weight is None
    assert master.rotors.arm_length == 0.25 and master.rotors.layout == "+"
    assert master.rotors.motor_time_constant_down == 0.025
    given = load_config("paper_regulation", robots={"slave": {"thrust_to_weight": 1.7}})
    assert given.robots[1].rotors.thrust_to_weight == 1.7
    # The YAML round trip keeps the unset fields unset, so another airframe still applies after it.
    assert load_config("paper_regulation").robots[0].rotors == AIRFRAMES["paper"]
    text = config_to_yaml(config)
    assert "airframe: paper_fig8" in text and "thrust_to_weight: null" in text


@pytest.mark.parametrize("field, value, message", [
    ("airframe", "crazyflie", "airframe"), ("layout", "h", "layout"), ("arm_length", 0.0, "arm_length"),
    ("torque_coefficient", -0.01, "torque_coefficient"), ("motor_time_constant_up", -1e-3, "motor_time_constant_up"),
    ("motor_time_constant_down", 2.0, "motor_time_constant_down"), ("body_drag", math.nan, "body_drag"),
    ("rotor_saturation", "yes", "rotor_saturation"), ("cable_feedforward", 1, "cable_feedforward"),
])
def test_a_bad_rotor_field_is_refused_naming_it(field, value, message):
    with pytest.raises(ConfigError, match=f"robots.slave.*{message}"):
        load_config("paper_regulation", robots={"slave": {field: value}})


# ---------------------------------------------------------------------------------- Theorem 3
def _rollout(env, observations):
    policy = AdmittancePolicy(env)
    while env.agents:
        observations, _, terminations, _, infos = env.step(policy.act(observations))
    return infos, terminations


@pytest.mark.parametrize("preset", PRESETS)
def test_theorem_3_with_every_airframe(preset):
    """t_L > 0 reaches the pose from a default start; t_L = 0 comes to rest where the start left
    it (two starts, two attitudes); t_L < 0 leaves the pose from 0.01 m / 0.02 rad off and turns the
    beam over (tests/test_theory.py's regimes, with quadrotors of every airframe)."""
    robots = _robots(preset)
    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=robots, internal_force=1.5, time_limit=40.0)
    infos, terminations = _rollout(env, env.reset(seed=0)[0])
    info = infos["master"]
    print(f"{preset} t_L = 1.5: {info['load_position_error']:.2g} m, "
          f"{math.degrees(info['load_attitude_error']):.2g} deg")
    assert not terminations["master"] and info["is_success"]

    attitudes = []
    for seed in (0, 2):
        env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=robots, internal_force=0.0,
                                             time_limit=40.0)
        infos, terminations = _rollout(env, env.reset(seed=seed)[0])
        physics = env.physics
        speed = max(np.abs(physics.robot_velocities()).max(), np.abs(physics.load_velocity()).max(),
                    np.abs(physics.load_angular_velocity()).max())
        attitudes.append(math.degrees(infos["master"]["load_attitude_error"]))
        print(f"{preset} t_L = 0, seed {seed}: {attitudes[-1]:.2f} deg, speed {speed:.2g}")
        assert not terminations["master"] and speed < 1e-3 and abs(infos["master"]["storage"]) < 1e-5
    assert abs(attitudes[0] - attitudes[1]) > 10.0  # the point masses: 24.3 and 9.6 deg

    env = cable_comanip_env.parallel_env(robot_model="quadrotor", robots=robots, internal_force=-1.0, time_limit=40.0)
    target = env.target
    observations, _ = env.reset(options={"initial_state": {
        "load_position": target.load_position + [0.01, 0.0, 0.0],
        "load_rpy": np.asarray(env.config.task.target_rpy) + [0.0, 0.02, 0.0]}})
    infos, terminations = _rollout(env, observations)
    print(f"{preset} t_L = -1: {math.degrees(infos['master']['load_attitude_error']):.1f} deg")
    assert not terminations["master"] and infos["master"]["load_attitude_error"] > math.radians(150.0)


def test_the_rotor_fields_from_a_scenario_yaml_and_from_set(tmp_path):
    """A scenario file's ``robots`` section and ``--set robots.<agent>.<field>=VALUE`` both take them."""
    from cable_comanip_env.tools.cli import parse_set

    path = tmp_path / "rotors.yaml"
    path.write_text("robot_model: quadrotor\nrobots:\n  slave:\n    airframe: hummingbird\n"
                    "    motor_time_constant_up: 0.02\n    cable_feedforward: false\n")
    slave = load_config(str(path)).robots[1]
    assert slave.rotors.motor_time_constant_up == 0.02 and slave.rotors.motor_time_constant_down == 0.025
    assert slave.cable_feedforward is False
    overrides = parse_set(["robots.slave.airframe=paper_fig8", "robots.master.rotor_saturation=false",
                           "robots.master.layout=+"])
    config = load_config("paper_regulation", **overrides)
    assert config.robots[1].rotors.thrust_to_weight == 1.65
    assert config.robots[0].rotor_saturation is False and config.robots[0].rotors.layout == "+"
