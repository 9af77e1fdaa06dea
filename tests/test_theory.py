"""The simulator against the paper's theory (Tognon et al., RA-L 2018; see docs/model.md).

What is checked, and against what:

* Theorem 1 (equilibria): the equilibrium of :func:`statics.equilibrium` is static in MuJoCo
  (``qacc`` ~ 0 with the input eq. (3) gives there) and stays still under the baseline; it
  satisfies eqs. (1), (5)-(8) and the load's force and torque balance.
* Eq. (1) (cables): MuJoCo's spring read-out equals ``k (|l| - l0)^+ n`` computed here from
  the state, on both ends of the cable.
* Theorem 3 (stability) for t_L = 1.5, 0, -1 with numerical thresholds.
* Eq. (18) (storage function): the env's value is eq. (18) with the alignment term's
  coefficient corrected from t_L to 2 d t_L (the printed form is a storage function only for
  d = 0.5; see ``energy.storage_function``); V never increases along a closed-loop rollout;
  dV/dt = -v_R' B_A v_R - w_L' B_L w_L by finite differences.
* The control period: halving it leaves the baseline's results unchanged.

Numbers quoted in comments were measured on this code base (MuJoCo 3.x, Euler, 2 ms physics
step, 20 ms control period) and are printed by the tests (``pytest -s``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env import ConfigError
from cable_comanip_env.core import frames, statics

GRAVITY = 9.81
TARGET_POSITION = np.array([0.3, 0.3, 0.2])
TARGET_RPY = np.array([0.0, math.pi / 8, math.pi / 7])
INTERNAL_FORCES = (1.5, 0.0, -1.0)

# The paper's target and one more: far from the origin, with a roll and a yaw beyond pi/2, so a
# frame or sign slip that happens to cancel at the paper's pose shows up.
POSES = {
    "paper": {},
    "other": {"target_position": [-1.0, 2.0, 3.0], "target_rpy": [0.3, -0.5, 2.0]},
}

# A start well away from the target (0.2-0.25 m, 0.3 rad in pitch and yaw) but inside the
# default initial-state box, used wherever one perturbed start is enough.
PERTURBED_START = {"load_position": [0.5, 0.1, 0.35],
                   "load_rpy": [0.0, math.pi / 8 - 0.3, math.pi / 7 + 0.3]}


# ---------------------------------------------------------------------------------- helpers
def make_env(**overrides):
    """A paper-regulation env with overrides."""
    return cable_comanip_env.parallel_env("paper_regulation", **overrides)


def rollout(env, obs, callback=None):
    """Run the admittance baseline to the end of the episode.

    Args:
        env: a reset env.
        obs: the observations returned by ``reset``.
        callback: called as ``callback(env, infos)`` after every step.

    Returns:
        The last step's ``(infos, terminations)``.
    """
    policy = AdmittancePolicy(env)
    infos, terminations = None, None
    while env.agents:
        obs, _, terminations, _, infos = env.step(policy.act(obs))
        if callback is not None:
            callback(env, infos)
    return infos, terminations


def rotation_from_quaternion(q):
    """Rotation matrix of a unit quaternion (w, x, y, z), written out (not MuJoCo's, not SciPy's)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def eq1_cable_forces(config, robot_positions, load_position, rotation):
    """Eq. (1) written out here: f_i = k_i (|l_i| - l0_i)^+ l_i / |l_i| on the load [N]."""
    forces = np.zeros((2, 3))
    for i in range(2):
        anchor = load_position + rotation @ config.anchors_body[i]
        cable = robot_positions[i] - anchor
        length = np.linalg.norm(cable)
        stretch = length - config.cables[i].rest_length
        if stretch > 0.0:
            forces[i] = config.cables[i].stiffness * stretch * cable / length
    return forces


def physics_state(physics):
    """The full state from the named read-outs, as a dict of float64 arrays."""
    return {"robot_positions": physics.robot_positions(), "robot_velocities": physics.robot_velocities(),
            "load_position": physics.load_position(), "load_rotation": physics.load_rotation(),
            "load_velocity": physics.load_velocity(), "load_angular_velocity": physics.load_angular_velocity()}


