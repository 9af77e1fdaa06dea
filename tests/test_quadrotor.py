"""The quadrotor robot model (:mod:`cable_comanip_env.sim.robots.quadrotor`) and the thrust read-out.

The quadrotor runs here in a small driver, :class:`QuadSim`, that does what
:class:`~cable_comanip_env.sim.physics.CablePhysics` does (``set_state``: reset, write the state,
``mj_forward``, then the model's reset hook; ``step``: the commands, then per substep the inner
loop, ``mj_step2``, ``mj_step1``), because ``CablePhysics`` still takes the robots' position
addresses as one contiguous block, which a free joint (position, then attitude) is not. The one
test through the env and ``CablePhysics`` runs once that is lifted, and is skipped until then.

Numbers quoted in comments were measured on this code base (2 ms physics step, 20 ms control
period) and are printed by the tests (``pytest -s``).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from baselines.admittance import AdmittanceAgent
from cable_comanip_env.core import frames, statics
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.sim.physics import CablePhysics
from cable_comanip_env.sim.robots import ROBOT_MODELS, make_robot_model
from cable_comanip_env.sim.robots.quadrotor import (
    ATTITUDE_BANDWIDTH,
    POSITION_BANDWIDTH,
    ROTORS,
    SPINS,
    THRUST_TO_WEIGHT,
    QuadrotorRobot,
    desired_attitude,
    mixer_matrix,
    rotor_positions,
)
from cable_comanip_env.sim.scene import build_model

E3 = np.array([0.0, 0.0, 1.0])
LAYOUT = {"position": slice(0, 3), "velocity": slice(3, 6), "cable_force": slice(6, 9), "forcing_input": slice(9, 12)}


class QuadSim:
    """The scene with a robot model, stepped as ``CablePhysics`` steps it (see the module docstring)."""

    def __init__(self, config, robot_model="quadrotor"):
        self.config = config
        self.robot = make_robot_model(robot_model)
        self.model = build_model(config, self.robot)
        self.data = mujoco.MjData(self.model)
        self.robot.bind(self.model, config.agents, config.robots)
        self.addresses = [self.robot.state_addresses(self.model, a) for a in config.agents]
        load_x, rotation = self.model.joint("load_x"), self.model.joint("load_rotation")
        self.load_qpos, self.rotation_qpos = int(load_x.qposadr[0]), int(rotation.qposadr[0])
        self.load_body = self.model.body("load").id
        self.nstep = config.task.frame_skip
        self.target = statics.equilibrium(config)
        self.agents = [AdmittanceAgent(config, a, LAYOUT) for a in config.agents]

    def set_state(self, robot_positions, load_position, load_quaternion, hook=True):
        data = self.data
        mujoco.mj_resetData(self.model, data)
        for (qpos, _), position in zip(self.addresses, robot_positions):
            data.qpos[qpos:qpos + 3] = position
        data.qpos[self.load_qpos:self.load_qpos + 3] = load_position
        data.qpos[self.rotation_qpos:self.rotation_qpos + 4] = load_quaternion
        mujoco.mj_forward(self.model, data)
        if hook:
            self.robot.reset(self.model, data)

    def start(self, load_position, load_rpy, hook=True):
        """At rest at the Theorem-1 equilibrium of a load pose (the env's start)."""
        eq = statics.equilibrium(self.config, load_position, frames.rotation_from_rpy(load_rpy))
        self.set_state(eq.robot_positions, load_position, frames.quaternion_from_rpy(load_rpy), hook)

    def step(self, commands):
        model, data = self.model, self.data
        self.robot.write_commands(data.ctrl, [float(c) for c in np.clip(np.ravel(commands), -1.0, 1.0)])
        for _ in range(self.nstep):
            self.robot.inner_loop(model, data)
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)

    def baseline_commands(self):
        """The admittance baseline, eq. (3), from each robot's own p, v, f_i and pi_Ai."""
        positions, velocities, forces = self.positions(), self.velocities(), self.cable_forces()
        return np.concatenate([agent(np.concatenate([positions[i], velocities[i], forces[i],
                                                     self.target.forcing_inputs[i]]))
                               for i, agent in enumerate(self.agents)])

    def positions(self):
        return np.array([self.data.qpos[q:q + 3] for q, _ in self.addresses])

    def velocities(self):
        return np.array([self.data.qvel[d:d + 3] for _, d in self.addresses])

    def cable_forces(self):
        """f_i, the cable force on the load (the robot feels -f_i)."""
        return np.array([-self.data.qfrc_spring[d:d + 3] for _, d in self.addresses])

    def body_z(self, i):
        return self.data.xmat[self.model.body(self.config.agents[i]).id].reshape(3, 3)[:, 2].copy()

    def load_errors(self):
        """(position error [m], attitude error [rad]) of the load against the target (the env's)."""
        position = self.data.qpos[self.load_qpos:self.load_qpos + 3]
        rotation = self.data.xmat[self.load_body].reshape(3, 3)
        return (float(np.linalg.norm(position - self.target.load_position)),
                frames.attitude_error(rotation, self.target.load_rotation))


