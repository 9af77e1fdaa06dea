"""N robots and general loads: the team and the load as scenario parameters.

The config (``num_robots``, ``load.shape``, per-agent sections as mappings or lists, a
``ConfigError`` naming the field for each impossible combination), the target's statics (the
forces hold the load's weight and torque to 1e-9), the kernels' measures of a plate and a point
load (against SciPy's rotations to 1e-12), PettingZoo's API, seed and render tests for teams of
2, 3, 4 and 6 with every shape, the baseline converging for stretching internal forces and not
reaching the pose for compressing ones on a plate, as the geometric-stiffness criterion of
``core.team_statics`` predicts (docs/model.md). The batched env against single envs for N = 3 and
4 is in ``tests/test_batched_env.py``; the two-robot golden trajectories in ``tests/test_golden.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from scipy.spatial.transform import Rotation

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core import statics
from cable_comanip_env.core import team_statics as ts
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import BEAM_INERTIA, ConfigError, EnvConfig
from cable_comanip_env.sim.readouts import readout_columns
from cable_comanip_env.task import kernels

from gl import needs_gl

#: The teams the API tests cover: every shape at the sizes it allows (a plate needs 3 robots).
TEAMS = [(2, "beam"), (3, "beam"), (2, "point"), (3, "point"), (4, "point"), (6, "point"),
         (3, "plate"), (4, "plate"), (6, "plate")]
#: Tolerance of the statics: forces balance the load's weight and torque to this [N, N m].
STATICS_TOLERANCE = 1e-9


def _env(num_robots, shape, **overrides):
    return cable_comanip_env.parallel_env(num_robots=num_robots, load={"shape": shape}, **overrides)


# ------------------------------------------------------------------------------ the config
@pytest.mark.parametrize("count, agents", [
    (2, ("master", "slave")),
    (3, ("master", "slave_1", "slave_2")),
    (6, ("master", "slave_1", "slave_2", "slave_3", "slave_4", "slave_5")),
])
def test_agents_are_master_then_slaves(count, agents):
    shape = "beam"
    env = _env(count, shape)
    assert tuple(env.possible_agents) == agents == env.config.agents
    assert EnvConfig().agents == ("master", "slave")


@pytest.mark.parametrize("overrides, field", [
    ({"num_robots": 1}, "num_robots"),
    ({"num_robots": 2.5}, "num_robots"),
    ({"num_robots": True}, "num_robots"),
    ({"num_robots": 17}, "num_robots"),
    ({"load": {"shape": "plate"}}, "plate needs at least 3"),
    ({"load": {"shape": "cube"}}, "load.shape"),
    ({"num_robots": 3, "load": {"anchors": {"master": [0.4, 0, 0], "slave_1": [0, 0.4, 0], "slave_2": [-0.4, 0, 0]}}},
     "beam's anchors must lie on its axis"),
    ({"num_robots": 3, "load": {"shape": "plate", "anchors": {"master": [0.4, 0, 0], "slave_1": [0.4, 0, 0],
                                                              "slave_2": [0, 0.4, 0]}}}, "coincide"),
    ({"num_robots": 3, "load": {"shape": "point", "anchors": {"master": [0.1, 0, 0], "slave_1": [0, 0, 0],
                                                              "slave_2": [0, 0, 0]}}}, "must be zero"),
    ({"num_robots": 3, "load": {"anchors": {"master": [0.4, 0, 0], "slave": [-0.4, 0, 0]}}}, "load.anchors"),
    ({"num_robots": 3, "cables": [{}, {}]}, "cables lists 2 entries"),
    ({"num_robots": 3, "cables": {"slave": {"stiffness": 50.0}}}, "unknown config key .cables.slave."),
    ({"num_robots": 3, "start_position": [0, 0, 0], "start_rpy": [0, 0, 0], "transport_duration": 5.0},
     "transport_duration"),
    ({"num_robots": 3, "load": {"shape": "plate"}, "randomization": {"anchors": 0.01}}, "randomization.anchors"),
])
def test_impossible_teams_are_config_errors_naming_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        load_config("paper_regulation", **overrides)


def test_per_agent_sections_are_mappings_or_lists_in_agent_order():
    by_name = load_config(num_robots=3, cables={"slave_2": {"stiffness": 80.0}})
    by_list = load_config(num_robots=3, cables=[{}, {}, {"stiffness": 80.0}])
    assert by_name == by_list
    assert [c.stiffness for c in by_list.cables][2] == 80.0
    assert by_list.gains[0].stiffness != by_list.gains[1].stiffness == by_list.gains[2].stiffness  # slaves: K = 0
    assert [r.mass for r in by_list.robots] == [1.02, 0.993, 0.993]


def test_yaml_and_set_give_the_same_team(tmp_path):
    path = tmp_path / "team.yaml"
    path.write_text("num_robots: 4\nload: {shape: plate, mass: 1.2}\ncables:\n  - {stiffness: 90.0}\n  - {}\n  - {}\n"
                    "  - {}\n", encoding="utf-8")
    from cable_comanip_env.tools.cli import parse_set

    from_yaml = load_config(path)
    from_set = load_config(**parse_set(["num_robots=4", "load.shape=plate", "load.mass=1.2",
                                        "cables.master.stiffness=90.0"]))
    assert from_yaml == from_set and from_yaml.agents[-1] == "slave_3"


def test_the_inertia_follows_the_shape_unless_given():
    assert load_config().load.inertia == BEAM_INERTIA
    plate = load_config(num_robots=4, load={"shape": "plate"}).load
    r, t, m = plate.anchor_offset, 2 * plate.radius, plate.mass
    side = m * (3 * r * r + t * t) / 12
    np.testing.assert_allclose(plate.inertia, [side, side, m * r * r / 2], rtol=1e-15)
    given = load_config(num_robots=4, load={"shape": "plate", "inertia": [0.1, 0.1, 0.2]}).load
    assert given.inertia == (0.1, 0.1, 0.2)
    back = load_config(load_config(num_robots=4, load={"shape": "plate"}), num_robots=2, load={"shape": "beam"})
    assert back == EnvConfig()  # the per-agent sections, anchors and inertia start afresh


def test_default_anchors_of_each_shape():
    np.testing.assert_array_equal(EnvConfig().anchors_body, [[0.433, 0, 0], [-0.433, 0, 0]])
    beam = load_config(num_robots=3).anchors_body
    np.testing.assert_allclose(beam, [[0.433, 0, 0], [0, 0, 0], [-0.433, 0, 0]], atol=1e-16)
    plate = load_config(num_robots=4, load={"shape": "plate"})
    np.testing.assert_allclose(np.linalg.norm(plate.anchors_body[:, :2], axis=1), 0.433, rtol=1e-15)
    np.testing.assert_allclose(plate.anchors_body[:, 2], plate.load.radius)  # the top face
    np.testing.assert_array_equal(load_config(num_robots=3, load={"shape": "point"}).anchors_body, np.zeros((3, 3)))


# ------------------------------------------------------------------------------ statics of the target
@pytest.mark.parametrize("count, shape", TEAMS)
@pytest.mark.parametrize("internal_force", [1.5, -0.5])
def test_the_targets_forces_hold_the_load_at_rest(count, shape, internal_force):
    """The pre-mission commands' forces balance the weight and the torque to 1e-9, the robots sit
    at Theorem 1's generalised positions, and the commands are K_Ai p̄_Ri + f̄_i."""
    config = load_config(num_robots=count, load={"shape": shape}, internal_force=internal_force)
    target = statics.equilibrium(config, model=config.controller_model())
    wrench = ts.cable_wrench(target.cable_forces, config.anchors_body, target.load_rotation, shape)
    weight = ts.load_wrench(config.load.mass)
    np.testing.assert_allclose(wrench, weight[:wrench.shape[0]], rtol=0, atol=STATICS_TOLERANCE)
    anchors = target.load_position + config.anchors_body @ target.load_rotation.T
    for i, gains in enumerate(config.gains):
        cable = target.robot_positions[i] - anchors[i]
        tension = config.cables[i].stiffness * (np.linalg.norm(cable) - config.cables[i].rest_length)
        np.testing.assert_allclose(tension * cable / np.linalg.norm(cable), target.cable_forces[i], atol=1e-9)
        np.testing.assert_allclose(target.forcing_inputs[i],
                                   np.asarray(gains.stiffness) @ target.robot_positions[i] + target.cable_forces[i])


