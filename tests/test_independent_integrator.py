"""The MuJoCo env against an independent integration of the paper's equations (1)-(3).

Everything about the dynamics is written out here, sharing no code with the env: cable forces
(eq. (1)), robots as double integrators (eq. (2)), the load's Newton-Euler equations with
angular damping B_L, the quaternion kinematics, Theorem 1's forcing input and the admittance
controller (eq. (3)). Only parameter values are read from ``env.config``. SciPy's DOP853
integrates the resulting ODE with rtol = atol = 1e-10.

The controller is sampled like the env samples it: u_i is computed from the state at the start
of each 20 ms control period and held for the whole period (zero-order hold). To be faithful to
the env, the measured position, velocity and cable force and the forcing input are rounded to
float32 (the env's observations are float32) and so is the normalised action (the baseline
returns float32 actions). Without the rounding the two runs would differ by float32 noise fed
through the loop, far below the tolerances used here; with it they see the same inputs.

Not modelled here, because the env's model makes it negligible: the robots' 1e12 kg virtual
mass lets the cable tension move them by t / 1e12 m/s^2 (< 4e-11 m/s^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cable_comanip_env
from baselines import AdmittancePolicy

GRAVITY = 9.81
E3 = np.array([0.0, 0.0, 1.0])
HORIZON = 10.0  # s, 500 control steps

STARTS = {
    # The brief's start: 0.245 m off, pitch and yaw 0.3 rad off, at rest.
    "pose_offset": {"position": [0.2, -0.1, 0.1], "rpy": [0.0, 0.3, -0.3]},
    # Also excite roll (uncontrollable, kept only by B_L) and give everything a velocity, so the
    # gyroscopic term and the full 3-axis rotation are exercised.
    "moving": {"position": [-0.15, 0.2, -0.1], "rpy": [0.2, -0.25, 0.35],
               "load_velocity": [0.1, -0.2, 0.15], "load_angular_velocity": [0.4, -0.1, 0.2],
               "robot_velocities": [[0.1, 0.0, -0.1], [0.0, 0.2, 0.1]]},
}


# ------------------------------------------------------------------------- the equations
def quaternion_product(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quaternion_from_rpy(roll, pitch, yaw):
    """q of R = Rz(yaw) Ry(pitch) Rx(roll), as the product of the three axis rotations."""
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    qy = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return quaternion_product(qz, quaternion_product(qy, qx))


def rotation(q):
    """Rotation matrix (world from load frame) of a quaternion (w, x, y, z), normalised first."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class PaperModel:
    """Eqs. (1)-(3) and Theorem 1 for the parameter values of an env config.

    State y (25): p_R1, p_R2 (6) [m]; v_R1, v_R2 (6) [m/s]; p_L (3) [m]; v_L (3) [m/s]; q_L (4,
    w x y z, world from load frame); w_L (3, load frame) [rad/s].
    """

    def __init__(self, config):
        load = config.load
        self.mass = load.mass
        self.inertia = np.array(load.inertia)
        self.angular_damping = load.angular_damping
        self.anchors = np.array([[load.anchor_offset, 0.0, 0.0], [-load.anchor_offset, 0.0, 0.0]])
        self.stiffness = np.array([c.stiffness for c in config.cables])
        self.rest_length = np.array([c.rest_length for c in config.cables])
        self.gain_m = [np.array(g.inertia) for g in config.gains]
        self.gain_b = [np.array(g.damping) for g in config.gains]
        self.gain_k = [np.array(g.stiffness) for g in config.gains]
        self.max_acceleration = np.array([r.max_acceleration for r in config.robots])
        self.min_tension = math.inf

    def cable_forces(self, robots, load_position, load_rotation):
        """Eq. (1): f_i = k_i (|l_i| - l0_i)^+ n_i, the force of cable i on the load [N]."""
        forces = np.zeros((2, 3))
        for i in range(2):
            cable = robots[i] - (load_position + load_rotation @ self.anchors[i])
            length = np.linalg.norm(cable)
            if length > self.rest_length[i]:
                forces[i] = self.stiffness[i] * (length - self.rest_length[i]) * cable / length
        return forces

    def derivative(self, _t, y, u):
        """dy/dt with the robots' commanded accelerations u (6,) held constant."""
        robots = y[0:6].reshape(2, 3)
        q, w = y[18:22], y[22:25]
        load_rotation = rotation(q)
        f = self.cable_forces(robots, y[12:15], load_rotation)
        torque = (np.cross(self.anchors[0], load_rotation.T @ f[0]) + np.cross(self.anchors[1], load_rotation.T @ f[1])
                  - self.angular_damping * w - np.cross(w, self.inertia * w))
        dy = np.empty(25)
        dy[0:6] = y[6:12]                                   # eq. (2)
        dy[6:12] = u
        dy[12:15] = y[15:18]
        dy[15:18] = (f[0] + f[1]) / self.mass - GRAVITY * E3
        dy[18:22] = 0.5 * quaternion_product(q, np.array([0.0, *w]))   # dR/dt = R S(w)
        dy[22:25] = torque / self.inertia                   # J diagonal
        return dy

    def equilibrium(self, load_position, load_rotation, internal_force):
        """Theorem 1, eqs. (6)-(8): robot positions p̄_R (2, 3) and forcing inputs pi_A (2, 3)."""
        axis = load_rotation[:, 0]
        forces = np.stack([0.5 * self.mass * GRAVITY * E3 + internal_force * axis,
                           0.5 * self.mass * GRAVITY * E3 - internal_force * axis])
        norms = np.linalg.norm(forces, axis=1)
        robots = (load_position + self.anchors @ load_rotation.T
                  + ((norms / self.stiffness + self.rest_length) / norms)[:, None] * forces)
        inputs = np.stack([self.gain_k[i] @ robots[i] + forces[i] for i in range(2)])
        return robots, inputs

    def admittance(self, y, forcing_inputs):
        """Eq. (3) on float32-rounded measurements, as the env's baseline sees them [m/s^2]."""
        robots, velocities = y[0:6].reshape(2, 3), y[6:12].reshape(2, 3)
        f = self.cable_forces(robots, y[12:15], rotation(y[18:22]))
        self.min_tension = min(self.min_tension, *np.linalg.norm(f, axis=1))
        f32 = lambda x: np.asarray(x, dtype=np.float32).astype(np.float64)  # noqa: E731
        u = np.zeros(6)
        for i in range(2):
            acceleration = np.linalg.solve(self.gain_m[i], -self.gain_b[i] @ f32(velocities[i])
                                           - self.gain_k[i] @ f32(robots[i]) - f32(f[i]) + f32(forcing_inputs[i]))
            action = np.clip(f32(acceleration / self.max_acceleration[i]), -1.0, 1.0)
            u[3 * i:3 * i + 3] = action * self.max_acceleration[i]
        return u