def storage_eq18(config, target, state, alignment_gain=1.0):
    """Eq. (18) written out here, shifted so that V = 0 at the target equilibrium [J].

    Args:
        config: the env's config (parameter values only).
        target: the target :class:`statics.Equilibrium` (p̄_Ri, f̄_i, R̄_L, t_L).
        state: a dict as returned by :func:`physics_state`.
        alignment_gain: c in the alignment term ``c t_L (1 - (R̄_L e1)' R_L e1)``. The paper
            writes c = 1; the derivative of V cancels the torque of the internal force only
            for c = |Lb_1 - Lb_2| = 2 d (see :func:`test_storage_derivative_by_finite_differences`).
    """

    def raw(s):
        value = 0.0
        for i, gains in enumerate(config.gains):
            v = s["robot_velocities"][i]
            e = target.robot_positions[i] - s["robot_positions"][i]
            value += 0.5 * (v @ np.asarray(gains.inertia) @ v + e @ np.asarray(gains.stiffness) @ e)
            anchor = s["load_position"] + s["load_rotation"] @ config.anchors_body[i]
            cable = s["robot_positions"][i] - anchor
            stretch = max(np.linalg.norm(cable) - config.cables[i].rest_length, 0.0)
            value += 0.5 * config.cables[i].stiffness * stretch ** 2 - cable @ target.cable_forces[i]
        w = s["load_angular_velocity"]
        value += 0.5 * (config.load.mass * s["load_velocity"] @ s["load_velocity"]
                        + w @ (np.asarray(config.load.inertia) * w))
        cosine = target.load_rotation[:, 0] @ s["load_rotation"][:, 0]
        return value + alignment_gain * target.internal_force * (1.0 - cosine)

    at_target = {"robot_positions": target.robot_positions, "robot_velocities": np.zeros((2, 3)),
                 "load_position": target.load_position, "load_rotation": target.load_rotation,
                 "load_velocity": np.zeros(3), "load_angular_velocity": np.zeros(3)}
    return raw(state) - raw(at_target)


def dissipation(config, state):
    """v_R' B_A v_R + w_L' B_L w_L [W], the right-hand side of Theorem 3's dV/dt (negated)."""
    value = sum(v @ np.asarray(g.damping) @ v for v, g in zip(state["robot_velocities"], config.gains))
    w = state["load_angular_velocity"]
    return float(value + config.load.angular_damping * (w @ w))


def random_state(rng, config, internal_force, spread=1.0):
    """A random initial_state option: robots near the equilibrium of a random pose, moving."""
    position = TARGET_POSITION + spread * rng.uniform(-0.2, 0.2, 3)
    rpy = TARGET_RPY + spread * rng.uniform(-0.5, 0.5, 3)
    eq = statics.equilibrium(config, position, frames.rotation_from_rpy(rpy), internal_force)
    robots = eq.robot_positions + spread * rng.uniform(-0.05, 0.05, (2, 3))
    velocities = spread * rng.uniform(-0.2, 0.2, (2, 3))
    return {"load_position": position, "load_rpy": rpy,
            "robot_positions": {"master": robots[0], "slave": robots[1]},
            "robot_velocities": {"master": velocities[0], "slave": velocities[1]},
            "load_velocity": spread * rng.uniform(-0.2, 0.2, 3),
            "load_angular_velocity": spread * rng.uniform(-0.3, 0.3, 3)}


# ---------------------------------------------------------------------------------- Theorem 1
@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("internal_force", INTERNAL_FORCES)
def test_equilibrium_is_static_in_mujoco(internal_force, pose):
    """At the Theorem-1 equilibrium, at rest, with the input eq. (3) gives there, qacc = 0."""
    env = make_env(internal_force=internal_force, **POSES[pose])
    task, target, physics = env.config.task, env.target, env.physics
    physics.set_state(target.robot_positions, target.load_position, frames.quaternion_from_rpy(task.target_rpy))
    # Eq. (3) at the equilibrium: -B 0 - K p̄_R - f̄ + (K p̄_R + f̄) = 0, so ctrl = 0.
    physics.data.ctrl[:] = 0.0
    mujoco.mj_forward(physics.model, physics.data)
    qacc = np.abs(physics.data.qacc).max()
    print(f"t_L={internal_force} {pose}: max |qacc| = {qacc:.3g}")
    # Measured <= 5.2e-12: the robots feel the cable force divided by their 1e12 kg virtual mass
    # (<= 5e-12 m/s^2); the load's residual is rounding (~1e-15). 1e-9 is the brief's bound.
    assert qacc < 1e-9
    np.testing.assert_allclose(physics.cable_forces(), target.cable_forces, rtol=0, atol=1e-12)