def test_the_two_robot_beam_keeps_theorem_1_bit_for_bit():
    config = EnvConfig()
    target = statics.equilibrium(config)
    axis = target.load_rotation[:, 0]
    share = 0.5 * config.load.mass * 9.81 * np.array([0.0, 0.0, 1.0])
    np.testing.assert_array_equal(target.cable_forces, [share + 1.5 * axis, share - 1.5 * axis])


# ------------------------------------------------------------------------------ the kernels' measures
def _readouts_at(env, quaternion, forces=None):
    """The env's read-outs row after a reset, with the load's quaternion (and cable forces) replaced."""
    env.reset(seed=0)
    row = env.physics.readouts()[0].copy() if hasattr(env.physics, "readouts") else None
    assert row is not None
    columns = readout_columns(env.config.num_robots)
    row[columns["load_quaternion"]] = quaternion
    if forces is not None:
        row[columns["cable_forces"]] = np.ravel(forces)
    return row[None]


def test_a_plates_attitude_error_is_the_angle_of_its_rotation_from_the_target():
    env = _env(4, "plate")
    task = env.task
    rng = np.random.default_rng(3)
    target = Rotation.from_euler("ZYX", np.array(env.config.task.target_rpy)[::-1])
    for _ in range(20):
        attitude = Rotation.from_rotvec(rng.normal(size=3))
        quaternion = attitude.as_quat(scalar_first=True) * rng.uniform(0.5, 2.0)  # unnormalised is normalised
        metrics = kernels.load_metrics(_readouts_at(env, quaternion), 4, task.arrays.scalars, task.arrays.params)
        expected = (target.inv() * attitude).magnitude()
        assert abs(metrics[0, 1] - expected) < 1e-12 and metrics[0, 2] == metrics[0, 1]


