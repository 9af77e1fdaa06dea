"""The plant's rest under commands computed from a wrong model: the closed form of
core.statics.plant_equilibrium_under against the simulated admittance baseline."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import GRAVITY
from cable_comanip_env.core.statics import balancing_rotation, equilibrium, plant_equilibrium_under

E3 = np.array([0.0, 0.0, 1.0])


def _settle(time_limit=120.0, seed=0, **overrides):
    """Run the admittance baseline until the time limit; the env at its final state."""
    env = cable_comanip_env.parallel_env(time_limit=time_limit, **overrides)
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=seed)
    while env.agents:
        observations, _, terminations, _, infos = env.step(policy.act(observations))
        assert not any(terminations.values()), infos["master"]["termination_reason"]
    return env


WRONG_MODELS = {
    "heavier load": {"controller": {"load": {"mass": 1.17}}},
    "lighter load": {"controller": {"load": {"mass": 0.8}}},
    "heavier load, longer master cable": {"controller": {"load": {"mass": 1.17},
                                                         "cables": {"master": {"rest_length": 1.1}}}},
    "wrong anchors": {"controller": {"load": {"anchors": {"master": [0.40, 0.0, 0.02], "slave": [-0.45, 0.01, 0.0]}}}},
    "stiffer cables, compression": {"internal_force": -1.0,
                                    "controller": {"cables": {"master": {"stiffness": 24.0},
                                                              "slave": {"stiffness": 18.0}}}},
    # Anchors 5 cm above the CoM: the roll is determined, the Gauss-Newton branch solves it.
    "anchors above the CoM, heavier belief": {"load": {"anchors": {"master": [0.433, 0.0, 0.05],
                                                                   "slave": [-0.433, 0.0, 0.05]}},
                                              "controller": {"load": {"mass": 1.0}}},
}


@pytest.mark.parametrize("name", list(WRONG_MODELS))
def test_the_simulated_baseline_comes_to_rest_at_the_closed_form(name):
    """120 s of the baseline from a random start end at the closed form: load and robots within
    1e-4 m, the beam axis within 0.01 deg (measured: 3.4e-6 m and 4e-4 deg at most)."""
    env = _settle(**WRONG_MODELS[name])
    rest = plant_equilibrium_under(env.config)
    physics = env.physics
    np.testing.assert_allclose(physics.load_position(), rest.load_position, atol=1e-4)
    np.testing.assert_allclose(physics.robot_positions(), rest.robot_positions, atol=1e-4)
    np.testing.assert_allclose(physics.cable_forces(), rest.cable_forces, atol=1e-3)
    rotation = Rotation.from_quat(physics.load_quaternion(), scalar_first=True).as_matrix()
    axis_error = math.degrees(math.acos(min(1.0, float(rotation[:, 0] @ rest.load_rotation[:, 0]))))
    assert axis_error < 0.01
    if "above" in name:  # the roll is determined too
        assert math.degrees(Rotation.from_matrix(rotation.T @ rest.load_rotation).magnitude()) < 0.01
    # A wrong model does move the rest away from the target (the test is not vacuous).
    assert np.linalg.norm(rest.load_position - np.asarray(env.config.task.target_position)) > 0.01


@pytest.mark.parametrize("internal_force", [1.5, 0.5, 3.0])
@pytest.mark.parametrize("anchors", [None, {"master": [0.5, 0.0, 0.0], "slave": [-0.5, 0.0, 0.0]}])
def test_with_the_plant_as_belief_the_rest_is_the_target(internal_force, anchors):
    overrides = {"internal_force": internal_force}
    if anchors is not None:
        overrides["load"] = {"anchors": anchors}
    config = load_config("paper_regulation", **overrides)
    target = equilibrium(config)
    rest = plant_equilibrium_under(config)
    for field in ("load_position", "load_rotation", "cable_forces", "robot_positions", "forcing_inputs",
                  "cable_lengths"):
        np.testing.assert_allclose(getattr(rest, field), getattr(target, field), atol=1e-12, err_msg=field)
    assert rest.internal_force == pytest.approx(internal_force, abs=1e-12)


def test_under_compression_the_rest_is_the_target_turned_round():
    """t_L < 0 with the plant as belief: the stable rest has the beam reversed (the simulated
    baseline goes there too, see the compression case above), the same cable forces."""
    config = load_config("paper_regulation", internal_force=-1.0)
    target, rest = equilibrium(config), plant_equilibrium_under(config)
    np.testing.assert_allclose(rest.load_rotation[:, 0], -target.load_rotation[:, 0], atol=1e-12)
    np.testing.assert_allclose(rest.cable_forces, target.cable_forces, atol=1e-12)
    np.testing.assert_allclose(rest.robot_positions[0], target.robot_positions[0], atol=1e-12)
    assert rest.internal_force == pytest.approx(1.0)  # tension along the reversed axis


def test_a_mass_error_lands_on_the_master_cable_and_tilts_the_beam():
    """f_2 = f̄'_2, f_1 = f̄'_1 + (m_L - m'_L) g e3, the beam axis along f_1 - f_2."""
    config = load_config("paper_regulation", controller={"load": {"mass": 1.17}})
    belief = equilibrium(config, model=config.controller_model())
    rest = plant_equilibrium_under(config)
    np.testing.assert_allclose(rest.cable_forces[1], belief.cable_forces[1], atol=1e-12)
    np.testing.assert_allclose(rest.cable_forces[0], belief.cable_forces[0] + (0.9 - 1.17) * GRAVITY * E3, atol=1e-12)
    difference = rest.cable_forces[0] - rest.cable_forces[1]
    np.testing.assert_allclose(rest.load_rotation[:, 0], difference / np.linalg.norm(difference), atol=1e-12)
    gain = np.asarray(config.gains[0].stiffness)
    np.testing.assert_allclose(gain @ rest.robot_positions[0] + rest.cable_forces[0], belief.forcing_inputs[0],
                               atol=1e-12)


def _errors(config):
    rest = plant_equilibrium_under(config)
    target = equilibrium(config)
    axes = float(np.linalg.norm(rest.load_rotation[:, 0] - target.load_rotation[:, 0]))
    return float(np.linalg.norm(rest.load_position - target.load_position)), axes


def test_the_steady_error_grows_with_the_mass_error():
    for masses in ([0.9, 0.95, 1.0, 1.1, 1.2, 1.4], [0.9, 0.85, 0.8, 0.7, 0.6]):
        errors = [_errors(load_config("paper_regulation", controller={"load": {"mass": m}})) for m in masses]
        assert errors[0] == pytest.approx((0.0, 0.0), abs=1e-12)
        for (p0, a0), (p1, a1) in zip(errors, errors[1:]):
            assert p1 > p0 and a1 > a0, (masses, errors)


def test_balancing_rotation_zeroes_the_torque_at_the_potential_minimum():
    """No torque, a proper rotation, and U = -sum f_i . (R Lb_i) lowest among nearby attitudes."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        anchors = rng.uniform(-0.5, 0.5, (2, 3))
        weight = 9.0 * E3
        f_slave = 0.5 * weight + rng.uniform(-1.5, 1.5, 3)
        forces = np.stack([weight - f_slave, f_slave])
        rotation = balancing_rotation(anchors, forces, Rotation.random(random_state=rng).as_matrix())
        torque = np.cross(rotation @ anchors[0], forces[0]) + np.cross(rotation @ anchors[1], forces[1])
        assert np.abs(torque).max() < 1e-10
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        potential = -float(np.sum(forces * (anchors @ rotation.T)))
        for turn in Rotation.random(20, random_state=rng).as_rotvec():
            moved = Rotation.from_rotvec(0.3 * turn / np.linalg.norm(turn)).as_matrix() @ rotation
            assert -float(np.sum(forces * (anchors @ moved.T))) > potential


def test_balancing_rotation_symmetric_anchors_picks_the_nearest_direction_and_keeps_the_roll():
    anchors = np.array([[0.433, 0.0, 0.0], [-0.433, 0.0, 0.0]])
    guess = Rotation.from_euler("ZYX", [0.4, 0.3, 0.2]).as_matrix()
    forces = np.stack([[1.0, 0.0, 5.0], [-1.0, 0.0, 4.0]])  # f_1 - f_2 = (2, 0, 1)
    rotation = balancing_rotation(anchors, forces, guess)
    axis = np.array([2.0, 0.0, 1.0]) / math.sqrt(5.0)
    np.testing.assert_allclose(rotation[:, 0], axis, atol=1e-12)
    # The stable direction whatever the guess (a guess turned round gets the same beam axis).
    flipped = balancing_rotation(anchors, forces, guess @ Rotation.from_euler("z", math.pi).as_matrix())
    np.testing.assert_allclose(flipped[:, 0], axis, atol=1e-12)
    # The smallest turn of the guess: the turn's axis is normal to both beam directions.
    turn = Rotation.from_matrix(rotation @ guess.T).as_rotvec()
    assert abs(float(turn @ guess[:, 0])) < 1e-12 and abs(float(turn @ axis)) < 1e-12


def test_undetermined_or_unsupported_rests_are_refused():
    with pytest.raises(ValueError, match="every attitude balances"):  # t_L = 0, exact mass: f_1 = f_2
        plant_equilibrium_under(load_config("paper_regulation", internal_force=0.0))
    with pytest.raises(ValueError, match="slave.stiffness must be zero"):
        plant_equilibrium_under(load_config("paper_regulation", gains={"slave": {"stiffness": 1.0}}))
    with pytest.raises(ValueError, match="cable force is zero"):  # the belief puts all the weight on the slave
        config = load_config("paper_regulation", internal_force=0.0, controller={"load": {"mass": 1.8}})
        plant_equilibrium_under(config)


def test_plant_equilibrium_under_given_commands():
    """``commanded=``: the rest under commands given outright. Theorem 1's commands from the
    controller's model give the default's rest bit for bit; commands of another model give that
    model's rest; commands together with a model or pose to compute them from are refused."""
    config = load_config("paper_regulation", controller={"load": {"mass": 1.17}})
    default = plant_equilibrium_under(config)
    given = plant_equilibrium_under(config, commanded=equilibrium(config, model=config.controller_model()))
    np.testing.assert_array_equal(given.load_position, default.load_position)
    np.testing.assert_array_equal(given.load_rotation, default.load_rotation)
    plant_commands = plant_equilibrium_under(config, commanded=equilibrium(config))
    np.testing.assert_allclose(plant_commands.load_position, plant_equilibrium_under(
        config, commands_model=config.plant_model()).load_position, atol=0.0)
    for wrong in ({"commands_model": config.plant_model()}, {"internal_force": 1.0}):
        with pytest.raises(ValueError, match="either commanded"):
            plant_equilibrium_under(config, commanded=equilibrium(config), **wrong)