@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("internal_force", INTERNAL_FORCES)
def test_equilibrium_holds_under_baseline(internal_force, pose):
    """From the equilibrium, the admittance baseline keeps the load still for 10 s."""
    env = make_env(internal_force=internal_force, time_limit=10.0, **POSES[pose])
    task = env.config.task
    obs, _ = env.reset(options={"initial_state": {"load_position": task.target_position,
                                                  "load_rpy": task.target_rpy}})
    policy = AdmittancePolicy(env)
    # The baseline acts on float32 observations, so its input at the equilibrium is not exactly
    # zero: measured <= 1.2e-6 m/s^2 (float32 ulp of ~1 m positions times K/M = 5/s^2).
    u = max(np.abs(policy.agents[a].acceleration(obs[a])).max() for a in obs)
    assert u < 1e-5
    start_position = env.physics.load_position()
    start_axis = env.physics.load_rotation()[:, 0]
    drift = {"position": 0.0, "attitude": 0.0}

    def track(env, _):
        drift["position"] = max(drift["position"], np.linalg.norm(env.physics.load_position() - start_position))
        cosine = min(1.0, float(env.physics.load_rotation()[:, 0] @ start_axis))
        drift["attitude"] = max(drift["attitude"], math.acos(cosine))

    infos, terminations = rollout(env, obs, track)
    print(f"t_L={internal_force} {pose}: u0 = {u:.3g} m/s^2, drift {drift['position']:.3g} m, "
          f"{drift['attitude']:.3g} rad")
    assert not terminations["master"]
    assert infos["master"]["time"] == pytest.approx(10.0)
    # Measured <= 2.8e-7 m and <= 6.4e-7 rad (t_L = 0 drifts most: every attitude is an
    # equilibrium there, so nothing pulls the float32 rounding back). 1e-5 leaves > 15x margin;
    # a 1e-5 m error in Theorem 1's cable lengths (2e-4 N) already fails this test and the static one above.
    assert drift["position"] < 1e-5
    assert drift["attitude"] < 1e-5


@pytest.mark.parametrize("pose", list(POSES))
@pytest.mark.parametrize("internal_force", INTERNAL_FORCES + (2.5,))
def test_theorem1_against_maths(internal_force, pose):
    """The equilibrium satisfies eqs. (1), (5)-(8) and the load's force and torque balance."""
    env = make_env(internal_force=internal_force, **POSES[pose])
    config, eq = env.config, env.target
    rotation = frames.rotation_from_rpy(config.task.target_rpy)
    np.testing.assert_allclose(eq.load_rotation, rotation, rtol=0, atol=1e-15)
    # Eqs. (6)-(8) written out here.
    axis = rotation[:, 0]
    weight_share = 0.5 * config.load.mass * GRAVITY * np.array([0.0, 0.0, 1.0])
    expected_forces = np.stack([weight_share + internal_force * axis, weight_share - internal_force * axis])
    np.testing.assert_allclose(eq.cable_forces, expected_forces, rtol=0, atol=1e-12)
    # Eq. (1) at p̄_R gives back f̄ (via maths and via the formula written here).
    np.testing.assert_allclose(statics.cable_forces(config, eq.robot_positions, eq.load_position, rotation),
                               eq.cable_forces, rtol=0, atol=1e-12)
    np.testing.assert_allclose(eq1_cable_forces(config, eq.robot_positions, eq.load_position, rotation),
                               eq.cable_forces, rtol=0, atol=1e-12)
    # Eq. (5) gives back t_L.
    assert statics.internal_force(eq.cable_forces, rotation) == pytest.approx(internal_force, abs=1e-12)
    # Force balance: the cables carry the weight; torque about the CoM vanishes.
    np.testing.assert_allclose(eq.cable_forces.sum(axis=0), config.load.mass * GRAVITY * np.array([0, 0, 1.0]),
                               rtol=0, atol=1e-12)
    lever_arms = config.anchors_body @ rotation.T
    np.testing.assert_allclose(np.cross(lever_arms, eq.cable_forces).sum(axis=0), 0.0, rtol=0, atol=1e-12)
    # Cable lengths |f̄|/k + l0 along f̄; forcing input K p̄_R + f̄ (the slave's K = 0).
    for i in range(2):
        cable = eq.robot_positions[i] - (eq.load_position + lever_arms[i])
        norm = np.linalg.norm(eq.cable_forces[i])
        cable_params = config.cables[i]
        assert np.linalg.norm(cable) == pytest.approx(norm / cable_params.stiffness + cable_params.rest_length,
                                                      abs=1e-12)
        np.testing.assert_allclose(np.cross(cable, eq.cable_forces[i]), 0.0, rtol=0, atol=1e-12)
        assert cable @ eq.cable_forces[i] > 0.0  # pulls towards the robot
        np.testing.assert_allclose(
            eq.forcing_inputs[i], np.asarray(config.gains[i].stiffness) @ eq.robot_positions[i] + eq.cable_forces[i],
            rtol=0, atol=1e-12)
    np.testing.assert_array_equal(eq.forcing_inputs[1], eq.cable_forces[1])