# ------------------------------------------------------------------------- the comparison
def compare(start_name, physics_step=0.002):
    """Run the env (baseline) and the independent model side by side from one start.

    Returns:
        dict of arrays over the 500 control steps: ``position`` (|Δp_L| [m]), ``attitude``
        (angle between the beam axes [rad]), ``robots`` (max |Δp_Ri| per axis [m]); and scalars
        ``travel`` (largest |p_L - p_L(0)| [m]), ``turn`` (largest beam-axis rotation [rad]),
        ``min_tension`` [N] seen by the independent controller.
    """
    env = cable_comanip_env.parallel_env("paper_regulation", internal_force=1.5, time_limit=HORIZON,
                                         physics_step=physics_step)
    config, task = env.config, env.config.task
    model = PaperModel(config)
    spec = STARTS[start_name]
    target_rpy = np.array(task.target_rpy)
    target_rotation = rotation(quaternion_from_rpy(*target_rpy))
    _, forcing_inputs = model.equilibrium(np.array(task.target_position), target_rotation, task.internal_force)
    # Theorem 1 written here agrees with the env's to rounding (both are eqs. (6)-(8)).
    np.testing.assert_allclose(forcing_inputs, env.target.forcing_inputs, rtol=0, atol=1e-12)

    load_position = np.array(task.target_position) + spec["position"]
    rpy = target_rpy + spec["rpy"]
    q0 = quaternion_from_rpy(*rpy)
    robots, _ = model.equilibrium(load_position, rotation(q0), task.internal_force)
    robot_velocities = np.array(spec.get("robot_velocities", np.zeros((2, 3))), dtype=float)
    load_velocity = np.array(spec.get("load_velocity", np.zeros(3)), dtype=float)
    angular_velocity = np.array(spec.get("load_angular_velocity", np.zeros(3)), dtype=float)
    obs, _ = env.reset(options={"initial_state": {
        "load_position": load_position, "load_rpy": rpy,
        "robot_positions": {"master": robots[0], "slave": robots[1]},
        "robot_velocities": {"master": robot_velocities[0], "slave": robot_velocities[1]},
        "load_velocity": load_velocity, "load_angular_velocity": angular_velocity}})
    np.testing.assert_allclose(env.physics.load_quaternion(), q0, rtol=0, atol=1e-15)
    y = np.concatenate([robots.ravel(), robot_velocities.ravel(), load_position, load_velocity, q0,
                        angular_velocity])

    policy = AdmittancePolicy(env)
    period = env.dt
    out = {"position": [], "attitude": [], "robots": []}
    travel = turn = 0.0
    axis0 = rotation(q0)[:, 0]
    for step in range(env.max_episode_steps):
        u = model.admittance(y, forcing_inputs)   # zero-order hold over [t_k, t_k + period]
        solution = solve_ivp(model.derivative, (step * period, (step + 1) * period), y, method="DOP853",
                             rtol=1e-10, atol=1e-10, args=(u,))
        assert solution.success, solution.message
        y = solution.y[:, -1].copy()
        y[18:22] /= np.linalg.norm(y[18:22])
        obs, _, terminations, _, infos = env.step(policy.act(obs))
        assert not terminations["master"], infos["master"]["termination_reason"]
        physics = env.physics
        assert physics.time == pytest.approx((step + 1) * period, abs=1e-9)
        axis = rotation(y[18:22])[:, 0]
        out["position"].append(np.linalg.norm(physics.load_position() - y[12:15]))
        out["attitude"].append(math.acos(min(1.0, float(physics.load_rotation()[:, 0] @ axis))))
        out["robots"].append(np.abs(physics.robot_positions() - y[0:6].reshape(2, 3)).max())
        travel = max(travel, np.linalg.norm(y[12:15] - load_position))
        turn = max(turn, math.acos(min(1.0, float(axis @ axis0))))
    result = {k: np.array(v) for k, v in out.items()}
    result.update(travel=travel, turn=turn, min_tension=model.min_tension)
    print(f"{start_name}, physics step {physics_step * 1e3:g} ms: max |Δp_L| {result['position'].max():.3g} m, "
          f"beam axes {result['attitude'].max():.3g} rad, robots {result['robots'].max():.3g} m "
          f"(load travels {travel:.3f} m, turns {turn:.3f} rad, min tension {model.min_tension:.3f} N)")
    return result


