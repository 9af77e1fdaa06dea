"""The N-robot statics and stability criterion of :mod:`cable_comanip_env.core.team_statics`.

What is checked, and against what:

* the desired cable forces balance the load's weight and hold no torque about its centre of
  mass (to 1e-9, computed here with ``np.cross``, not with the grasp matrix), for random
  anchors, poses and internal forces, N = 2..6 and every shape;
* every internal force lambda of the null-space basis leaves the wrench unchanged (to 1e-9), and
  the basis has the documented dimension (3N - 6 plate, 3N - 5 beam, 3N - 3 point);
* the default internal forces (a tension along each edge of the anchor polygon) are in the
  null space, stretch every edge, are symmetric for a regular polygon and are t_L for N = 2;
* impossible geometry raises a clear error;
* the N = 2 beam is ``core.statics.equilibrium`` (Theorem 1) bit for bit;
* the geometric stiffness against the paper's Theorem 3 (t_L > 0 stable, t_L < 0 not), a
  finite difference of the torque of constant forces at the rotated anchors, hand-derived closed
  forms, and Wahba's problem (``core.statics.balancing_rotation``: the global minimum of the
  forces' potential);
* the stability criterion against the closed loop, eqs. (1)-(3) for N robots integrated here
  with SciPy: predicted-stable plates settle, predicted-unstable ones turn away, a point load in
  compression returns.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cable_comanip_env.core import frames, statics
from cable_comanip_env.core import team_statics as ts
from cable_comanip_env.core.params import GRAVITY, EnvConfig, LoadParams

E3 = np.array([0.0, 0.0, 1.0])
TOL = 1e-9
COUNTS = {"beam": range(2, 7), "plate": range(3, 7), "point": range(2, 7)}
CASES = [(shape, n) for shape in ts.SHAPES for n in COUNTS[shape]]


# ------------------------------------------------------------------------------ helpers
def random_anchors(rng, shape, count):
    """Anchors b_i (N, 3) [m] of a random load of the shape: a plate's anywhere in a 2 m box
    (the centre of mass not at their centroid), a beam's on a random axis through the centre of
    mass at distinct distances, a point's all zero."""
    if shape == "plate":
        return rng.uniform(-1.0, 1.0, (count, 3))
    if shape == "beam":
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        offsets = np.sort(rng.uniform(-1.0, 1.0, count)) + 0.1 * np.arange(count)
        return offsets[:, None] * axis
    return np.zeros((count, 3))


def random_rotation(rng):
    return frames.rotation_from_rpy(rng.uniform(-math.pi, math.pi, 3))


def wrench_by_hand(forces, anchors, rotation):
    """[sum f_i; sum (R b_i) x f_i], written out here (not via the grasp matrix)."""
    arms = np.asarray(anchors) @ np.asarray(rotation).T
    return np.concatenate([forces.sum(axis=0), np.cross(arms, forces).sum(axis=0)])


def weight_wrench(mass):
    return np.concatenate([mass * GRAVITY * E3, np.zeros(3)])


def rotated(rotation, theta):
    """exp(S(theta)) R: the load turned by the world-frame rotation vector theta [rad]."""
    return Rotation.from_rotvec(theta).as_matrix() @ rotation


def eq1_forces(robots, load_position, rotation, anchors, stiffness, rest):
    """Eq. (1) written out: f_i = k_i (|l_i| - l0_i)^+ l_i / |l_i|, l_i = p_Ri - (p_L + R b_i)."""
    cables = robots - (load_position + anchors @ rotation.T)
    lengths = np.linalg.norm(cables, axis=1)
    return (stiffness * np.maximum(lengths - rest, 0.0) / lengths)[:, None] * cables


# ------------------------------------------------------------------------------ dimensions and balance
@pytest.mark.parametrize("shape, count", CASES)
def test_null_space_dimension_and_orthonormal_basis(shape, count):
    rng = np.random.default_rng(count)
    for _ in range(5):
        anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
        basis = ts.internal_force_basis(anchors, rotation, shape)
        expected = {"plate": 3 * count - 6, "beam": 3 * count - 5, "point": 3 * count - 3}[shape]
        assert ts.internal_dimension(count, shape) == expected
        assert basis.shape == (3 * count, expected)
        np.testing.assert_allclose(basis.T @ basis, np.eye(expected), rtol=0, atol=1e-12)
        grasp = ts.grasp_matrix(anchors, rotation, shape)
        assert grasp.shape == ((3 if shape == "point" else 6), 3 * count)
        # The basis is all of the null space: G has exactly the shape's rank.
        assert np.linalg.matrix_rank(grasp) == 3 * count - expected