def test_a_point_load_has_no_attitude_error():
    env = _env(3, "point")
    metrics = kernels.load_metrics(_readouts_at(env, Rotation.from_rotvec([1.0, 2.0, 0.5]).as_quat(scalar_first=True)),
                                   3, env.task.arrays.scalars, env.task.arrays.params)
    assert metrics[0, 1] == metrics[0, 2] == 0.0


@pytest.mark.parametrize("count, shape", TEAMS)
def test_the_internal_force_reported_at_the_target_is_t_l(count, shape):
    """The infos' internal force is the coordinate of the cable forces along the default edge
    tensions: t_L at the target's forces, eq. (5) for the paper's beam."""
    env = _env(count, shape, internal_force=1.25)
    target = env.task.target
    row = _readouts_at(env, [1.0, 0.0, 0.0, 0.0], target.cable_forces)
    metrics = kernels.load_metrics(row, count, env.task.arrays.scalars, env.task.arrays.params)
    assert abs(metrics[0, 3] - 1.25) < 1e-12


@pytest.mark.parametrize("count, shape, expected", [(3, "plate", "robot_hit_beam"), (4, "plate", "robot_hit_beam"),
                                                    (3, "beam", "robot_hit_beam"), (3, "point", None)])
def test_a_robot_on_the_loads_outline_is_a_collision(count, shape, expected):
    """A robot at the middle of the outline segment from anchor 0 to anchor 1 (a plate's edge; the
    beam's axis) violates its clearance; a point load has no outline."""
    env = _env(count, shape)
    row = _readouts_at(env, [1.0, 0.0, 0.0, 0.0])
    columns = readout_columns(count)
    anchors = row[0, columns["anchors"]].reshape(count, 3)
    positions = row[0, columns["robot_positions"]].reshape(count, 3)
    positions[0] = 0.5 * (anchors[0] + anchors[1])
    row[0, columns["robot_positions"]] = positions.ravel()
    a = env.task.arrays
    check = kernels.termination_checks(row, kernels.cable_tensions(row, count), a.scalars, a.params, a.clearances)
    assert (kernels.CHECK_ORDER[check[0] - 1] if check[0] else None) == expected


# ------------------------------------------------------------------------------ PettingZoo's tests
@pytest.mark.parametrize("count, shape", TEAMS)
def test_pettingzoo_parallel_api(count, shape):
    parallel_api_test(_env(count, shape, time_limit=2.0), num_cycles=120)


@pytest.mark.parametrize("count, shape", [(3, "beam"), (4, "plate"), (6, "point")])
def test_pettingzoo_aec_api_and_seed(count, shape):
    api_test(cable_comanip_env.env(num_robots=count, load={"shape": shape}, time_limit=2.0), num_cycles=120)
    parallel_seed_test(lambda: _env(count, shape, time_limit=2.0))