@pytest.fixture(scope="module")
def comparisons():
    """Comparison results by (start, physics step), computed once per module."""
    cache = {}

    def get(start, physics_step=0.002):
        if (start, physics_step) not in cache:
            cache[(start, physics_step)] = compare(start, physics_step)
        return cache[(start, physics_step)]

    return get


# ------------------------------------------------------------------------- the tests
def test_reference_integration_is_converged():
    """The SciPy reference at rtol = atol = 1e-10 is exact to far below the tolerances used."""
    env = cable_comanip_env.parallel_env("paper_regulation")
    model = PaperModel(env.config)
    q0 = quaternion_from_rpy(0.1, 0.7, 0.15)
    robots, _ = model.equilibrium(np.array([0.5, 0.2, 0.3]), rotation(q0), 1.5)
    y0 = np.concatenate([robots.ravel(), np.zeros(6), [0.5, 0.2, 0.3], np.zeros(3), q0, [0.3, -0.2, 0.1]])
    u = np.array([0.3, -0.2, 0.1, 0.5, 0.2, -0.4])
    loose, tight = (solve_ivp(model.derivative, (0.0, 1.0), y0, method="DOP853", rtol=tol, atol=tol, args=(u,))
                    for tol in (1e-10, 1e-13))
    # Measured difference 2.6e-10 over 1 s; the env comparisons are at the 1e-5..1e-3 level.
    np.testing.assert_allclose(loose.y[:, -1], tight.y[:, -1], rtol=0, atol=1e-8)


@pytest.mark.parametrize("start", list(STARTS))
def test_env_matches_independent_integrator(comparisons, start):
    """Load, beam axis and robots agree with the independent ODE at every control step for 10 s."""
    result = comparisons(start)
    assert result["position"].shape == (500,)
    # The comparison is not vacuous: the load really moves and turns, the cables stay taut.
    assert result["travel"] > 0.15 and result["turn"] > 0.2
    assert result["min_tension"] > 0.5
    # Measured maxima (2 ms Euler): load 1.5e-4 / 3.9e-4 m, beam axis 5.3e-5 / 4.3e-4 rad, robots
    # 2.2e-4 / 3.6e-4 m ("pose_offset" / "moving": the fast roll, J_xx = 0.112, errs most). The
    # 1e-3 bound holds with >= 2.5x margin; the gap is MuJoCo's first-order Euler step (see the
    # next test), not a model error: a wrong lever arm, sign or gain gives cm-level gaps.
    assert result["position"].max() < 1e-3
    assert result["attitude"].max() < 1e-3
    assert result["robots"].max() < 1e-3


@pytest.mark.parametrize("start", list(STARTS))
def test_gap_is_the_euler_step(comparisons, start):
    """A 4x smaller physics step shrinks the gap ~4x: it is Euler's O(h) error, nothing else."""
    coarse = comparisons(start, 0.002)
    fine = comparisons(start, 0.0005)
    ratios = {key: fine[key].max() / coarse[key].max() for key in ("position", "attitude", "robots")}
    print(f"{start}: gap ratio at 0.5 ms / 2 ms:", {k: round(float(v), 3) for k, v in ratios.items()})
    # Measured ratios 0.25 for all three, both starts (first order: 0.5/2). A model error would
    # not shrink with the step.
    for key, ratio in ratios.items():
        assert 0.15 < ratio < 0.35, key
    # Measured at 0.5 ms: 3.8e-5 / 9.8e-5 m ("pose_offset" / "moving").
    assert fine["position"].max() < 2.5e-4