@pytest.mark.parametrize("shape, count", CASES)
def test_desired_forces_balance_weight_and_torque(shape, count):
    """f̄ = G⁺ w + N_G lambda holds the load at rest: sum f̄_i = m g e3, sum r_i x f̄_i = 0 (1e-9)."""
    rng = np.random.default_rng(100 + count)
    for _ in range(10):
        anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
        mass = rng.uniform(0.1, 5.0)
        by_tension = ts.desired_cable_forces(anchors, rotation, mass, shape, internal_force=rng.uniform(-5, 5))
        lam = rng.uniform(-10.0, 10.0, ts.internal_dimension(count, shape))
        by_lambda = ts.desired_cable_forces(anchors, rotation, mass, shape, internal_coordinates=lam)
        for forces in (by_tension, by_lambda):
            assert forces.shape == (count, 3)
            np.testing.assert_allclose(wrench_by_hand(forces, anchors, rotation), weight_wrench(mass),
                                       rtol=0, atol=TOL)
        # lambda round-trips through the basis.
        np.testing.assert_allclose(ts.internal_coordinates_of(by_lambda, anchors, rotation, shape), lam,
                                   rtol=0, atol=1e-9)


@pytest.mark.parametrize("shape, count", CASES)
def test_every_internal_force_leaves_the_wrench_unchanged(shape, count):
    """Each basis vector, and random combinations of them, exert no wrench (1e-9 on 10 N forces):
    adding any lambda to a balanced set of forces leaves the load at rest."""
    rng = np.random.default_rng(200 + count)
    anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
    basis = ts.internal_force_basis(anchors, rotation, shape)
    rows = 3 if shape == "point" else 6
    for column in (10.0 * basis).T:
        assert np.abs(wrench_by_hand(column.reshape(count, 3), anchors, rotation)[:rows]).max() < TOL
    base = ts.desired_cable_forces(anchors, rotation, 1.0, shape, internal_coordinates=np.zeros(basis.shape[1]))
    for _ in range(20):
        lam = rng.uniform(-10.0, 10.0, basis.shape[1])
        forces = ts.desired_cable_forces(anchors, rotation, 1.0, shape, internal_coordinates=lam)
        np.testing.assert_allclose(wrench_by_hand(forces, anchors, rotation), wrench_by_hand(base, anchors, rotation),
                                   rtol=0, atol=TOL)
        assert np.linalg.norm(forces - base) == pytest.approx(np.linalg.norm(lam), rel=1e-12)


def test_weight_forces_are_the_least_norm_solution():
    """G⁺ w computed as f0 + G⁺ (w - G f0) equals numpy's pinv(G) w and is orthogonal to the null space."""
    rng = np.random.default_rng(7)
    for shape, count in CASES:
        anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
        forces = ts.weight_forces(anchors, rotation, 2.0, shape)
        grasp = ts.grasp_matrix(anchors, rotation, shape)
        np.testing.assert_allclose(forces.ravel(), np.linalg.pinv(grasp) @ weight_wrench(2.0)[:grasp.shape[0]],
                                   rtol=0, atol=1e-12)
        basis = ts.internal_force_basis(anchors, rotation, shape)
        assert np.abs(basis.T @ forces.ravel()).max() < 1e-12


def test_symmetric_anchors_share_the_weight_equally():
    """Anchors symmetric about the centre of mass: each cable carries m g e3 / N, without rounding
    for the paper's +-d e1 (their sum is exactly zero), to 1e-15 for regular polygons (whose
    cosines cancel only to rounding)."""
    rotation = frames.rotation_from_rpy([0.3, -0.7, 2.0])
    exact = ts.weight_forces(EnvConfig().anchors_body, rotation, 0.9, "beam")
    np.testing.assert_array_equal(exact, np.tile(0.5 * 0.9 * GRAVITY * E3, (2, 1)))
    for count in (3, 4, 6):
        anchors = ts.regular_polygon_anchors(count, 0.7)
        forces = ts.weight_forces(anchors, np.eye(3), 1.3, "plate")
        np.testing.assert_allclose(forces, np.tile(1.3 * GRAVITY / count * E3, (count, 1)), rtol=0, atol=1e-15)


# ------------------------------------------------------------------------------ default internal forces
@pytest.mark.parametrize("shape, count", CASES)
def test_edge_tension_is_internal_and_stretches_the_polygon(shape, count):
    rng = np.random.default_rng(300 + count)
    anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
    tension = 2.5
    forces = ts.edge_tension_forces(anchors, rotation, tension, shape)
    assert np.abs(wrench_by_hand(forces, anchors, rotation)).max() < TOL
    basis = ts.internal_force_basis(anchors, rotation, shape)
    np.testing.assert_allclose(basis @ (basis.T @ forces.ravel()), forces.ravel(), rtol=0, atol=1e-12)
    # It stretches: the work of the forces on a uniform stretch x_i -> x_i + eps (x_i - c) of the
    # anchor polygon is eps sum_i f_i · x_i (sum_i f_i = 0), which is eps t times the perimeter.
    layout = ts.regular_polygon_anchors(count, 1.0) if shape == "point" else anchors @ rotation.T
    perimeter = sum(float(np.linalg.norm(layout[i] - layout[j])) for i, j in ts.polygon_edges(count))
    assert float(np.sum(forces * layout)) == pytest.approx(tension * perimeter, rel=1e-12)
    np.testing.assert_allclose(ts.edge_tension_forces(anchors, rotation, -tension, shape), -forces, rtol=0, atol=0)