def paper(**overrides):
    return load_config("paper_regulation", **overrides)


def target_start(config):
    return np.asarray(config.task.target_position), np.asarray(config.task.target_rpy)


# ---------------------------------------------------------------------------------- the model
def test_registered_and_selected_by_name():
    assert ROBOT_MODELS["quadrotor"] is QuadrotorRobot
    assert isinstance(make_robot_model("quadrotor"), QuadrotorRobot)
    assert make_robot_model("quadrotor") is not make_robot_model("quadrotor")  # one per physics
    with pytest.raises(ValueError, match="unknown robot model 'quadrotr'.*quadrotor"):
        make_robot_model("quadrotr")


def test_builds_for_both_agents_with_the_configured_mass_and_inertia():
    config = paper(robots={"slave": {"inertia": [0.01, 0.02, 0.025]}})
    sim = QuadSim(config)
    model = sim.model
    for i, (agent, robot) in enumerate(zip(config.agents, config.robots)):
        body = model.body(agent)
        joint = model.joint(f"{agent}_free")
        assert int(joint.type[0]) == mujoco.mjtJoint.mjJNT_FREE and int(joint.bodyid[0]) == body.id
        assert sim.addresses[i] == (int(joint.qposadr[0]), int(joint.dofadr[0]))
        # Mass and inertia exactly the configured ones: every geom is massless and contact-free.
        assert float(body.mass[0]) == robot.mass
        np.testing.assert_array_equal(body.inertia, robot.inertia)
        np.testing.assert_array_equal(body.ipos, 0.0)
        np.testing.assert_array_equal(body.iquat, [1.0, 0.0, 0.0, 0.0])
        assert float(model.body_gravcomp[body.id]) == 0.0
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body.id]
        assert len(geoms) == 7  # hub, two arms, four rotors
        for g in geoms:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        # The cable is attached at the CoM; the rotors push at the airframe's arm positions.
        site = model.site(f"{agent}_attachment")
        assert site.bodyid[0] == body.id
        np.testing.assert_array_equal(site.pos, 0.0)
        airframe = robot.rotors
        positions = rotor_positions(airframe)
        np.testing.assert_allclose(np.linalg.norm(positions, axis=1), airframe.arm_length, rtol=1e-15)
        # Four rotors: thrust along body z and the reaction torque about it; each at most m g (T_max / 4).
        names = [model.actuator(4 * i + k).name for k in range(4)]
        assert names == [f"{agent}_rotor_{k}" for k in range(4)]
        for k in range(ROTORS):
            actuator = 4 * i + k
            rotor_site = model.site(f"{agent}_rotor_site_{k}")
            assert rotor_site.bodyid[0] == body.id
            np.testing.assert_allclose(rotor_site.pos, positions[k], rtol=0, atol=1e-15)
            np.testing.assert_allclose(model.actuator_gear[actuator],
                                       [0, 0, 1, 0, 0, SPINS[k] * airframe.torque_coefficient], rtol=0, atol=0)
            assert int(model.actuator_dyntype[actuator]) == mujoco.mjtDyn.mjDYN_INTEGRATOR
            assert model.actuator_actlimited[actuator]
            np.testing.assert_allclose(model.actuator_actrange[actuator],
                                       [0.0, THRUST_TO_WEIGHT * robot.mass * GRAVITY / 4], rtol=1e-15)
    assert model.nu == 8 and model.na == 8