@pytest.mark.parametrize("pitch, sign, agent", [
    (math.pi / 2, 1.0, "master"),     # beam axis -e3, t_L = m g/2: f̄_1 = (m g/2 - t_L) e3 = 0
    (-math.pi / 2, 1.0, "slave"),     # beam axis +e3, t_L = m g/2: f̄_2 = (m g/2 - t_L) e3 = 0
    (math.pi / 2, -1.0, "slave"),     # beam axis -e3, t_L = -m g/2 (compression): f̄_2 = 0
])
def test_singular_equilibrium_vertical_beam(pitch, sign, agent):
    """A vertical beam with |t_L| = m_L g / 2 zeroes one cable's force: Theorem 1 is singular."""
    config = make_env().config
    half_weight = 0.5 * config.load.mass * GRAVITY
    internal_force = sign * half_weight
    rotation = frames.rotation_from_rpy([0.0, pitch, 0.3])
    with pytest.raises(statics.SingularEquilibriumError, match=agent):
        statics.equilibrium(config, TARGET_POSITION, rotation, internal_force)
    # The env refuses such a task at construction, with the same error.
    with pytest.raises(statics.SingularEquilibriumError):
        make_env(target_rpy=[0.0, pitch, 0.3], internal_force=internal_force)
    # Just off the singular force the equilibrium exists (the singularity is a point, not a band).
    eq = statics.equilibrium(config, TARGET_POSITION, rotation, internal_force * (1 - 1e-3))
    assert np.linalg.norm(eq.cable_forces, axis=1).min() == pytest.approx(1e-3 * half_weight, rel=1e-6)


def test_a_weightless_load_is_refused_before_theorem1():
    """With (almost) no weight and t_L = 0 both desired cable forces would vanish; but a 1e-12 kg
    load on 20 N/m cables cannot be simulated at any accepted step, and the config says so."""
    with pytest.raises(ConfigError, match="stability limit"):
        make_env(load={"mass": 1e-12}, internal_force=0.0)