def test_edge_tension_pulls_each_edge_with_t():
    """Written out for a random quadrilateral: f_i = t (u_i,i+1 + u_i,i-1), u_ij the unit vector from j to i."""
    rng = np.random.default_rng(11)
    anchors, rotation = rng.uniform(-1, 1, (4, 3)), random_rotation(rng)
    arms = anchors @ rotation.T

    def unit(i, j):
        return (arms[i] - arms[j]) / np.linalg.norm(arms[i] - arms[j])

    expected = np.array([1.7 * (unit(i, (i + 1) % 4) + unit(i, (i - 1) % 4)) for i in range(4)])
    np.testing.assert_allclose(ts.edge_tension_forces(anchors, rotation, 1.7, "plate"), expected, rtol=0, atol=1e-14)


@pytest.mark.parametrize("count", [3, 4, 5, 6])
def test_edge_tension_is_symmetric_for_a_regular_polygon(count):
    """On a regular polygon every anchor is pulled radially outwards by 2 t sin(pi / N); the point
    load's default spreads its cables the same way in the horizontal plane."""
    tension, radius, height = 1.2, 0.6, 0.05
    anchors = ts.regular_polygon_anchors(count, radius, height)
    rotation = frames.rotation_from_rpy([0.1, -0.2, 0.7])
    outward = (anchors - [0.0, 0.0, height]) / radius
    expected = 2 * tension * math.sin(math.pi / count) * outward @ rotation.T
    np.testing.assert_allclose(ts.edge_tension_forces(anchors, rotation, tension, "plate"), expected,
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(ts.edge_tension_forces(np.zeros((count, 3)), rotation, tension, "point"),
                               2 * tension * math.sin(math.pi / count) * outward, rtol=0, atol=1e-14)
    # Turning the plate by 2 pi / N about its normal permutes the anchors and their forces.
    forces = ts.desired_cable_forces(anchors, np.eye(3), 1.0, "plate", internal_force=tension)
    turn = frames.rotation_from_rpy([0.0, 0.0, 2 * math.pi / count])
    np.testing.assert_allclose(np.roll(forces, -1, axis=0), forces @ turn.T, rtol=0, atol=1e-12)


def test_edge_tension_for_two_robots_is_the_papers_internal_force():
    """N = 2: one edge, f̄_1 - f̄_2 = 2 t R̄ e1 and eq. (5) gives back t_L, for the beam and the point."""
    rotation = frames.rotation_from_rpy([0.3, math.pi / 8, math.pi / 7])
    anchors = EnvConfig().anchors_body
    cases = (("beam", anchors, rotation), ("point", np.zeros((2, 3)), np.eye(3)))  # a point spreads along +x
    for shape, anchor_rows, frame in cases:
        forces = ts.desired_cable_forces(anchor_rows, rotation, 0.9, shape, internal_force=1.5)
        np.testing.assert_allclose(forces[0] - forces[1], 3.0 * frame[:, 0], rtol=0, atol=1e-15)
        assert statics.internal_force(forces, frame) == pytest.approx(1.5, abs=1e-15)


# ------------------------------------------------------------------------------ bad geometry
@pytest.mark.parametrize("shape, anchors, match", [
    ("plate", [[0.5, 0, 0], [0.5, 0, 0], [0, 0.5, 0]], "anchors 0 and 1 coincide"),
    ("beam", [[0.5, 0, 0], [0.5, 0, 0]], "anchors 0 and 1 coincide"),
    ("beam", [[0, 0, 0], [0, 0, 0]], "coincide"),
    ("plate", [[1, 0, 0], [0, 0, 0], [-1, 0, 0]], "collinear"),
    ("plate", [[1, 1, 0], [2, 2, 0], [3, 3, 0], [4, 4, 0]], "collinear"),
    ("plate", [[1, 0, 0], [-1, 0, 0]], "at least 3"),
    ("beam", [[1, 0, 0], [-1, 0, 0], [0, 0.1, 0]], "axis"),
    ("beam", [[1, 0, 0.2], [-1, 0, 0.2]], "axis"),  # a line that misses the centre of mass
    ("point", [[0, 0, 0]], "at least 2 cables"),
    ("beam", [[1, 0, 0]], "at least 2 cables"),
    ("point", [[0, 0, 0], [0.1, 0, 0]], "must be zero"),
    ("plate", [[1, 0, 0], [0, 1, 0], [0, np.nan, 0]], "finite"),
    ("plate", [[1, 0, 0], [0, 1, 0], [0, np.inf, 0]], "finite"),
    ("plate", [1, 0, 0], "shape \\(N, 3\\)"),
    ("disc", [[1, 0, 0], [0, 1, 0], [-1, 0, 0]], "must be one of"),
])
def test_impossible_geometry_is_refused(shape, anchors, match):
    with pytest.raises(ts.TeamGeometryError, match=match):
        ts.desired_cable_forces(anchors, np.eye(3), 1.0, shape, internal_force=1.0)
    with pytest.raises(ValueError, match=match):  # a ValueError, for callers that catch those
        ts.internal_force_basis(anchors, np.eye(3), shape)


def test_bad_rotation_internal_arguments_and_parameters_are_refused():
    anchors = ts.regular_polygon_anchors(3, 0.5)
    for rotation in (np.diag([1.0, 1.0, -1.0]), 2 * np.eye(3), np.full((3, 3), np.nan), np.eye(2)):
        with pytest.raises(ts.TeamGeometryError, match="rotation"):
            ts.desired_cable_forces(anchors, rotation, 1.0, "plate", internal_force=1.0)
    with pytest.raises(ts.TeamGeometryError, match="exactly one"):
        ts.desired_cable_forces(anchors, None, 1.0, "plate")
    with pytest.raises(ts.TeamGeometryError, match="exactly one"):
        ts.desired_cable_forces(anchors, None, 1.0, "plate", internal_force=1.0, internal_coordinates=np.zeros(3))
    with pytest.raises(ts.TeamGeometryError, match="shape"):
        ts.desired_cable_forces(anchors, None, 1.0, "plate", internal_coordinates=np.zeros(4))
    with pytest.raises(ts.TeamGeometryError, match="finite"):
        ts.desired_cable_forces(anchors, None, 1.0, "plate", internal_coordinates=[0.0, np.nan, 0.0])
    with pytest.raises(ts.TeamGeometryError, match="finite"):
        ts.desired_cable_forces(anchors, None, 1.0, "plate", internal_force=np.inf)
    for mass, gravity, match in ((-1.0, GRAVITY, "load_mass"), (np.nan, GRAVITY, "load_mass"),
                                 (1.0, np.nan, "gravity"), (1.0, -9.81, "gravity")):
        with pytest.raises(ts.TeamGeometryError, match=match):
            ts.desired_cable_forces(anchors, None, mass, "plate", internal_force=1.0, gravity=gravity)
    with pytest.raises(ts.TeamGeometryError, match="must be zero"):  # the default spread checks too
        ts.edge_tension_forces(anchors, None, 1.0, "point")
    good = dict(load_position=np.zeros(3), rotation=None, anchors=anchors, load_mass=1.0, stiffness=[20.0] * 3,
                rest_length=[1.0] * 3, shape="plate", internal_force=1.0)
    for change, match in (({"load_mass": 0.0}, "load_mass"), ({"stiffness": [20.0, 0.0, 20.0]}, "stiffness"),
                          ({"rest_length": [1.0, -1.0, 1.0]}, "rest length"), ({"stiffness": [20.0] * 2}, "shape"),
                          ({"load_position": [0.0, np.nan, 0.0]}, "finite")):
        with pytest.raises(ts.TeamGeometryError, match=match):
            ts.team_equilibrium(**{**good, **change})


# ------------------------------------------------------------------------------ equilibrium
@pytest.mark.parametrize("shape, count", CASES)
def test_team_equilibrium_positions_give_back_the_forces(shape, count):
    """Eq. (1) at p̄_Ri gives back f̄_i, and the cables are taut along f̄_i (Theorem 1 generalised)."""
    rng = np.random.default_rng(400 + count)
    anchors = {"plate": ts.regular_polygon_anchors(count, 0.5, 0.05), "point": np.zeros((count, 3)),
               "beam": np.linspace(-0.6, 0.6, count)[:, None] * [1.0, 0.0, 0.0]}[shape]
    rotation = frames.rotation_from_rpy([0.1, 0.2, 0.3])
    stiffness, rest = rng.uniform(5.0, 50.0, count), rng.uniform(0.5, 2.0, count)
    position = rng.uniform(-1, 1, 3)
    eq = ts.team_equilibrium(position, rotation, anchors, 1.5, stiffness, rest, shape, internal_force=0.8)
    np.testing.assert_allclose(eq1_forces(eq.robot_positions, position, eq.load_rotation, anchors, stiffness, rest),
                               eq.cable_forces, rtol=0, atol=TOL)
    np.testing.assert_allclose(eq.cable_lengths, np.linalg.norm(eq.cable_forces, axis=1) / stiffness + rest,
                               rtol=0, atol=1e-12)
    assert np.all(eq.robot_positions[:, 2] > (position + anchors @ eq.load_rotation.T)[:, 2])  # above the anchors
    np.testing.assert_allclose(wrench_by_hand(eq.cable_forces, anchors, eq.load_rotation), weight_wrench(1.5),
                               rtol=0, atol=TOL)
    basis = ts.internal_force_basis(anchors, eq.load_rotation, shape)
    np.testing.assert_allclose(basis.T @ eq.cable_forces.ravel(), eq.internal_coordinates, rtol=0, atol=1e-12)
    if shape == "point":
        np.testing.assert_array_equal(eq.load_rotation, np.eye(3))


@pytest.mark.parametrize("scale, match", [(1.0, "is zero"), (1.5, "points downward")])
def test_slack_or_downward_cable_is_refused(scale, match):
    """A vertical beam (axis +e3, master on top) with t_L = -m g / 2 zeroes the master's force;
    beyond, the master's force points down (its robot would hang below the beam)."""
    rotation = frames.rotation_from_rpy([0.0, -math.pi / 2, 0.0])
    np.testing.assert_allclose(rotation[:, 0], E3, atol=1e-15)
    anchors, mass = EnvConfig().anchors_body, 0.9
    t_l = -scale * 0.5 * mass * GRAVITY
    with pytest.raises(ts.SlackCableError, match=f"cable 0 {match}"):
        ts.team_equilibrium(np.zeros(3), rotation, anchors, mass, [20.0] * 2, [1.0] * 2, "beam", internal_force=t_l)
    eq = ts.team_equilibrium(np.zeros(3), rotation, anchors, mass, [20.0] * 2, [1.0] * 2, "beam",
                             internal_force=0.99 * t_l if scale == 1.0 else -0.25 * mass * GRAVITY)
    assert eq.cable_forces[0, 2] > 0


# ------------------------------------------------------------------------------ N = 2: Theorem 1
POSES = [("paper", None), ("level", [0.0, 0.0, 0.0]), ("other", [0.3, -0.5, 2.0]), ("steep", [1.0, 1.2, -2.5]),
         ("reversed yaw", [-0.4, 0.3, 3.0])]


@pytest.mark.parametrize("name, rpy", POSES, ids=[p[0] for p in POSES])
@pytest.mark.parametrize("internal_force", [1.5, 0.0, -1.0, 2.5, 0.37])
def test_two_robot_beam_is_theorem_1_bit_for_bit(name, rpy, internal_force):
    """The N = 2 beam with the paper's anchors reproduces ``statics.equilibrium`` bit for bit:
    the same forces (m_L g e3 / 2 +- t_L R̄ e1: the weight split is exact for anchors symmetric
    about the centre of mass, the edge direction R̄ (b_1 - b_2)/|b_1 - b_2| is R̄ e1 exactly), and
    ``statics.equilibrium`` computes its robots' positions with ``team_statics.robot_positions``,
    so the golden trajectories are unchanged."""
    config = EnvConfig()
    rotation = frames.rotation_from_rpy(config.task.target_rpy if rpy is None else rpy)
    position = np.array([0.3, 0.3, 0.2]) if rpy is None else np.array([-1.0, 2.0, 3.0])
    expected = statics.equilibrium(config, position, rotation, internal_force)
    model = config.plant_model()
    team = ts.team_equilibrium(position, rotation, model.anchors_body, model.load_mass, model.stiffness,
                               model.rest_length, "beam", internal_force=internal_force)
    np.testing.assert_array_equal(team.cable_forces, expected.cable_forces)
    np.testing.assert_array_equal(team.robot_positions, expected.robot_positions)
    np.testing.assert_array_equal(team.cable_lengths, expected.cable_lengths)
    assert statics.internal_force(team.cable_forces, rotation) == pytest.approx(internal_force, abs=1e-14)
    # The one internal coordinate is t_L up to the basis vector's sign and normalisation: the
    # stacked [t a; -t a] has norm sqrt(2) |t|.
    assert abs(team.internal_coordinates[0]) == pytest.approx(math.sqrt(2) * abs(internal_force), abs=1e-12)
    # The same forces through lambda (the SVD basis): equal to 1e-12 (rounding of the basis).
    via_lambda = ts.desired_cable_forces(model.anchors_body, rotation, model.load_mass, "beam",
                                         internal_coordinates=team.internal_coordinates)
    np.testing.assert_allclose(via_lambda, expected.cable_forces, rtol=0, atol=1e-12)


def test_asymmetric_anchors_depart_from_the_printed_split():
    """For anchors off Assumption 1 (a CoM offset) ``statics.equilibrium`` keeps the printed split
    m g e3 / 2 +- t_L R̄ e1 (what the paper's controller computes), which leaves a torque on the
    load; the N-robot forces balance it. This is why only the positions are shared code."""
    anchors = {"master": (0.5, 0.0, 0.0), "slave": (-0.3, 0.0, 0.0)}
    config = EnvConfig(load=LoadParams(anchors=anchors))
    rotation = frames.rotation_from_rpy(config.task.target_rpy)
    printed = statics.equilibrium(config).cable_forces
    body = config.anchors_body
    balanced = ts.desired_cable_forces(body, rotation, config.load.mass, "beam", internal_force=1.5)
    assert np.linalg.norm(wrench_by_hand(printed, body, rotation)[3:]) > 0.1
    np.testing.assert_allclose(wrench_by_hand(balanced, body, rotation), weight_wrench(config.load.mass),
                               rtol=0, atol=TOL)
    assert statics.internal_force(balanced, rotation) == pytest.approx(1.5, abs=1e-12)


# ------------------------------------------------------------------------------ stability
@pytest.mark.parametrize("rpy", [None, [0.3, -0.5, 2.0], [0.0, 1.2, -2.5]])
@pytest.mark.parametrize("internal_force", [1.5, 0.4, 0.0, -1.0, -0.2])
def test_beam_stiffness_is_2_d_t_l_and_predicts_theorem_3(rpy, internal_force):
    """N = 2 beam: K = 2 d t_L (I - a aᵀ), a = R̄ e1 (1.299 N m/rad at t_L = 1.5 N, docs/model.md);
    stable iff t_L > 0 (Theorem 3); t_L = 0 is neutral (the test says not stable)."""
    config = EnvConfig()
    rotation = frames.rotation_from_rpy(config.task.target_rpy if rpy is None else rpy)
    anchors, d = config.anchors_body, config.load.anchor_offset
    forces = statics.equilibrium(config, None, rotation, internal_force).cable_forces
    axis = rotation[:, 0]
    expected = 2 * d * internal_force * (np.eye(3) - np.outer(axis, axis))
    np.testing.assert_allclose(ts.geometric_stiffness(anchors, rotation, forces), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ts.rotational_stiffness(anchors, rotation, forces, "beam"),
                               [2 * d * internal_force] * 2, rtol=0, atol=1e-12)
    basis = ts.constrained_rotations(anchors, rotation, "beam")
    np.testing.assert_allclose(basis.T @ axis, 0.0, atol=1e-15)
    assert ts.predicts_stable(anchors, rotation, forces, "beam") == (internal_force > 0)
    if rpy is None and internal_force == 1.5:
        assert ts.rotational_stiffness(anchors, rotation, forces, "beam")[0] == pytest.approx(1.299, abs=1e-12)


def _finite_difference_jacobian(anchors, rotation, forces, step=1e-5):
    """d tau / d theta by central differences of the torque of the constant forces at the anchors
    of the load turned by exp(S(theta)) R̄ (``net_torque`` is the plain sum of (R b_i) x f_i)."""
    columns = []
    for k in range(3):
        theta = np.zeros(3)
        theta[k] = step
        plus = ts.net_torque(anchors, rotated(rotation, theta), forces)
        minus = ts.net_torque(anchors, rotated(rotation, -theta), forces)
        columns.append((plus - minus) / (2 * step))
    return np.stack(columns, axis=1)


@pytest.mark.parametrize("shape, count", [("beam", 2), ("beam", 3), ("plate", 3), ("plate", 4), ("plate", 6)])
def test_stiffness_against_finite_differences_of_the_torque(shape, count):
    """At an equilibrium the torque of the constant forces about the centre of mass changes by
    -K theta (1e-6); away from one, by torque_jacobian (the unsymmetrised sum) theta."""
    rng = np.random.default_rng(500 + count)
    for _ in range(5):
        anchors, rotation = random_anchors(rng, shape, count), random_rotation(rng)
        forces = ts.desired_cable_forces(anchors, rotation, rng.uniform(0.5, 3), shape,
                                         internal_force=rng.uniform(-3, 3))
        numeric = _finite_difference_jacobian(anchors, rotation, forces)
        np.testing.assert_allclose(numeric, -ts.geometric_stiffness(anchors, rotation, forces), rtol=0, atol=1e-6)
        off = forces + rng.uniform(-2, 2, forces.shape)  # no longer balanced
        np.testing.assert_allclose(_finite_difference_jacobian(anchors, rotation, off),
                                   ts.torque_jacobian(anchors, rotation, off), rtol=0, atol=1e-6)
        assert np.abs(ts.torque_jacobian(anchors, rotation, off)
                      - ts.torque_jacobian(anchors, rotation, off).T).max() > 1e-3  # the check can fail


@pytest.mark.parametrize("count", [3, 4, 5])
@pytest.mark.parametrize("height", [0.05, -0.05])
def test_level_regular_plate_stiffness_closed_form(count, height):
    """Level regular plate, anchors at height h above the centre of mass, edge tension t:
    K = (m g h + s) (I - e3 e3ᵀ) + 2 s e3 e3ᵀ with s = N t rho sin(pi / N) (docs/model.md).
    Hung from above its centre of mass (h > 0) the plate is a pendulum; from below (h < 0) it
    needs t > m g |h| / (N rho sin(pi / N)) to stand: the threshold is checked on both sides."""
    mass, radius = 2.0, 0.5
    anchors = ts.regular_polygon_anchors(count, radius, height)
    flat = np.eye(3) - np.outer(E3, E3)
    for tension in (1.0, 0.3, -0.5):
        forces = ts.desired_cable_forces(anchors, np.eye(3), mass, "plate", internal_force=tension)
        spread = count * tension * radius * math.sin(math.pi / count)
        expected = (mass * GRAVITY * height + spread) * flat + 2 * spread * np.outer(E3, E3)
        np.testing.assert_allclose(ts.geometric_stiffness(anchors, np.eye(3), forces), expected, rtol=0, atol=1e-12)
        assert ts.predicts_stable(anchors, np.eye(3), forces, "plate") == (tension > 0 and
                                                                          mass * GRAVITY * height + spread > 0)
    threshold = -mass * GRAVITY * height / (count * radius * math.sin(math.pi / count))
    for factor, stable in ((0.99, height > 0), (1.01, True)):
        tension = factor * abs(threshold)
        forces = ts.desired_cable_forces(anchors, np.eye(3), mass, "plate", internal_force=tension)
        assert ts.predicts_stable(anchors, np.eye(3), forces, "plate") == stable


@pytest.mark.parametrize("count", [3, 4])
def test_plate_criterion_agrees_with_wahba(count):
    """An independent check: the constant forces' potential U(R) = -sum f̄_i · R b_i has exactly one
    local minimum on SO(3), Wahba's solution (``statics.balancing_rotation``). So K > 0 at R̄
    must hold exactly when R̄ is that minimum. Random plates and internal forces of both signs."""
    rng = np.random.default_rng(600 + count)
    verdicts = []
    for _ in range(40):
        anchors, rotation = rng.uniform(-1, 1, (count, 3)), random_rotation(rng)
        forces = ts.desired_cable_forces(anchors, rotation, 1.0, "plate", internal_force=rng.uniform(-4, 4))
        stable = ts.predicts_stable(anchors, rotation, forces, "plate")
        minimum = statics.balancing_rotation(anchors, forces, rotation)
        assert stable == bool(np.allclose(minimum, rotation, rtol=0, atol=1e-6))
        verdicts.append(stable)
    assert 5 < sum(verdicts) < 35  # both verdicts occur


@pytest.mark.parametrize("count", [2, 3, 4])
def test_beam_stiffness_is_isotropic_about_its_axis(count):
    """Any beam (anchors r_i = s_i a on a line through the centre of mass): K a = 0 (no stiffness
    about the axis, so the full 3x3 is never positive definite), and on the two rotations normal
    to the axis K = kappa I2 with kappa = sum_i f̄_i · r_i (docs/model.md): stable iff kappa > 0.
    With the centre of mass off the anchors' middle the weight enters kappa: a beam hung mostly
    from anchors below its centre of mass is unstable even in tension (both verdicts occur)."""
    rng = np.random.default_rng(700 + count)
    verdicts = set()
    for _ in range(30):
        anchors, rotation = random_anchors(rng, "beam", count), random_rotation(rng)
        axis = rotation @ ts.beam_axis(anchors)
        forces = ts.desired_cable_forces(anchors, rotation, 1.0, "beam", internal_force=rng.uniform(-2, 2))
        stiffness = ts.geometric_stiffness(anchors, rotation, forces)
        np.testing.assert_allclose(stiffness @ axis, 0.0, rtol=0, atol=1e-12)
        assert np.linalg.eigvalsh(stiffness)[0] < 1e-9 < np.abs(np.linalg.eigvalsh(stiffness)).max()
        kappa = float(np.sum(forces * (anchors @ rotation.T)))
        np.testing.assert_allclose(ts.rotational_stiffness(anchors, rotation, forces, "beam"), [kappa, kappa],
                                   rtol=0, atol=1e-12)
        assert ts.predicts_stable(anchors, rotation, forces, "beam") == (kappa > 0)
        verdicts.add(kappa > 0)
    assert verdicts == {True, False}


def test_point_load_is_trivially_stable():
    """A point load has no attitude: no constrained rotation, nothing to destabilise, even in compression."""
    anchors = np.zeros((4, 3))
    forces = ts.desired_cable_forces(anchors, None, 1.0, "point", internal_force=-0.5)
    assert ts.constrained_rotations(anchors, None, "point").shape == (3, 0)
    assert ts.rotational_stiffness(anchors, None, forces, "point").size == 0
    assert ts.predicts_stable(anchors, None, forces, "point")
    np.testing.assert_array_equal(ts.geometric_stiffness(anchors, None, forces), np.zeros((3, 3)))


def test_stability_needs_an_equilibrium_with_taut_cables():
    anchors = ts.regular_polygon_anchors(3, 0.5)
    forces = ts.desired_cable_forces(anchors, None, 1.0, "plate", internal_force=1.0)
    off = forces + [[0.0, 0.3, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    with pytest.raises(ts.TeamGeometryError, match="not an equilibrium"):
        ts.predicts_stable(anchors, None, off, "plate")
    # The N = 2 vertical beam with t_L = m g / 2: the master's force is zero (a slack cable).
    rotation = frames.rotation_from_rpy([0.0, -math.pi / 2, 0.0])
    beam = EnvConfig().anchors_body
    slack = ts.desired_cable_forces(beam, rotation, 0.9, "beam", internal_force=-0.45 * GRAVITY)
    with pytest.raises(ts.SlackCableError, match="cable 0 is zero"):
        ts.predicts_stable(beam, rotation, slack, "beam")
    with pytest.raises(ts.SlackCableError, match="is zero"):
        ts.predicts_stable(np.zeros((2, 3)), None, [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], "point")


# ------------------------------------------------------------------------------ the closed loop
def _quaternion_matrix(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def closed_loop(anchors, shape, tension, start_rotation, start_offset, duration, mass=1.5, inertia=(0.1, 0.1, 0.2)):
    """Eqs. (1)-(3) for N robots, integrated here with SciPy (DOP853), sharing no code with
    team_statics but the commands: the master (Table I: M = 3, B = 18, K = 15) and N - 1 slaves
    (M = 0.5, B = 1.3, K = 0) with pi_Ai = K_Ai p̄_Ri + f̄_i from ``team_equilibrium`` of the level
    load at [0, 0, 1] m; cables k = 20 N/m, l0 = 1 m; load damping B_L = 0.01 N m s/rad. Starts
    at rest: robots at p̄_Ri, the load turned by the rotation vector ``start_rotation`` [rad] and
    moved by ``start_offset`` [m]. Stops when the attitude error reaches 0.5 rad.

    Returns (times [s], attitude error |rotvec(R R̄ᵀ)| [rad], position error |p_L - p̄_L| [m])."""
    from scipy.integrate import solve_ivp

    n = len(anchors)
    stiffness, rest = np.full(n, 20.0), np.full(n, 1.0)
    target = np.array([0.0, 0.0, 1.0])
    eq = ts.team_equilibrium(target, np.eye(3), anchors, mass, stiffness, rest, shape, internal_force=tension)
    virtual_mass = np.array([3.0] + [0.5] * (n - 1))[:, None]
    damping = np.array([18.0] + [1.3] * (n - 1))[:, None]
    spring = np.array([15.0] + [0.0] * (n - 1))[:, None]
    inputs = spring * eq.robot_positions + eq.cable_forces
    inertia = np.asarray(inertia)

    def rhs(_, y):
        p, v = y[:3 * n].reshape(n, 3), y[3 * n:6 * n].reshape(n, 3)
        load, load_velocity, q, w = y[6 * n:6 * n + 3], y[6 * n + 3:6 * n + 6], y[6 * n + 6:6 * n + 10], y[6 * n + 10:]
        rotation = _quaternion_matrix(q)
        cables = p - (load + anchors @ rotation.T)
        lengths = np.linalg.norm(cables, axis=1)
        forces = (stiffness * np.maximum(lengths - rest, 0.0) / lengths)[:, None] * cables
        robot_acceleration = (-damping * v - spring * p - forces + inputs) / virtual_mass
        load_acceleration = forces.sum(axis=0) / mass - GRAVITY * E3
        torque = np.cross(anchors, forces @ rotation).sum(axis=0)
        angular_acceleration = (-np.cross(w, inertia * w) + torque - 0.01 * w) / inertia
        qw, qv = q[0], q[1:]
        dq = 0.5 * np.concatenate([[-qv @ w], qw * w + np.cross(qv, w)])
        return np.concatenate([v.ravel(), robot_acceleration.ravel(), load_velocity, load_acceleration, dq,
                               angular_acceleration])

    def turned_away(_, y):
        return Rotation.from_quat(y[6 * n + 6:6 * n + 10], scalar_first=True).magnitude() - 0.5

    turned_away.terminal = True
    start = np.concatenate([eq.robot_positions.ravel(), np.zeros(3 * n), target + start_offset, np.zeros(3),
                            Rotation.from_rotvec(start_rotation).as_quat(scalar_first=True), np.zeros(3)])
    solution = solve_ivp(rhs, (0.0, duration), start, method="DOP853", rtol=1e-8, atol=1e-10,
                         t_eval=np.arange(0.0, duration, 0.1), events=turned_away)
    times, states = solution.t, solution.y.T
    if solution.t_events[0].size:  # the last state is the one that turned 0.5 rad away
        times, states = np.append(times, solution.t_events[0][0]), np.vstack([states, solution.y_events[0]])
    angles = Rotation.from_quat(states[:, 6 * n + 6:6 * n + 10], scalar_first=True).magnitude()
    return times, angles, np.linalg.norm(states[:, 6 * n:6 * n + 3] - target, axis=1)


@pytest.mark.parametrize("height, tension", [(0.05, 2.0), (0.05, -1.0), (-0.05, 0.3), (-0.05, 1.5)])
def test_closed_loop_plate_follows_the_criterion(height, tension):
    """The criterion against the closed loop: a triangle plate (m 1.5 kg, rho 0.5 m) starts 0.03 rad
    off. Predicted stable (hung from above in tension; from below with t = 1.5 N above the
    threshold 0.57 N), it settles (measured: 0.03 -> at most 3.4e-3 and 2.4e-3 rad over the last
    5 s of 20 s); predicted unstable (compression: the yaw; from below with t = 0.3 N: the tilts),
    it turns away to 0.5 rad (measured after 2.4 s and 10.4 s)."""
    anchors = ts.regular_polygon_anchors(3, 0.5, height)
    forces = ts.desired_cable_forces(anchors, np.eye(3), 1.5, "plate", internal_force=tension)
    stable = ts.predicts_stable(anchors, np.eye(3), forces, "plate")
    assert stable == (tension > 0 and 1.5 * GRAVITY * height + 3 * tension * 0.5 * math.sin(math.pi / 3) > 0)
    start = np.array([0.02, -0.01, 0.02])
    times, angles, offsets = closed_loop(anchors, "plate", tension, start, np.zeros(3), 20.0)
    print(f"h={height} t={tension}: stable={stable}, error {angles[0]:.3g} -> max {angles.max():.3g}, "
          f"last 5 s {angles[times >= times[-1] - 5].max():.3g} rad, at {times[-1]:.3g} s")
    if stable:
        assert times[-1] > 19.0 and angles.max() <= 1.01 * np.linalg.norm(start)
        assert angles[times >= 15.0].max() < 0.2 * np.linalg.norm(start)
        assert offsets[-1] < 1e-3
    else:
        assert angles[-1] == pytest.approx(0.5, abs=1e-6) and times[-1] < 20.0


def test_closed_loop_point_load_in_compression_is_stable():
    """A point load on 3 cables with a negative (compressing) internal force, 5 cm off: it returns
    (no attitude, nothing to destabilise)."""
    times, angles, offsets = closed_loop(np.zeros((3, 3)), "point", -0.5, np.zeros(3), np.array([0.05, -0.03, 0.02]),
                                         20.0)
    print(f"point: offset {offsets[0]:.3g} -> {offsets[-1]:.3g} m")
    assert offsets[-1] < 1e-3 and np.all(angles < 1e-12)