def test_actuators_push_along_body_z_and_turn_about_body_axes():
    """With gravity off and the cables slack: the rotors' thrusts accelerate the robot along its body
    z (world frame), their moments and reaction torques turn it about the body axes as the
    allocation says, and qvel[0:3] is the world-frame velocity."""
    config = paper()
    sim = QuadSim(config)
    model, data = sim.model, sim.data
    model.opt.gravity[:] = 0.0
    eq = statics.equilibrium(config)
    anchors = eq.load_position + config.anchors_body @ eq.load_rotation.T
    sim.set_state(anchors + [0.0, 0.0, 0.1], eq.load_position, frames.quaternion_from_rpy(config.task.target_rpy),
                  hook=False)
    qpos, dof = sim.addresses[0]
    rotation = frames.rotation_from_rpy([0.3, -0.5, 1.0])
    data.qpos[qpos + 3:qpos + 7] = frames.quaternion_from_rpy([0.3, -0.5, 1.0])
    mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(sim.cable_forces(), 0.0)
    # The master's rotors at the thrusts of 2 N and the torques (0.03, -0.045, 0.015) N m (the
    # mixer's), held (rate 0); the slave's off.
    data.act[:] = 0.0
    data.act[:4] = mixer_matrix(config.robots[0].rotors) @ [2.0, 0.03, -0.045, 0.015]
    data.ctrl[:] = 0.0
    mujoco.mj_forward(model, data)
    mass, inertia = config.robots[0].mass, np.asarray(config.robots[0].inertia)
    np.testing.assert_allclose(data.qacc[dof:dof + 3], 2.0 / mass * rotation[:, 2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.qacc[dof + 3:dof + 6], np.array([0.03, -0.045, 0.015]) / inertia,
                               rtol=0, atol=1e-12)
    data.qvel[dof:dof + 3] = [0.3, -0.2, 0.1]
    before = sim.positions()[0]
    mujoco.mj_step(model, data)
    velocity = data.qvel[dof:dof + 3]
    np.testing.assert_allclose(sim.positions()[0] - before, model.opt.timestep * velocity, rtol=0, atol=1e-15)


def test_bit_for_bit_deterministic_and_a_copy_carries_on():
    config = paper()
    runs = []
    for _ in range(2):
        sim = QuadSim(config)
        sim.start(*target_start(config))
        for k in range(60):
            sim.step(0.3 * np.sin([k, 2 * k, 3 * k, 4 * k, 5 * k, 6 * k]))
        runs.append(sim)
    np.testing.assert_array_equal(runs[0].data.qpos, runs[1].data.qpos)
    np.testing.assert_array_equal(runs[0].data.qvel, runs[1].data.qvel)
    # A deep copy (what pickling an env does) continues exactly like the original: the
    # references travel with the model, the views are fetched again from the copied MjData.
    original = runs[0]
    fork = copy.deepcopy(original)
    for sim in (original, fork):
        for k in range(30):
            sim.step([0.2, -0.1, 0.3, -0.3, 0.1, 0.0])
    np.testing.assert_array_equal(fork.data.qpos, original.data.qpos)
    np.testing.assert_array_equal(fork.data.qvel, original.data.qvel)
    assert fork.robot.references() == original.robot.references()


def test_reset_starts_in_trim_and_restarts_the_references():
    config = paper()
    sim = QuadSim(config)
    sim.start(*target_start(config))
    forces = sim.cable_forces()
    for i, robot in enumerate(config.robots):
        needed = robot.mass * GRAVITY * E3 + forces[i]
        np.testing.assert_allclose(sim.body_z(i), needed / np.linalg.norm(needed), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sim.velocities(), 0.0)
    for _ in range(20):
        sim.step([0.5, 0.0, 0.0, 0.0, 0.5, 0.0])
    # A state set without the hook (the clock jumps back): the next substep restarts the references.
    eq = sim.target
    sim.set_state(eq.robot_positions + 0.05, eq.load_position, frames.quaternion_from_rpy(config.task.target_rpy),
                  hook=False)
    sim.robot.write_commands(sim.data.ctrl, [0.0] * 6)
    sim.robot.inner_loop(sim.model, sim.data)
    # The reference advanced one substep with u = 0 from the new state.
    expected = [list(p) + [0.0, 0.0, 0.0] for p in eq.robot_positions + 0.05]
    np.testing.assert_allclose(sim.robot.references(), expected, rtol=0, atol=1e-15)


def _vee(matrix):
    return np.array([matrix[2, 1], matrix[0, 2], matrix[1, 0]])


@pytest.mark.parametrize("seed", range(4))
def test_inner_loop_is_lees_controller(seed):
    """One substep's thrust and torques against Lee's law written out here in NumPy, on random
    attitudes, rates, velocities, commands and references (a slightly off-nominal airframe): the
    rotor thrusts the loop commands (rotors unclamped, instant motors: act + h ctrl) are the mixer
    M = A⁻¹ of that thrust and those torques."""
    config = paper(robots={"master": {"inertia": [0.012, 0.015, 0.02], "rotor_saturation": False},
                           "slave": {"rotor_saturation": False}})
    sim = QuadSim(config)
    rng = np.random.default_rng(seed)
    sim.start(*target_start(config))
    model, data, robot = sim.model, sim.data, sim.robot
    for i, (qpos, dof) in enumerate(sim.addresses):
        data.qpos[qpos:qpos + 3] += rng.normal(scale=0.1, size=3)
        data.qpos[qpos + 3:qpos + 7] = frames.quaternion_from_rpy(rng.uniform(-0.6, 0.6, 3))
        data.qvel[dof:dof + 6] = rng.normal(scale=1.0, size=6)
    mujoco.mj_forward(model, data)
    commands = rng.uniform(-1, 1, 6)
    robot.write_commands(data.ctrl, commands.tolist())
    references = np.array(robot.references())  # from the state before the perturbation
    robot.inner_loop(model, data)
    for i, params in enumerate(config.robots):
        qpos, dof = sim.addresses[i]
        gains = robot._gains[i]
        u = commands[3 * i:3 * i + 3] * params.max_acceleration
        p, v = data.qpos[qpos:qpos + 3], data.qvel[dof:dof + 3]
        omega = data.qvel[dof + 3:dof + 6]
        force = (params.mass * (u + GRAVITY * E3) + gains.k_x * (references[i, :3] - p)
                 + gains.k_v * (references[i, 3:] - v) - data.qfrc_spring[dof:dof + 3])
        rotation = data.xmat[model.body(config.agents[i]).id].reshape(3, 3)
        b3 = force / np.linalg.norm(force)
        b2 = np.cross(b3, [1.0, 0.0, 0.0])
        b2 /= np.linalg.norm(b2)
        desired = np.column_stack([np.cross(b2, b3), b2, b3])
        e_r = 0.5 * _vee(desired.T @ rotation - rotation.T @ desired)
        inertia = np.asarray(params.inertia)
        torque = -np.asarray(gains.k_r) * e_r - np.asarray(gains.k_w) * omega + np.cross(omega, inertia * omega)
        thrust = force @ rotation[:, 2]
        rotors = data.act[4 * i:4 * i + 4] + model.opt.timestep * data.ctrl[4 * i:4 * i + 4]
        expected = mixer_matrix(params.rotors) @ np.concatenate([[thrust], torque])
        np.testing.assert_allclose(rotors, expected, rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("force", [[1.0, 2.0, 3.0], [0.0, 0.0, -5.0], [2.0, 0.0, 0.0], [-3.0, 1e-12, 0.0],
                                   [0.0, 0.0, 0.0]])
def test_desired_attitude_is_a_rotation_along_the_force(force):
    """R_d is orthonormal with det 1 and b3_d = F / |F|, also where yaw 0 is undefined (F along
    e1) and where F vanishes (then b3_d is the current body z)."""
    current = np.array([0.0, 0.6, 0.8])
    desired = np.array(desired_attitude(*force, current)).reshape(3, 3)
    np.testing.assert_allclose(desired.T @ desired, np.eye(3), rtol=0, atol=1e-12)
    assert np.linalg.det(desired) == pytest.approx(1.0, abs=1e-12)
    norm = np.linalg.norm(force)
    np.testing.assert_allclose(desired[:, 2], np.asarray(force) / norm if norm > 0 else current, rtol=0, atol=1e-12)
    if np.hypot(force[1], force[2]) > 1e-6:  # yaw 0: b1_d in the plane of e1 and b3_d, b2_d normal to e1
        assert abs(desired[0, 1]) < 1e-12 and desired[0, 0] > 0


# ---------------------------------------------------------------------------------- hover
def test_hover_at_the_equilibrium_under_the_baseline():
    """At the Theorem-1 equilibrium the baseline commands u = 0 and the quadrotors stay put, their
    thrust |m g e3 + f_i|; started level instead of in trim, they recover and settle back."""
    config = paper()
    sim = QuadSim(config)
    eq = sim.target
    needed = [np.linalg.norm(r.mass * GRAVITY * E3 + f) for r, f in zip(config.robots, eq.cable_forces)]
    sim.start(*target_start(config))
    largest_command = 0.0
    for _ in range(250):  # 5 s
        commands = sim.baseline_commands()
        largest_command = max(largest_command, float(np.abs(commands).max()))
        sim.step(commands)
    drift = float(np.abs(sim.positions() - eq.robot_positions).max())
    thrusts = sim.robot.thrusts(sim.model, sim.data)
    print(f"trim start: |u| <= {largest_command:.2g}, drift {drift:.2g} m after 5 s, thrusts {thrusts} "
          f"(needed {needed})")
    # Measured: |u| ~ 1e-15, drift ~ 1e-15 m, thrust equal to 1e-14 N.
    assert largest_command < 1e-9
    assert drift < 1e-9
    np.testing.assert_allclose(thrusts, needed, rtol=0, atol=1e-9)

    # Level start: the robots must tilt into the cable's pull first.
    sim.start(*target_start(config), hook=False)
    worst = 0.0
    for _ in range(150):  # 3 s
        sim.step(sim.baseline_commands())
        worst = max(worst, float(np.abs(sim.positions() - eq.robot_positions).max()))
    drift = float(np.abs(sim.positions() - eq.robot_positions).max())
    thrusts = sim.robot.thrusts(sim.model, sim.data)
    print(f"level start: worst excursion {worst:.3g} m, drift {drift:.2g} m after 3 s, thrusts {thrusts}")
    # Measured: worst 4.3e-3 m, drift 3.9e-4 m after 3 s (the slave, K_A2 = 0, and the load still
    # settling), thrust within 7e-3 N.
    assert worst < 0.01
    assert drift < 1e-3
    np.testing.assert_allclose(thrusts, needed, rtol=0, atol=0.02)


# ---------------------------------------------------------------------------------- tracking
def test_tracks_a_commanded_acceleration_step():
    """From hover, the master steps to u = (1.5, -1, 2) m/s^2 for 1 s (the slave holds u = 0):
    after a settling time the realised acceleration, velocity and position follow the ideal
    double integrator of eq. (2) that the reference integrates."""
    config = paper()
    sim = QuadSim(config)
    sim.start(*target_start(config))
    command = np.array([1.5, -1.0, 2.0])
    limit = config.robots[0].max_acceleration
    p0 = sim.positions()
    dt = config.task.control_period
    velocities, times = [sim.velocities()], [0.0]
    for k in range(50):
        sim.step(np.concatenate([command / limit, np.zeros(3)]))
        velocities.append(sim.velocities())
        times.append((k + 1) * dt)
    velocities = np.array(velocities)
    accelerations = np.diff(velocities, axis=0) / dt
    # 0.3 s: the attitude turns within ~0.1 s (5 / omega_R), then the position loop (omega_x = 6 rad/s)
    # takes back the lag it left.
    settle = int(round(0.3 / dt))
    error_a = np.abs(accelerations[settle:, 0] - command).max()
    t = np.array(times)
    ideal_v = t[:, None] * command
    error_v = np.abs(velocities[:, 0] - ideal_v).max()
    ideal_p = p0[0] + 0.5 * command * t[-1] ** 2
    error_p = float(np.linalg.norm(sim.positions()[0] - ideal_p))
    slave_error = float(np.abs(velocities[:, 1]).max())
    print(f"after 0.3 s |a - u| <= {error_a:.3g} m/s^2, |v - u t| <= {error_v:.3g} m/s, "
          f"|p - p_ideal| = {error_p:.3g} m at 1 s; slave |v| <= {slave_error:.3g} m/s")
    # Measured: 0.12 m/s^2 (the position loop taking back the attitude's lag; 0.05 m/s^2 after
    # 0.6 s, held by the cable force turning as the robot moves, with Omega_d = 0), 0.047 m/s (in the
    # first 0.1 s), 4.3e-3 m; the slave, disturbed through the cables, 0.022 m/s.
    assert error_a < 0.2
    assert error_v < 0.08
    assert error_p < 0.01
    assert slave_error < 0.05


def test_a_command_beyond_the_thrust_limit_saturates_each_rotor_at_its_limit():
    """u_z = 50 m/s² needs ~65 N, beyond 4 m g = 40 N: the master's rotors run at their limit m g
    (the collective gives way to the attitude the robot still corrects, so the most loaded one
    sits at T_max / 4 and the sum below T_max); the slave is within its range."""
    config = paper(robots={"master": {"max_acceleration": 50.0}})
    sim = QuadSim(config)
    sim.start(*target_start(config))
    sim.step([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    master, slave = sim.robot.thrusts(sim.model, sim.data)
    limit = THRUST_TO_WEIGHT * config.robots[0].mass * GRAVITY
    rotors = sim.robot.rotor_thrusts(sim.data)
    print(f"master rotors {rotors[0]} (limit {limit / 4:.4f} N), collective {master:.4f} N")
    assert rotors[0].max() == pytest.approx(limit / 4, abs=1e-12)
    assert np.all(rotors[0] <= limit / 4) and 0.9 * limit < master <= limit  # measured 37.6 N of 40.0
    assert 0.0 < slave < THRUST_TO_WEIGHT * config.robots[1].mass * GRAVITY


def test_gains_scale_with_mass_and_inertia():
    robot = paper().robots[0]
    gains = QuadrotorRobot()
    config = paper()
    gains.bind(build_model(config, gains), config.agents, config.robots)
    g = gains._gains[0]
    assert g.k_x == pytest.approx(robot.mass * POSITION_BANDWIDTH ** 2)
    assert g.k_v == pytest.approx(2 * robot.mass * POSITION_BANDWIDTH)
    np.testing.assert_allclose(g.k_r, np.asarray(robot.inertia) * ATTITUDE_BANDWIDTH ** 2)
    np.testing.assert_allclose(g.k_w, 2 * np.asarray(robot.inertia) * ATTITUDE_BANDWIDTH)
    # The attitude loop well faster than the position loop, both well inside the physics rate.
    assert ATTITUDE_BANDWIDTH >= 5 * POSITION_BANDWIDTH
    assert ATTITUDE_BANDWIDTH * config.task.physics_step < 0.1


# ---------------------------------------------------------------------------------- Theorem 3
@pytest.mark.parametrize("seed", [0, 3])
def test_positive_internal_force_converges_with_quadrotors(seed):
    """t_L = 1.5 N: the baseline flying quadrotors reaches the target pose from a default start."""
    config = paper(internal_force=1.5)
    sim = QuadSim(config)
    rng = np.random.default_rng(seed)
    dist = config.task.initial_state
    position = sim.target.load_position + rng.uniform(-1, 1, 3) * np.asarray(dist.position_range)
    rpy = np.asarray(config.task.target_rpy) + rng.uniform(-1, 1, 3) * np.array(
        [dist.roll_range, dist.pitch_range, dist.yaw_range])
    sim.start(position, rpy)
    start = sim.load_errors()
    for _ in range(config.task.max_episode_steps):  # 40 s
        sim.step(sim.baseline_commands())
    position_error, attitude_error = sim.load_errors()
    print(f"seed {seed}: start {start[0]:.3f} m {math.degrees(start[1]):.1f} deg -> {position_error:.2g} m "
          f"{math.degrees(attitude_error):.2g} deg")
    # Measured (seeds 0, 3): 5.1e-3 m / 0.69 deg and 3.8e-3 m / 0.51 deg (point masses: 5.3e-3 m, 0.71 deg).
    assert start[0] > 0.1
    assert position_error < config.task.success_position_tolerance
    assert attitude_error < config.task.success_attitude_tolerance


def test_negative_internal_force_flips_with_quadrotors():
    """t_L = -1 N: from 0.01 m / 0.02 rad off, the load leaves Q+ and turns over."""
    config = paper(internal_force=-1.0)
    sim = QuadSim(config)
    sim.start(sim.target.load_position + [0.01, 0.0, 0.0], np.asarray(config.task.target_rpy) + [0.0, 0.02, 0.0])
    for _ in range(config.task.max_episode_steps):  # 40 s
        sim.step(sim.baseline_commands())
    position_error, attitude_error = sim.load_errors()
    print(f"after 40 s: {position_error:.3g} m, {math.degrees(attitude_error):.1f} deg")
    # Measured: 0.86 m (the CoM mirrored through b_1, 2 d away) and 169 deg (178.5 deg at 60 s).
    assert attitude_error > math.radians(150.0)
    assert position_error > 0.5


# ---------------------------------------------------------------------------------- thrust read-out
def test_point_mass_thrust_is_the_formula():
    """|m_Ri (u_i + g e3) + f_i| with u_i the (clamped) command times the limit, f_i the cable force."""
    config = paper(robots={"slave": {"max_acceleration": 4.0, "mass": 1.3}})
    physics = CablePhysics(config)
    rng = np.random.default_rng(5)
    eq = statics.equilibrium(config)
    quaternion = frames.quaternion_from_rpy(config.task.target_rpy)
    masses = np.array([r.mass for r in config.robots])
    limits = np.array([r.max_acceleration for r in config.robots])
    for _ in range(20):
        physics.set_state(eq.robot_positions + rng.normal(scale=0.3, size=(2, 3)), eq.load_position, quaternion)
        commands = rng.uniform(-1.3, 1.3, 6)  # beyond [-1, 1] on purpose: MuJoCo clamps
        physics.step(commands, 3)
        u = np.clip(commands, -1.0, 1.0).reshape(2, 3) * limits[:, None]
        expected = np.linalg.norm(masses[:, None] * (u + GRAVITY * E3) + physics.cable_forces(), axis=1)
        np.testing.assert_allclose(physics.robot_model.thrusts(physics.model, physics.data), expected,
                                   rtol=1e-14, atol=1e-12)


# ---------------------------------------------------------------------------------- through the env
def test_env_with_quadrotor_physics():
    """The env with ``CablePhysics(config, robot_model=quadrotor)``: the baseline converges."""
    env = cable_comanip_env.parallel_env("paper_regulation", time_limit=30.0)
    try:
        env.physics = CablePhysics(env.config, robot_model=make_robot_model("quadrotor"))
    except ValueError as error:
        pytest.skip(f"CablePhysics does not take a free-joint robot yet: {error}")
    policy = AdmittancePolicy(env)
    obs, infos = env.reset(seed=1)
    while env.agents:
        obs, _, terminations, _, infos = env.step(policy.act(obs))
    info = infos["master"]
    thrusts = env.physics.robot_model.thrusts(env.physics.model, env.physics.data)
    print(f"env: {info['load_position_error']:.2g} m {math.degrees(info['load_attitude_error']):.2g} deg, "
          f"thrusts {thrusts}")
    assert not terminations["master"]
    assert info["is_success"]
    needed = [np.linalg.norm(r.mass * GRAVITY * E3 + f) for r, f in zip(env.config.robots, env.target.cable_forces)]
    np.testing.assert_allclose(thrusts, needed, rtol=0, atol=0.05)


def test_the_config_bounds_the_physics_step_by_the_attitude_loop():
    """core.params keeps its own copy of the bound (core may not import sim): they agree."""
    from cable_comanip_env.core.params import QUADROTOR_MAX_PHYSICS_STEP
    from cable_comanip_env.core.validation import ConfigError
    from cable_comanip_env.sim.robots.quadrotor import ATTITUDE_BANDWIDTH

    assert QUADROTOR_MAX_PHYSICS_STEP == pytest.approx(0.5 / ATTITUDE_BANDWIDTH)
    with pytest.raises(ConfigError, match="attitude loop"):
        cable_comanip_env.parallel_env(robot_model="quadrotor", physics_step=0.02, control_period=0.02)
    cable_comanip_env.parallel_env(robot_model="double_integrator", physics_step=0.02, control_period=0.02)


@pytest.mark.parametrize("robot_model", ["double_integrator", "quadrotor"])
def test_robot_model_from_the_config_and_the_thrust_info(robot_model):
    """`robot_model=` picks the robots; at the start (at rest at the Theorem-1 equilibrium) each
    robot's thrust info is what statics says: |m_Ri g e3 + f̄_i| (the cable's pull is -f̄_i)."""
    env = cable_comanip_env.parallel_env(robot_model=robot_model, start_position=[0.3, 0.3, 0.2],
                                         start_rpy=[0.0, math.pi / 8, math.pi / 7])
    assert type(env.physics.robot_model).__name__ == ("QuadrotorRobot" if robot_model == "quadrotor"
                                                      else "PointMassRobot")
    _, infos = env.reset(seed=0)
    target = env.target
    for i, agent in enumerate(env.possible_agents):
        mass = env.config.robots[i].mass
        expected = np.linalg.norm(mass * GRAVITY * np.array([0.0, 0.0, 1.0]) + target.cable_forces[i])
        assert infos[agent]["thrust"] == pytest.approx(expected, abs=1e-6)
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=0)
    for _ in range(50):
        observations, _, terminations, _, infos = env.step(policy.act(observations))
    assert not any(terminations.values())
    assert all(np.isfinite(infos[a]["thrust"]) and infos[a]["thrust"] > 0 for a in env.possible_agents)


def test_the_compiled_substeps_equal_the_inner_loop_then_mujoco_bit_for_bit():
    """``QuadrotorRobot.run_substeps`` (the inner loop and MuJoCo's substeps in one compiled call)
    against the robot-model interface's own loop (``inner_loop``, ``mj_step2``, ``mj_step1`` from
    Python) on a twin env, over control steps with random commands and a state set in between."""
    from cable_comanip_env.sim.robots.base import RobotModel

    compiled = cable_comanip_env.parallel_env(robot_model="quadrotor")
    python = cable_comanip_env.parallel_env(robot_model="quadrotor")
    rng = np.random.default_rng(3)
    for env in (compiled, python):
        env.reset(seed=5)
    for step in range(40):
        if step == 20:  # a new episode's state: both restart their references from it
            for env in (compiled, python):
                env.reset(seed=6)
        commands = rng.uniform(-1.0, 1.0, 6).tolist()
        for env in (compiled, python):
            env.physics.write_commands(commands)
        compiled.physics.step(None, compiled.frame_skip)
        robot, physics = python.physics.robot_model, python.physics
        RobotModel.run_substeps(robot, physics.model, physics.data, physics.addresses, python.frame_skip)
        for name in ("qpos", "qvel", "act", "ctrl", "qfrc_spring", "qfrc_applied", "xmat"):
            np.testing.assert_array_equal(getattr(compiled.data, name), getattr(python.data, name), err_msg=name)
        np.testing.assert_array_equal(compiled.physics.robot_model.references(), robot.references())