@pytest.mark.parametrize("count, shape", [(3, "plate"), (6, "point")])
def test_max_cycles_truncates_every_agent(count, shape):
    env = _env(count, shape, max_cycles=5)
    observations, _ = env.reset(seed=0)
    for step in range(5):
        _, _, terminations, truncations, _ = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(truncations.values()) and set(truncations) == set(env.possible_agents) and not env.agents


@needs_gl
@pytest.mark.parametrize("count, shape", [(3, "beam"), (4, "plate"), (6, "point")])
def test_every_robot_is_drawn(count, shape):
    env = _env(count, shape, render_mode="rgb_array", render_width=160, render_height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 5
    names = [env.model.body(i).name for i in range(env.model.nbody)]
    assert all(agent in names for agent in env.possible_agents)
    assert env.model.ntendon == count
    env.close()


# ------------------------------------------------------------------------------ the baseline and stability
def _final(env, seed):
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=seed)
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations))
    return infos["master"]


@pytest.mark.parametrize("count, shape", [(3, "plate"), (4, "plate"), (3, "point"), (4, "point"), (4, "beam")])
def test_stretching_internal_forces_converge_from_every_seeded_start(count, shape):
    """The master with its virtual stiffness and N - 1 slaves on their own force commands, each from
    its own observation, bring the load to the target; the criterion predicts it."""
    env = _env(count, shape, internal_force=1.5, time_limit=25.0)
    target = env.task.target
    assert ts.predicts_stable(env.config.anchors_body, target.load_rotation, target.cable_forces, shape)
    for seed in range(3):
        info = _final(env, seed)
        assert info["is_success"] and info["termination_reason"] is None, (seed, info["load_position_error"])


@pytest.mark.parametrize("count, shape, internal_force", [(3, "plate", -1.5), (4, "plate", -1.0), (4, "beam", -1.5)])
def test_compressing_internal_forces_do_not_reach_the_pose(count, shape, internal_force):
    """The analogue of t_L < 0 (Theorem 3): the criterion predicts instability, and the load turns
    over (towards the attitude a half turn away) instead of reaching the target."""
    env = _env(count, shape, internal_force=internal_force, time_limit=25.0)
    target = env.task.target
    assert not ts.predicts_stable(env.config.anchors_body, target.load_rotation, target.cable_forces, shape)
    for seed in range(3):
        info = _final(env, seed)
        assert not info["is_success"] and info["load_attitude_error"] > math.radians(150.0), seed


def test_a_point_load_converges_under_compression_too():
    """A point has no attitude to turn over: the criterion has nothing to test, and the load
    reaches its target position whatever the sign of the internal force (where the prediction and
    the beam's Theorem 3 part ways; docs/model.md)."""
    env = _env(3, "point", internal_force=-1.5, time_limit=25.0)
    target = env.task.target
    assert ts.predicts_stable(env.config.anchors_body, target.load_rotation, target.cable_forces, "point")
    assert all(_final(env, seed)["is_success"] for seed in range(2))


def test_observations_have_the_same_layout_for_every_team():
    """A policy's input size does not depend on N: the master's 18 numbers, every slave's 15;
    state() grows by 9 numbers per robot."""
    sizes = {}
    for count, shape in TEAMS:
        env = _env(count, shape)
        assert env.observation_space("master").shape == (18,)
        assert all(env.observation_space(a).shape == (15,) for a in env.possible_agents[1:])
        sizes[count] = env.state_space.shape[0]
    assert all(sizes[n] == sizes[2] + 9 * (n - 2) for n in sizes)


# ------------------------------------------------------------------------------ the storage function
FD_STEP = 1e-6  # s: a forward difference errs by O(h); measured below 2e-5 W at this step