# ---------------------------------------------------------------------------------- eq. (1)
def test_cable_force_readout_matches_eq1():
    """physics.cable_forces() and the load's spring wrench equal eq. (1) on random states.

    Half the robots are placed closer to their anchor than the rest length (slack cables), the
    other half farther (taut), at random poses of the load.
    """
    env = make_env()
    config, physics = env.config, env.physics
    rng = np.random.default_rng(1234)
    rest = np.array([c.rest_length for c in config.cables])
    slack_seen = taut_seen = 0
    for _ in range(200):
        load_position = rng.uniform(-2.0, 2.0, 3)
        quaternion = rng.normal(size=4)
        rotation = rotation_from_quaternion(quaternion)
        anchors = load_position + config.anchors_body @ rotation.T
        directions = rng.normal(size=(2, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        lengths = rest * rng.uniform(0.2, 1.8, 2)
        robots = anchors + lengths[:, None] * directions
        physics.set_state(robots, load_position, quaternion, rng.normal(size=(2, 3)), rng.normal(size=3),
                          rng.normal(size=3))
        np.testing.assert_allclose(physics.anchor_positions(), anchors, rtol=0, atol=1e-12)
        expected = eq1_cable_forces(config, robots, load_position, rotation)
        forces = physics.cable_forces()
        # MuJoCo's tendon spring is k (L - l0) times the tendon Jacobian (n at the robot): equal to
        # eq. (1) up to rounding of ~1e-15 N; 1e-9 N is the brief's bound.
        np.testing.assert_allclose(forces, expected, rtol=0, atol=1e-9)
        for i in range(2):
            if lengths[i] <= rest[i]:
                slack_seen += 1
                assert np.all(forces[i] == 0.0), "a slack cable must exert exactly no force"
            else:
                taut_seen += 1
                assert np.linalg.norm(forces[i]) > 0.0
        # The other end: MuJoCo applies f_1 + f_2 to the load's slide joints and, on its ball
        # joint, the torque sum Lb_i x (R_L' f_i) in the load frame (eq. (1) at the anchors).
        spring = physics.data.qfrc_spring
        np.testing.assert_allclose(spring[physics.load_velocity_dofs], expected.sum(axis=0), rtol=0, atol=1e-9)
        torque = sum(np.cross(config.anchors_body[i], rotation.T @ expected[i]) for i in range(2))
        np.testing.assert_allclose(spring[physics.load_angular_velocity_dofs], torque, rtol=0, atol=1e-9)
    assert slack_seen > 50 and taut_seen > 50


# ---------------------------------------------------------------------------------- Theorem 3
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_positive_internal_force_converges(seed):
    """t_L = 1.5: the desired pose Q+ is reached from default starts (the paper's Fig. 6)."""
    env = make_env(internal_force=1.5, time_limit=40.0)
    obs, start = env.reset(seed=seed)
    infos, terminations = rollout(env, obs)
    info = infos["master"]
    print(f"seed {seed}: start {start['master']['load_position_error']:.3f} m "
          f"{math.degrees(start['master']['load_attitude_error']):.1f} deg -> "
          f"{info['load_position_error']:.2g} m {math.degrees(info['load_attitude_error']):.2g} deg, "
          f"V = {info['storage']:.2g} J")
    assert not terminations["master"]
    # The paper's success criterion (0.02 m, 5 deg). Measured at 40 s, seeds 0-5: <= 5.3e-3 m
    # and <= 0.71 deg, settled (inside the criterion for good) by 11-23 s.
    assert info["load_position_error"] < 0.02
    assert info["load_attitude_error"] < math.radians(5.0)
    assert info["is_success"]
    # V -> 0 at Q+; measured <= 1.2e-4 J at 40 s, from ~0.6-1.5 J at the start.
    assert 0.0 <= info["storage"] < 1e-3


def test_zero_internal_force_ends_where_it_started():
    """t_L = 0: the system comes to rest at an attitude that depends on the start (Fig. 6)."""
    finals = []
    for seed in (0, 1, 2, 3):
        env = make_env(internal_force=0.0, time_limit=40.0)
        obs, _ = env.reset(seed=seed)
        infos, terminations = rollout(env, obs)
        physics = env.physics
        speed = max(np.abs(physics.robot_velocities()).max(), np.abs(physics.load_velocity()).max(),
                    np.abs(physics.load_angular_velocity()).max())
        info = infos["master"]
        finals.append((info["load_position_error"], info["load_attitude_error"], info["is_success"]))
        print(f"seed {seed}: final {info['load_position_error']:.3g} m, "
              f"{math.degrees(info['load_attitude_error']):.2f} deg, speed {speed:.2g}, V {info['storage']:.2g}")
        assert not terminations["master"]
        # At rest: measured <= 1e-4 m/s or rad/s at 40 s (from ~1 m/s peaks).
        assert speed < 1e-3
        # With t_L = 0 every attitude is an equilibrium with V = 0 (the alignment term vanishes):
        # V still falls to ~0 (measured <= 3e-8 J) although the attitude error does not.
        assert abs(info["storage"]) < 1e-5
    errors = np.degrees([f[1] for f in finals])
    # Measured final attitude errors: 24.3, 23.8, 9.6, 1.9 deg. The spread (22 deg) is the
    # attitude's memory of the start; with t_L = 1.5 the same seeds all end below 0.8 deg.
    assert errors.max() - errors.min() > 10.0
    assert not all(f[2] for f in finals)


@pytest.mark.parametrize("position_offset, rpy_offset", [
    ([0.01, 0.0, 0.0], [0.0, 0.02, 0.0]),
    ([0.0, -0.01, 0.01], [0.0, 0.0, -0.02]),
])
def test_negative_internal_force_settles_reversed(position_offset, rpy_offset):
    """t_L = -1: even from 0.01 m / 0.02 rad off, the load leaves Q+ and settles in Q-."""
    env = make_env(internal_force=-1.0, time_limit=60.0)
    target, config = env.target, env.config
    obs, _ = env.reset(options={"initial_state": {"load_position": target.load_position + position_offset,
                                                  "load_rpy": TARGET_RPY + rpy_offset}})
    closest = {"error": math.inf}

    def track(env, infos):
        if infos["master"]["time"] > 20.0:
            closest["error"] = min(closest["error"], infos["master"]["load_position_error"])

    infos, terminations = rollout(env, obs, track)
    info = infos["master"]
    mirrored = target.load_position + 2.0 * target.load_rotation @ config.anchors_body[0]
    distance = np.linalg.norm(env.physics.load_position() - mirrored)
    print(f"final attitude error {math.degrees(info['load_attitude_error']):.2f} deg, "
          f"{distance:.3g} m from the mirrored position, V = {info['storage']:.5f} J")
    assert not terminations["master"]
    # Q-: beam reversed. Measured 178.5-179.0 deg at 60 s (the last degrees converge slowly).
    assert info["load_attitude_error"] > math.radians(170.0)
    # ... and its CoM mirrored through b̄_1, 2d = 0.866 m away from p̄_L: measured 0.011-0.014 m.
    assert distance < 0.05
    assert not info["is_success"]
    # After 20 s the load is never within 0.5 m of the target again.
    assert closest["error"] > 0.5
    # At Q- every term of V vanishes except 2 d t_L (1 - cos(pi)) = 4 d t_L = -1.732 J (the
    # cable forces at Q- are f̄_i again, the master is back at p̄_R1).
    expected = 4.0 * config.load.anchor_offset * config.task.internal_force
    assert info["storage"] == pytest.approx(expected, abs=0.01)


# ---------------------------------------------------------------------------------- eq. (18)
def test_storage_info_is_eq18():
    """infos["storage"] is eq. (18) with the alignment gain 2 d, zero at the target."""
    env = make_env(internal_force=1.5)
    rng = np.random.default_rng(7)
    _, infos = env.reset(options={"initial_state": {"load_position": TARGET_POSITION, "load_rpy": TARGET_RPY}})
    assert abs(infos["master"]["storage"]) < 1e-12
    for _ in range(20):
        _, infos = env.reset(options={"initial_state": random_state(rng, env.config, 1.5)})
        gain = 2.0 * env.config.load.anchor_offset
        expected = storage_eq18(env.config, env.target, physics_state(env.physics), gain)
        assert infos["master"]["storage"] == pytest.approx(expected, abs=1e-9)
        assert infos["slave"]["storage"] == infos["master"]["storage"]


@pytest.mark.parametrize("internal_force, control_period, time_limit", [
    (1.5, 0.02, 20.0), (1.5, 0.002, 10.0), (-1.0, 0.02, 20.0)])
def test_storage_does_not_increase(internal_force, control_period, time_limit):
    """Along a closed-loop rollout with constant forcing input, V never increases."""
    env = make_env(internal_force=internal_force, time_limit=time_limit, control_period=control_period)
    config, target = env.config, env.target
    gain = 2.0 * config.load.anchor_offset
    obs, infos = env.reset(options={"initial_state": PERTURBED_START})
    env_values = [infos["master"]["storage"]]
    corrected = [storage_eq18(config, target, physics_state(env.physics), gain)]
    losses = [dissipation(config, physics_state(env.physics))]

    def record(env, infos):
        state = physics_state(env.physics)
        env_values.append(infos["master"]["storage"])
        corrected.append(storage_eq18(config, target, state, gain))
        losses.append(dissipation(config, state))

    rollout(env, obs, record)
    steps_env, steps_corrected = np.diff(env_values), np.diff(corrected)
    losses = np.asarray(losses)
    predicted = -0.5 * (losses[1:] + losses[:-1]) * control_period  # trapezoid of -dissipation
    balance = abs(steps_corrected.sum() - predicted.sum()) / abs(predicted.sum())
    print(f"t_L={internal_force}, control period {control_period * 1e3:g} ms: V {env_values[0]:.4f} -> "
          f"{env_values[-1]:.4g} J; max step of V: eq.(18) {steps_env.max():.3g} J, "
          f"with 2d t_L {steps_corrected.max():.3g} J; energy balance (2d t_L) rel. error {balance:.3g}, "
          f"eq.(18) {abs(steps_env.sum() - predicted.sum()) / abs(predicted.sum()):.3g}")
    # Measured: V decreases at every single step, with no discretisation overshoot: the largest
    # step is -4.8e-6 J (20 ms, 20 s), -7.1e-6 J (2 ms, 10 s) for t_L = 1.5 and -1.4e-4 J for
    # t_L = -1; over 40 s (seeds 0-3, also with initial velocities) it stays below -2.5e-8 J per
    # 20 ms step and -2.5e-9 J per 2 ms step.
    # 1e-10 J allows for rounding of V (~10 J terms, ~1e-14 J) and is far below any real gain.
    assert steps_env.max() < 1e-10
    assert steps_corrected.max() < 1e-10
    # Energy balance sum dV = -int (v_R' B_A v_R + w' B_L w) dt for the storage function whose
    # derivative is exactly that (alignment gain 2d): measured relative error 5e-6 (t_L = 1.5)
    # with a 2 ms control period, where only the Euler step errs; 1.0 % / 0.4 % with 20 ms, where
    # the zero-order hold and the 20 ms trapezoid err too. (Eq. (18) as written: 1.8 % / 10 %.)
    assert balance < (1e-3 if control_period == env.config.task.physics_step else 0.03)


FD_STEP = 1e-6  # s; the forward difference errs by O(h): measured <= 5e-6 W at h = 1e-6


@pytest.mark.parametrize("storage, anchor_offset", [
    ("env", 0.5),
    ("env", 0.433),
    ("printed", 0.5),  # the paper's printed coefficient (gain 1) is right only at 2 d = 1
])
def test_storage_derivative_by_finite_differences(storage, anchor_offset):
    """dV/dt = -v_R' B_A v_R - w_L' B_L w_L at random states (Theorem 3's proof).

    Differentiating eq. (18): the work of the constant f̄_i at the anchors gives the torque term
    w_L . sum_i Lb_i x (R_L' f̄_i) = 2 d t_L w_L . (e1 x R_L' R̄_L e1), and the alignment term
    c t_L (1 - (R̄_L e1)' R_L e1) gives -c t_L times the same; they cancel only for c = 2 d.
    The paper prints c = 1 (Table I's d = 0.433), which satisfies the identity only at
    d = 0.5; the env uses c = 2 d, which satisfies it for any d.
    """
    env = make_env(internal_force=1.5, anchor_offset=anchor_offset, physics_step=FD_STEP,
                   control_period=FD_STEP)
    config, target, physics = env.config, env.target, env.physics
    rng = np.random.default_rng(3)
    errors, residuals = [], []
    for _ in range(6):
        _, infos = env.reset(options={"initial_state": random_state(rng, config, 1.5)})
        before = physics_state(physics)
        forces = physics.cable_forces()
        actions = {}
        for i, agent in enumerate(cable_comanip_env.AGENTS):
            g = config.gains[i]
            # Eq. (3) on the float64 state (the float32 action costs ~1e-7 W of dV/dt).
            u = np.linalg.solve(np.asarray(g.inertia), -np.asarray(g.damping) @ before["robot_velocities"][i]
                                - np.asarray(g.stiffness) @ before["robot_positions"][i] - forces[i]
                                + target.forcing_inputs[i])
            actions[agent] = (u / config.robots[i].max_acceleration).astype(np.float32)
            assert np.abs(actions[agent]).max() < 1.0  # no clipping
        _, _, _, _, infos_after = env.step(actions)
        after = physics_state(physics)
        if storage == "env":
            v0, v1 = infos["master"]["storage"], infos_after["master"]["storage"]
        else:
            v0, v1 = storage_eq18(config, target, before, 1.0), storage_eq18(config, target, after, 1.0)
        derivative = (v1 - v0) / FD_STEP
        errors.append(derivative + dissipation(config, before))
        w, axis = before["load_angular_velocity"], before["load_rotation"].T @ target.load_rotation[:, 0]
        residuals.append((2 * config.load.anchor_offset - 1) * 1.5 * w @ np.cross([1.0, 0, 0], axis))
    print(f"{storage} V, d={anchor_offset}: dV/dt + dissipation = {np.array2string(np.array(errors), precision=3)}"
          f" W; (2d-1) t_L w.(e1 x a) = {np.array2string(np.array(residuals), precision=3)} W")
    # Measured |error| <= 9e-6 W where the identity holds (O(h): 10x larger at h = 1e-5), while
    # dV/dt itself is ~0.4-1.2 W and the (2d - 1) term at d = 0.433 is 5e-3 to 2e-2 W.
    np.testing.assert_allclose(errors, 0.0, atol=1e-4)


# ---------------------------------------------------------------------------------- timing
@pytest.mark.parametrize("start", ["seed0", "perturbed"])
def test_halving_control_period(start):
    """A 10 ms control period gives the same trajectory and results as the default 20 ms."""
    runs = {}
    for period in (0.02, 0.01):
        env = make_env(internal_force=1.5, time_limit=40.0, control_period=period)
        if start == "seed0":
            obs, _ = env.reset(seed=0)
        else:
            obs, _ = env.reset(options={"initial_state": PERTURBED_START})
        every = int(round(0.02 / period))
        samples = {"position": [], "axis": [], "steps": 0}

        def record(env, _):
            samples["steps"] += 1
            if samples["steps"] % every == 0 and env.physics.time <= 10.0 + 1e-9:
                samples["position"].append(env.physics.load_position())
                samples["axis"].append(env.physics.load_rotation()[:, 0])

        infos, _ = rollout(env, obs, record)
        runs[period] = (np.array(samples["position"]), np.array(samples["axis"]), infos["master"])
    (p1, a1, i1), (p2, a2, i2) = runs[0.02], runs[0.01]
    assert p1.shape == p2.shape == (500, 3)
    position_gap = np.linalg.norm(p1 - p2, axis=1).max()
    attitude_gap = np.arccos(np.clip(np.einsum("ij,ij->i", a1, a2), -1.0, 1.0)).max()
    final_position_gap = abs(i1["load_position_error"] - i2["load_position_error"])
    final_attitude_gap = abs(i1["load_attitude_error"] - i2["load_attitude_error"])
    print(f"{start}: over 10 s max gap {position_gap:.3g} m, {attitude_gap:.3g} rad; final errors "
          f"{i1['load_position_error']:.5f} vs {i2['load_position_error']:.5f} m, "
          f"{math.degrees(i1['load_attitude_error']):.4f} vs {math.degrees(i2['load_attitude_error']):.4f} deg")
    # Measured over 10 s (also for t_L = 0 and -1, seeds 0-1): <= 1.6e-3 m and <= 2.5e-3 rad, the
    # zero-order hold's O(period) effect. A few mm is "not material" against the 0.02 m task
    # tolerance; a real dependence on the period (e.g. a wrong frame_skip) moves the load by cm.
    assert position_gap < 3e-3
    assert attitude_gap < 3e-3
    # Final (40 s) errors: measured differences <= 1.2e-5 m and <= 1.8e-5 rad.
    assert final_position_gap < 1e-4
    assert final_attitude_gap < math.radians(0.01)
    assert i1["is_success"] and i2["is_success"]