@pytest.mark.parametrize("overrides", [
    {"num_robots": 3, "load": {"shape": "plate"}},
    {"num_robots": 4, "load": {"shape": "point"}},
    {"num_robots": 4, "load": {"shape": "beam"}},
    # the paper's two robots with 3-D anchors off the beam's axis (Fig. 9's kind of plant)
    {"load": {"anchors": {"master": [0.45, 0.05, 0.03], "slave": [-0.41, -0.02, 0.04]}}},
])
def test_storage_derivative_is_minus_the_dissipation(overrides):
    """dV/dt = -Σ v_Ri' B_Ai v_Ri - w_L' B_L w_L (docs/model.md) for the infos' V, with its alignment
    term U(R_L) - U(R̄_L) of the anchors' potential, at random moving states: N robots, every shape,
    and anchors that are not ±d e1 (where the beam's 2 d t_L (1 - R_L e1 · R̄_L e1) would be off)."""
    env = cable_comanip_env.parallel_env(internal_force=1.5, physics_step=FD_STEP, control_period=FD_STEP,
                                         **overrides)
    config, target, physics = env.config, env.task.target, env.physics
    rng = np.random.default_rng(5)
    agents = env.possible_agents
    errors, scale = [], []
    for _ in range(5):
        rpy = np.asarray(config.task.target_rpy) + rng.uniform(-0.3, 0.3, 3)
        position = target.load_position + rng.uniform(-0.1, 0.1, 3)
        start = statics.equilibrium(config, position, Rotation.from_euler("ZYX", rpy[::-1]).as_matrix())
        robots = start.robot_positions + rng.uniform(-0.03, 0.03, (len(agents), 3))
        velocities = rng.uniform(-0.2, 0.2, (len(agents), 3))
        _, infos = env.reset(options={"initial_state": {
            "load_position": position, "load_rpy": rpy,
            "robot_positions": dict(zip(agents, robots)), "robot_velocities": dict(zip(agents, velocities)),
            "load_velocity": rng.uniform(-0.2, 0.2, 3), "load_angular_velocity": rng.uniform(-0.3, 0.3, 3)}})
        v_r, w = physics.robot_velocities(), physics.load_angular_velocity()
        forces = physics.cable_forces()
        actions = {}
        for i, agent in enumerate(agents):
            g = config.gains[i]
            u = np.linalg.solve(np.asarray(g.inertia), -np.asarray(g.damping) @ v_r[i]
                                - np.asarray(g.stiffness) @ physics.robot_positions()[i] - forces[i]
                                + target.forcing_inputs[i])
            actions[agent] = (u / config.robots[i].max_acceleration).astype(np.float32)
        _, _, _, _, after = env.step(actions)
        loss = (sum(v @ np.asarray(g.damping) @ v for v, g in zip(v_r, config.gains))
                + config.load.angular_damping * w @ w)
        errors.append((after["master"]["storage"] - infos["master"]["storage"]) / FD_STEP + loss)
        scale.append(loss)
    np.testing.assert_allclose(errors, 0.0, atol=1e-4 * max(1.0, max(scale)))


# ------------------------------------------------------------------------------ learners on N robots
def test_a_slave_only_learner_flies_every_slave_beside_the_baseline_master():
    """Training a slave-only learner on a team of 3: one slot per slave (its own 15 numbers), the
    master on the baseline from its own observation; the env steps as a plain env given the same
    commands."""
    pytest.importorskip("stable_baselines3")
    from cable_comanip_env.learning.hyperparams import agent_slots
    from cable_comanip_env.learning.shared import SharedPolicyVecEnv

    def build():
        return _env(3, "plate")

    probe = build()
    baseline = AdmittancePolicy(probe)
    vec = SharedPolicyVecEnv([build, build], scripted={"master": baseline.agents["master"]})
    assert vec.num_envs == 2 * agent_slots("slave-only", 3) == 4 and vec.agents == ("slave_1", "slave_2")
    assert vec.observation_space.shape == (15,)
    vec.seed(7)
    slots = vec.reset()
    twin = build()
    observations, _ = twin.reset(seed=7)
    np.testing.assert_array_equal(slots[:2], [observations["slave_1"], observations["slave_2"]])
    rng = np.random.default_rng(0)
    for _ in range(5):
        actions = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
        vec.step_async(actions)
        slots, rewards, dones, infos = vec.step_wait()
        commands = {"master": baseline.agents["master"](observations["master"]),
                    "slave_1": actions[0], "slave_2": actions[1]}
        observations, twin_rewards, *_ = twin.step(commands)
        np.testing.assert_array_equal(slots[:2], [observations["slave_1"], observations["slave_2"]])
        assert rewards[0] == np.float32(twin_rewards["slave_1"])
    vec.close()
