"""Statics of N robots carrying one load on elastic cables, in plain NumPy (no MuJoCo, no EnvConfig).

The generalisation of Theorem 1 (``core.statics``) to N cables and three load shapes
(docs/model.md, "N robots: statics and stability"):

* ``"beam"``: a rigid beam whose anchors lie on its axis, a line through its centre of mass
  (the paper's load for N = 2). Its rotation about that axis is not constrained by the cables.
* ``"plate"``: a rigid body with anchors that are not collinear (by default the vertices of a
  regular polygon in its top face, :func:`regular_polygon_anchors`); full 6-DoF attitude.
* ``"point"``: a point mass; every cable is attached at the point (all anchors zero) and the
  load has no attitude.

Conventions: world frame z up, gravity ``-g e3``; ``f_i`` is the force of cable i on the load,
towards robot i (robot i feels ``-f_i``); anchors ``b_i`` are in the load frame relative to the
centre of mass [m]; ``rotation`` is R̄, world from load frame; ``r_i = R̄ b_i`` are the lever arms
in the world frame [m]. Per-robot arrays have a leading axis of N robots in agent order (robot 0
the master). Cable forces stack into a 3N vector ``[f_0; f_1; ...]``, a wrench is
``[force; torque about the centre of mass]`` in the world frame [N, N m].

The functions take arrays (anchors (N, 3), stiffnesses and rest lengths (N,), the load mass and
shape), not the two-robot EnvConfig, so that an N-robot config can call them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple

import numpy as np

from cable_comanip_env.core.frames import E3
from cable_comanip_env.core.constants import GRAVITY

SHAPES: Tuple[str, ...] = ("beam", "plate", "point")

#: Rank tolerance: a singular value of the dimensionless grasp matrix diag(I3, I3 / L) G (L the
#: largest anchor distance from the centre of mass) below this times the largest one is zero.
RANK_TOLERANCE = 1e-9
#: Two anchors closer than this times L coincide; an anchor this far (times L) off a beam's axis
#: is off it.
GEOMETRY_TOLERANCE = 1e-9
#: A desired cable force at most this large is zero [N] (as in ``core.statics``).
FORCE_TOLERANCE = 1e-9
#: Relative tolerance of the stability test and of the torque balance it requires, against the
#: scale sum_i |f_i| |r_i| [N m].
STIFFNESS_TOLERANCE = 1e-9

_ROTATION_TOLERANCE = 1e-9
_EXPECTED_RANK = {"beam": 5, "plate": 6, "point": 3}


class TeamGeometryError(ValueError):
    """The anchors, rotation or shape describe no load the cables can hold as stated."""


class SlackCableError(ValueError):
    """A desired cable force is zero or points downward: no taut cable pulling up can exert it."""


# ------------------------------------------------------------------------------ validation
def _check_shape(shape: str) -> str:
    if shape not in SHAPES:
        raise TeamGeometryError(f"shape={shape!r} must be one of {list(SHAPES)}")
    return shape


def _finite_array(name: str, value, shape: Tuple[int, ...]) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise TeamGeometryError(f"{name} has shape {array.shape}; expected {shape}")
    if not np.all(np.isfinite(array)):
        raise TeamGeometryError(f"{name} must be finite, got {array.tolist()}")
    return array


def _rotation(rotation) -> np.ndarray:
    """R̄ as a 3x3 array (identity if None), checked: finite, orthonormal, det +1 (to 1e-9)."""
    if rotation is None:
        return np.eye(3)
    matrix = _finite_array("rotation", rotation, (3, 3))
    if not (np.allclose(matrix.T @ matrix, np.eye(3), rtol=0.0, atol=_ROTATION_TOLERANCE)
            and abs(float(np.linalg.det(matrix)) - 1.0) <= _ROTATION_TOLERANCE):
        raise TeamGeometryError("rotation must be a rotation matrix (orthonormal, det +1)")
    return matrix


def _anchors(anchors) -> np.ndarray:
    array = np.asarray(anchors, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise TeamGeometryError(f"anchors must have shape (N, 3), got {array.shape}")
    return _finite_array("anchors", array, array.shape)


def _check_scalar(name: str, value, requirement: str, test: Callable[[float], bool]) -> float:
    number = float(value)
    if not (math.isfinite(number) and test(number)):
        raise TeamGeometryError(f"{name}={value!r} must be finite and {requirement}")
    return number


def reach(anchors) -> float:
    """L = max_i |b_i| [m], the largest anchor distance from the centre of mass."""
    return float(np.linalg.norm(_anchors(anchors), axis=1).max(initial=0.0))


def check_geometry(anchors, shape: str) -> None:
    """The anchors fit the shape: enough cables, no coincident anchors, a beam's on its axis
    through the centre of mass, a point's all at the point (see :func:`internal_dimension`).

    Raises:
        TeamGeometryError: naming what is wrong."""
    anchors = _anchors(anchors)
    shape = _check_shape(shape)
    count = anchors.shape[0]
    if count < 2:
        raise TeamGeometryError(f"a {shape} load needs at least 2 cables, got {count}: one cable holds a load's "
                                "weight only straight below the robot and leaves no internal force")
    if shape == "point":
        if np.any(anchors != 0.0):
            raise TeamGeometryError("a point load's cables are all attached at the point: its anchors must be zero "
                                    "(a load with anchor offsets is a 'plate' or a 'beam')")
        return
    if shape == "plate" and count < 3:
        raise TeamGeometryError(f"a plate needs at least 3 non-collinear anchors, got {count} "
                                "(two anchors make a beam)")
    length = reach(anchors)
    for i in range(count):
        for j in range(i + 1, count):
            if float(np.linalg.norm(anchors[i] - anchors[j])) <= GEOMETRY_TOLERANCE * length:
                raise TeamGeometryError(f"anchors {i} and {j} coincide ({anchors[i].tolist()}): two cables at one "
                                        "point leave the load's rotation undetermined")
    if shape == "beam":
        axis = beam_axis(anchors)
        off_axis = np.linalg.norm(np.cross(anchors, axis), axis=1)
        if float(off_axis.max()) > GEOMETRY_TOLERANCE * length:
            raise TeamGeometryError("a beam's anchors must lie on its axis, a line through its centre of mass (the "
                                    f"load frame's origin); anchor {int(off_axis.argmax())} is "
                                    f"{float(off_axis.max()):.3g} m off it (use shape='plate')")


def beam_axis(anchors) -> np.ndarray:
    """The unit direction of a beam's axis in the load frame: towards its farthest anchor from the
    centre of mass (for the paper's anchors ``+-d e1``, e1)."""
    array = _anchors(anchors)
    norms = np.linalg.norm(array, axis=1)
    return array[int(norms.argmax())] / norms.max()


def beam_ends(anchors) -> Tuple[int, int]:
    """The indices (i, j), i < j, of the two anchors farthest apart: a beam's outermost anchors, the
    ends of the segment it spans (for two anchors (0, 1))."""
    array = _anchors(anchors)
    _, first, last = max((float(np.linalg.norm(array[i] - array[j])), i, j)
                         for i in range(len(array)) for j in range(i + 1, len(array)))
    return first, last


# ------------------------------------------------------------------------------ grasp matrix
def internal_dimension(count: int, shape: str) -> int:
    """The dimension of the internal forces (the null space of G) for N = ``count`` cables.

    ``3N - 6`` for a plate (G has rank 6: every wrench is reachable), ``3N - 5`` for a beam (the
    forces, all applied on one line through the centre of mass, exert no torque about it: G has
    rank 5, and the beam's rotation about its axis is neither constrained nor determined by the
    cables), ``3N - 3`` for a point (G is the sum of the forces: rank 3). For N = 2 the beam has
    one internal force, the paper's t_L.
    """
    return 3 * count - _EXPECTED_RANK[_check_shape(shape)]


def grasp_matrix(anchors, rotation=None, shape: str = "plate") -> np.ndarray:
    """The map G from the stacked cable forces [f_0; ...; f_N-1] [N] to the wrench they exert on the
    load: ``[sum_i f_i; sum_i r_i x f_i]`` [N; N m], world frame, torque about the centre of mass.

    G = [[I3, ..., I3], [S(r_0), ..., S(r_N-1)]], shape (6, 3N), with r_i = R̄ b_i; for a point
    load only the force rows, shape (3, 3N).

    Args:
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass; with
            ``rotation=None`` they are read as world-frame lever arms r_i.
        rotation: R̄ (3x3), world from load frame; None: the identity.
        shape: ``"beam"``, ``"plate"`` or ``"point"``.

    Raises:
        TeamGeometryError: a bad shape, non-finite inputs, a non-rotation; the geometry is checked
            by :func:`internal_force_basis`, not here.
    """
    shape = _check_shape(shape)
    arms = _anchors(anchors) @ _rotation(rotation).T
    count = arms.shape[0]
    forces = np.tile(np.eye(3), (1, count))
    if shape == "point":
        return forces
    torques = np.hstack([_skew(r) for r in arms])
    return np.vstack([forces, torques])


def _skew(v: np.ndarray) -> np.ndarray:
    """S(v) with S(v) x = v x x."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class _Decomposition:
    """The SVD of the dimensionless grasp matrix: its pseudo-inverse and null-space basis."""

    row_scale: np.ndarray   # D: G̃ = D G, D = diag(1, 1, 1, 1/L, 1/L, 1/L) (point: I3)
    pseudo_inverse: np.ndarray  # G̃⁺, shape (3N, rows)
    null_basis: np.ndarray  # N_G, shape (3N, 3N - rank), orthonormal columns


def _decompose(anchors: np.ndarray, rotation: np.ndarray, shape: str) -> _Decomposition:
    """Checks the geometry, then the SVD of G̃ = D G; its rank must be the shape's (6, 5 or 3).

    Scaling the torque rows by 1/L makes G̃ dimensionless, so one relative tolerance
    (:data:`RANK_TOLERANCE`) serves loads of any size; D is invertible, so G̃ f = D w has the same
    solutions and the same null space as G f = w.
    """
    check_geometry(anchors, shape)
    grasp = grasp_matrix(anchors, rotation, shape)
    rows = grasp.shape[0]
    scale = np.ones(rows) if shape == "point" else np.concatenate([np.ones(3), np.full(3, 1.0 / reach(anchors))])
    scaled = scale[:, None] * grasp
    left, sigma, right_t = np.linalg.svd(scaled)
    rank = int(np.sum(sigma > RANK_TOLERANCE * sigma[0]))
    expected = _EXPECTED_RANK[shape]
    if rank != expected:
        reason = {"plate": "its anchors are collinear: the rotation about their line is not constrained "
                           "(use shape='beam' if they lie on a line through the centre of mass)"}.get(shape, "")
        raise TeamGeometryError(f"the {shape}'s grasp matrix has rank {rank}, not {expected}: {reason}".rstrip(": "))
    inverse = (right_t[:rank].T / sigma[:rank]) @ left[:, :rank].T
    return _Decomposition(scale, inverse, right_t[rank:].T)


def internal_force_basis(anchors, rotation=None, shape: str = "plate") -> np.ndarray:
    """An orthonormal basis N_G of the internal forces, the null space of G (stacked cable forces
    that exert no wrench on the load), from the SVD of the dimensionless G (:data:`RANK_TOLERANCE`).

    Args:
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass.
        rotation: R̄ (3x3), world from load frame; None: the identity.
        shape: ``"beam"``, ``"plate"`` or ``"point"``.

    Returns:
        Shape (3N, :func:`internal_dimension`) [dimensionless]: column k, reshaped to (N, 3), is a
        set of world-frame cable forces per newton of internal coordinate lambda_k.

    Raises:
        TeamGeometryError: fewer than 2 cables (3 for a plate), coincident anchors, a plate's
            anchors collinear, a beam's anchors off one line through the centre of mass, a point's
            anchors not zero, non-finite inputs, a rotation that is not one.
    """
    shape = _check_shape(shape)
    return _decompose(_anchors(anchors), _rotation(rotation), shape).null_basis


# ------------------------------------------------------------------------------ forces
def load_wrench(load_mass: float, gravity: float = GRAVITY) -> np.ndarray:
    """w = [m_L g e3; 0], the wrench the cables must exert on the load to hold it at rest [N; N m]
    (the weight acts at the centre of mass: no torque about it)."""
    return np.concatenate([load_mass * gravity * E3, np.zeros(3)])


def polygon_edges(count: int) -> List[Tuple[int, int]]:
    """The edges of the anchor polygon in agent order: (0, 1), (1, 2), ..., (N-1, 0); for N = 2 the
    one segment (0, 1) (a two-vertex polygon has one edge, not two)."""
    if count < 2:
        raise TeamGeometryError(f"a polygon needs at least 2 vertices, got {count}")
    if count == 2:
        return [(0, 1)]
    return [(i, (i + 1) % count) for i in range(count)]


def regular_polygon_anchors(count: int, radius: float, height: float = 0.0) -> np.ndarray:
    """The vertices of a regular polygon of ``count`` vertices, circumradius ``radius`` [m], in the
    plane z = ``height`` [m] of the load frame, vertex i at azimuth 2 pi i / N (vertex 0 on +x).

    A plate's default anchors: its top face is at ``height`` = half its thickness above the centre
    of mass. Shape (N, 3) [m]. For N = 2, ``+-radius e1`` at z = height.
    """
    if count < 2:
        raise TeamGeometryError(f"a polygon needs at least 2 vertices, got {count}")
    angles = 2.0 * math.pi * np.arange(count) / count
    return np.stack([radius * np.cos(angles), radius * np.sin(angles), np.full(count, float(height))], axis=1)


def weight_forces(anchors, rotation, load_mass: float, shape: str, gravity: float = GRAVITY) -> np.ndarray:
    """G⁺ w: the cable forces of least norm that hold the load's weight, shape (N, 3) [N], world.

    Computed as f0 + G⁺ (w - G f0) with f0 = m_L g e3 / N on every cable. That is G⁺ w exactly
    (f0, equal forces on every anchor, lies in the row space of G, so G⁺ G f0 = f0), and the
    residual w - G f0 = [0; -(sum_i r_i) x m_L g e3 / N] is computed from the anchors' sum: when
    that sum is exactly zero in floating point (the paper's +-d e1) the residual is exactly zero
    and the result is exactly m_L g e3 / N, Theorem 1's ``m_L g e3 / 2`` for N = 2 without
    rounding (for a regular polygon, whose cosines sum to zero only to rounding, within 1e-15).

    Raises:
        TeamGeometryError: as :func:`internal_force_basis`.
    """
    shape = _check_shape(shape)
    body, matrix = _anchors(anchors), _rotation(rotation)
    return _weight_forces(body, matrix, load_mass, shape, gravity, _decompose(body, matrix, shape))


def _weight_forces(body: np.ndarray, matrix: np.ndarray, load_mass: float, shape: str, gravity: float,
                   decomposition: _Decomposition) -> np.ndarray:
    """:func:`weight_forces` of checked anchors and rotation, with their grasp matrix's decomposition."""
    _check_scalar("load_mass", load_mass, "> 0 [kg]", lambda x: x > 0)
    _check_scalar("gravity", gravity, ">= 0 [m/s^2]", lambda x: x >= 0)
    count = body.shape[0]
    share = (load_mass * gravity / count) * E3
    wrench = load_wrench(load_mass, gravity)
    residual = wrench[:3] - share * count
    if shape != "point":
        lever_sum = matrix @ body.sum(axis=0)
        residual = np.concatenate([residual, wrench[3:] - np.cross(lever_sum, share)])
    correction = decomposition.pseudo_inverse @ (decomposition.row_scale * residual)
    return share + correction.reshape(count, 3)


def edge_tension_forces(anchors, rotation, internal_force: float, shape: str) -> np.ndarray:
    """The default internal forces: a tension ``internal_force`` t [N] along each edge of the anchor
    polygon (:func:`polygon_edges`), shape (N, 3) [N], world frame.

    Edge (i, j) pulls anchor i away from anchor j with t u_ij and anchor j away from i with -t u_ij,
    u_ij = R̄ (b_i - b_j) / |b_i - b_j|. Each edge's pair of forces sums to zero and, lying on the
    edge's line, exerts no torque: the result is in the null space of G exactly, for any anchors.
    t > 0 stretches every edge (tension), t < 0 compresses. For N = 2 (one edge) f_0 - f_1 =
    2 t R̄ (b_0 - b_1)/|b_0 - b_1|: for the paper's beam 2 t_L R̄ e1, so t = t_L of eq. (5).

    A point load has no polygon (all its anchors are at the point); its cables are spread along
    the edges of the regular polygon of :func:`regular_polygon_anchors` in the world's horizontal
    plane (robot 0 along +x): ``f_i = 2 t sin(pi / N)`` times the outward horizontal unit vector of
    vertex i for N >= 3, ``+-t e1`` for N = 2. The rotation plays no part for a point.
    """
    shape = _check_shape(shape)
    body = _anchors(anchors)
    check_geometry(body, shape)
    return _edge_tensions(body, None if shape == "point" else _rotation(rotation), internal_force, shape)


def _edge_tensions(body: np.ndarray, matrix: Optional[np.ndarray], internal_force: float, shape: str) -> np.ndarray:
    """:func:`edge_tension_forces` of checked anchors (their geometry too) and rotation (None for a point)."""
    count = body.shape[0]
    if shape == "point" or matrix is None:
        body, matrix = regular_polygon_anchors(count, 1.0), np.eye(3)
    forces = np.zeros((count, 3))
    for i, j in polygon_edges(count):
        edge = body[i] - body[j]
        pull = internal_force * ((edge / np.linalg.norm(edge)) @ matrix.T)
        forces[i] += pull
        forces[j] -= pull
    return forces


def desired_cable_forces(anchors, rotation, load_mass: float, shape: str, internal_force: Optional[float] = None,
                         internal_coordinates=None, gravity: float = GRAVITY) -> np.ndarray:
    """f̄ = G⁺ w + N_G lambda: cable forces that hold the load at rest at the attitude R̄, (N, 3) [N], world.

    Give exactly one of:

    * ``internal_force`` t [N]: lambda = N_Gᵀ f_t with f_t the default internal forces,
      :func:`edge_tension_forces` (a tension t along each edge of the anchor polygon, exactly in
      the null space, so f̄ = G⁺ w + f_t). For two robots on the paper's beam this is Theorem 1:
      f̄_0,1 = m_L g e3 / 2 +- t_L R̄ e1, the same floating-point numbers as ``core.statics``.
    * ``internal_coordinates`` lambda, shape (:func:`internal_dimension`,) [N]: coordinates in
      the basis of :func:`internal_force_basis` (that SVD basis, at this rotation).

    Args:
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass.
        rotation: R̄ (3x3), world from load frame (None: the identity; ignored for a point).
        load_mass: m_L [kg].
        shape: ``"beam"``, ``"plate"`` or ``"point"``.
        gravity: g [m/s^2].

    Raises:
        TeamGeometryError: bad geometry (:func:`internal_force_basis`), both or neither internal
            argument, lambda of the wrong size or not finite.
    """
    shape = _check_shape(shape)
    body, matrix = _anchors(anchors), _rotation(rotation)
    return _desired_forces(body, matrix, load_mass, shape, internal_force, internal_coordinates, gravity,
                           _decompose(body, matrix, shape))


def _desired_forces(body: np.ndarray, matrix: np.ndarray, load_mass: float, shape: str,
                    internal_force: Optional[float], internal_coordinates, gravity: float,
                    decomposition: _Decomposition) -> np.ndarray:
    """:func:`desired_cable_forces` of checked anchors (their geometry too: `decomposition` is
    theirs) and rotation: one SVD serves the particular forces and the internal ones."""
    if (internal_force is None) == (internal_coordinates is None):
        raise TeamGeometryError("give exactly one of internal_force (the default edge tension, N) and "
                                "internal_coordinates (lambda in the null-space basis)")
    particular = _weight_forces(body, matrix, load_mass, shape, gravity, decomposition)
    count = particular.shape[0]
    if internal_force is not None:
        tension = _check_scalar("internal_force", internal_force, "[N]", lambda x: True)
        return particular + _edge_tensions(body, matrix, tension, shape)
    basis = decomposition.null_basis
    coordinates = _finite_array("internal_coordinates", internal_coordinates, (basis.shape[1],))
    return particular + (basis @ coordinates).reshape(count, 3)


def internal_coordinates_of(forces, anchors, rotation, shape: str) -> np.ndarray:
    """lambda = N_Gᵀ f: the internal part of cable forces (N, 3) [N] in the basis of
    :func:`internal_force_basis`, shape (:func:`internal_dimension`,) [N]."""
    basis = internal_force_basis(anchors, rotation, shape)
    return basis.T @ _finite_array("forces", forces, (basis.shape[0] // 3, 3)).ravel()


def cable_wrench(forces, anchors, rotation, shape: str) -> np.ndarray:
    """G f: the wrench [N; N m] (point: [N]) the cable forces (N, 3) [N] exert on the load, world
    frame, torque about the centre of mass."""
    grasp = grasp_matrix(anchors, rotation, shape)
    return grasp @ _finite_array("forces", forces, (grasp.shape[1] // 3, 3)).ravel()


# ------------------------------------------------------------------------------ equilibrium
def robot_positions(load_position, rotation, anchors, forces, stiffness, rest_length) -> Tuple[np.ndarray, np.ndarray]:
    """Theorem 1's robot positions for given desired cable forces (eq. (1) inverted), for N cables.

    p̄_Ri = p̄_L + R̄ b_i + (l0_i + |f̄_i| / k_i) f̄_i / |f̄_i|: robot i sits where the cable, pulling
    the anchor towards it with f̄_i, has length |l̄_i| = |f̄_i| / k_i + l0_i. ``core.statics``
    computes its robots' positions with this function.

    Args:
        load_position: p̄_L, shape (3,) [m], world.
        rotation: R̄ (3x3), world from load frame.
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass.
        forces: f̄_i, shape (N, 3) [N], world, none zero (the caller checks).
        stiffness, rest_length: k_i [N/m] and l0_i [m], shape (N,).

    Returns:
        (p̄_Ri, shape (N, 3) [m], world; |l̄_i|, shape (N,) [m]).
    """
    forces = np.asarray(forces, dtype=float)
    norms = np.linalg.norm(forces, axis=1)
    lengths = norms / np.asarray(stiffness, dtype=float) + np.asarray(rest_length, dtype=float)
    anchor_points = np.asarray(load_position, dtype=float) + np.asarray(anchors, dtype=float) @ np.asarray(rotation).T
    return anchor_points + (lengths / norms)[:, None] * forces, lengths


@dataclass(frozen=True)
class TeamEquilibrium:
    """The equilibrium of N robots holding the load at rest at a desired pose.

    Attributes:
        load_position: p̄_L [m], world.
        load_rotation: R̄ (identity for a point load), world from load frame.
        shape: ``"beam"``, ``"plate"`` or ``"point"``.
        cable_forces: f̄_i, shape (N, 3) [N], world; force of cable i on the load.
        internal_coordinates: lambda = N_Gᵀ f̄, shape (internal dimension,) [N].
        robot_positions: p̄_Ri, shape (N, 3) [m], world.
        cable_lengths: |l̄_i| = |f̄_i| / k_i + l0_i, shape (N,) [m].
    """

    load_position: np.ndarray
    load_rotation: np.ndarray
    shape: str
    cable_forces: np.ndarray
    internal_coordinates: np.ndarray
    robot_positions: np.ndarray
    cable_lengths: np.ndarray


def check_taut(forces, allow_downward: bool = False) -> None:
    """Every desired cable force can be exerted by a taut cable to a robot above its anchor (or,
    with `allow_downward`, to a robot anywhere: a start state may have a robot below its anchor).

    Raises:
        SlackCableError: some |f̄_i| <= :data:`FORCE_TOLERANCE` (a slack cable: its direction and the
            robot's position are undetermined), or some f̄_i points downward, e3 · f̄_i < -1e-9 |f̄_i|
            (the robot would hang below its anchor; the cables only pull, towards robots that fly
            above the load).
    """
    forces = np.asarray(forces, dtype=float)
    norms = np.linalg.norm(forces, axis=1)
    for i, (force, norm) in enumerate(zip(forces, norms)):
        if not norm > FORCE_TOLERANCE:
            raise SlackCableError(f"the desired force of cable {i} is zero ({force.tolist()} N): a slack cable "
                                  "cannot hold the load; choose another internal force")
        if not allow_downward and float(force[2]) < -FORCE_TOLERANCE * norm:
            raise SlackCableError(f"the desired force of cable {i} points downward ({force.tolist()} N): robot {i} "
                                  "would hang below its anchor; choose another internal force")


def team_equilibrium(load_position, rotation, anchors, load_mass: float, stiffness, rest_length, shape: str,
                     internal_force: Optional[float] = None, internal_coordinates=None,
                     gravity: float = GRAVITY, allow_downward: bool = False) -> TeamEquilibrium:
    """Theorem 1 generalised to N robots: the desired cable forces f̄ (:func:`desired_cable_forces`)
    and the robots' positions p̄_Ri (:func:`robot_positions`) that hold the load at rest at
    (p̄_L, R̄).

    Args:
        load_position: p̄_L, shape (3,) [m], world.
        rotation: R̄ (3x3), world from load frame (ignored and reported as the identity for a point).
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass.
        load_mass: m_L [kg], > 0.
        stiffness, rest_length: k_i [N/m] (> 0) and l0_i [m] (>= 0), shape (N,).
        shape: ``"beam"``, ``"plate"`` or ``"point"``.
        internal_force, internal_coordinates: exactly one, as in :func:`desired_cable_forces`.
        gravity: g [m/s^2].

    Raises:
        TeamGeometryError: bad geometry or parameters.
        SlackCableError: a desired cable force is zero or points downward (:func:`check_taut`).
    """
    shape = _check_shape(shape)
    body = _anchors(anchors)
    count = body.shape[0]
    matrix = np.eye(3) if shape == "point" else _rotation(rotation)
    position = _finite_array("load_position", load_position, (3,))
    springs = _finite_array("stiffness", stiffness, (count,))
    rest = _finite_array("rest_length", rest_length, (count,))
    if not np.all(springs > 0) or not np.all(rest >= 0):
        raise TeamGeometryError("cable stiffnesses must be > 0 [N/m] and rest lengths >= 0 [m]")
    decomposition = _decompose(body, matrix, shape)  # one SVD for the forces and lambda
    forces = _desired_forces(body, matrix, load_mass, shape, internal_force, internal_coordinates, gravity,
                             decomposition)
    check_taut(forces, allow_downward)
    robots, lengths = robot_positions(position, matrix, body, forces, springs, rest)
    lam = decomposition.null_basis.T @ forces.ravel()
    return TeamEquilibrium(position, matrix, shape, forces, lam, robots, lengths)


# ------------------------------------------------------------------------------ stability
def lever_arms(anchors, rotation) -> np.ndarray:
    """r_i = R̄ b_i, shape (N, 3) [m], world frame, from the centre of mass to anchor i."""
    return _anchors(anchors) @ _rotation(rotation).T


def net_torque(anchors, rotation, forces) -> np.ndarray:
    """sum_i (R b_i) x f_i [N m], world frame, about the centre of mass: the torque of the forces
    f_i (N, 3) [N], fixed in the world, applied at the anchors b_i of the load at attitude R."""
    arms = lever_arms(anchors, rotation)
    return np.cross(arms, _finite_array("forces", forces, arms.shape)).sum(axis=0)


def torque_jacobian(anchors, rotation, forces) -> np.ndarray:
    """d tau / d theta = sum_i S(f_i) S(r_i) [N m/rad], 3x3: how the torque of constant world-frame
    forces f_i about the centre of mass changes when the load turns by a small world-frame
    rotation vector theta (R = exp(S(theta)) R̄): d(r_i) = theta x r_i, so
    d tau = sum_i (theta x r_i) x f_i = sum_i S(f_i) S(r_i) theta. Symmetric when the torques balance."""
    arms = lever_arms(anchors, rotation)
    forces = _finite_array("forces", forces, arms.shape)
    return sum((_skew(f) @ _skew(r) for f, r in zip(forces, arms)), np.zeros((3, 3)))


def geometric_stiffness(anchors, rotation, forces) -> np.ndarray:
    """K = -sym(sum_i S(f_i) S(r_i)) = sum_i ((f_i · r_i) I - sym(f_i r_iᵀ)) [N m/rad], 3x3, world frame.

    The Hessian at R̄ of U(R) = -sum_i f_i · (R b_i), the potential of constant world-frame
    cable forces f_i at the anchors (docs/model.md), in the world-frame small rotation theta of
    R = exp(S(theta)) R̄: U = U(R̄) - tau · theta + ½ thetaᵀ K theta + O(theta^3). At an equilibrium
    (sum_i r_i x f_i = 0) the torque is -K theta to first order: K is the load's rotational
    stiffness under the constant forces. For the paper's beam K = 2 d t_L (I - a aᵀ), a = R̄ e1.

    Args:
        anchors: b_i, shape (N, 3) [m], load frame relative to the centre of mass.
        rotation: R̄ (3x3), world from load frame.
        forces: f_i, shape (N, 3) [N], world frame, on the load.
    """
    jacobian = torque_jacobian(anchors, rotation, forces)
    return -0.5 * (jacobian + jacobian.T)


def constrained_rotations(anchors, rotation, shape: str) -> np.ndarray:
    """An orthonormal basis (columns, world frame) of the rotations the cable forces constrain:
    all three for a plate (3x3 identity), the two normal to a beam's axis R̄ a (3x2), none for a
    point (3x0: it has no attitude)."""
    shape = _check_shape(shape)
    if shape == "plate":
        return np.eye(3)
    if shape == "point":
        return np.zeros((3, 0))
    body = _anchors(anchors)
    check_geometry(body, shape)
    axis = _rotation(rotation) @ beam_axis(body)
    return np.linalg.svd(axis[None, :])[2][1:].T


def _moment_scale(anchors, rotation, forces) -> float:
    """sum_i |f_i| |r_i| [N m], the scale of the torques and stiffnesses of the forces f_i."""
    arms = lever_arms(anchors, rotation)
    forces = _finite_array("forces", forces, arms.shape)
    return float(np.sum(np.linalg.norm(forces, axis=1) * np.linalg.norm(arms, axis=1)))


def rotational_stiffness(anchors, rotation, forces, shape: str) -> np.ndarray:
    """The eigenvalues [N m/rad], ascending, of the geometric stiffness K on the constrained
    rotations B (:func:`constrained_rotations`): eig(Bᵀ K B); empty for a point load.

    Raises:
        TeamGeometryError: bad geometry, or the forces do not balance the load's torque at R̄
            (|sum_i r_i x f_i| > :data:`STIFFNESS_TOLERANCE` sum_i |f_i| |r_i|): R̄ is then no
            equilibrium and K is not the stiffness about one.
        SlackCableError: a force is zero (at most :data:`FORCE_TOLERANCE`): the criterion
            assumes taut cables (a slack one leaves its robot free to drift).
    """
    basis = constrained_rotations(anchors, rotation, shape)
    norms = np.linalg.norm(_finite_array("forces", forces, (len(_anchors(anchors)), 3)), axis=1)
    if not np.all(norms > FORCE_TOLERANCE):
        raise SlackCableError(f"the force of cable {int(norms.argmin())} is zero: the stability criterion assumes "
                              "taut cables")
    if basis.shape[1] == 0:
        return np.zeros(0)
    scale = _moment_scale(anchors, rotation, forces)
    torque = net_torque(anchors, rotation, forces)
    if float(np.linalg.norm(torque)) > STIFFNESS_TOLERANCE * scale:
        raise TeamGeometryError(f"the cable forces exert a torque {torque.tolist()} N m about the centre of mass: "
                                "the attitude is not an equilibrium")
    return np.linalg.eigvalsh(basis.T @ geometric_stiffness(anchors, rotation, forces) @ basis)


def predicts_stable(anchors, rotation, forces, shape: str) -> bool:
    """The N-robot stability criterion (docs/model.md): the desired pose is locally stable when the
    geometric stiffness K of the desired cable forces is positive definite on the rotations they
    constrain (every eigenvalue of :func:`rotational_stiffness` above :data:`STIFFNESS_TOLERANCE`
    times sum_i |f_i| |r_i|).

    True for a point load (no rotation to destabilise: trivially stable). False when an eigenvalue
    is negative (unstable) or zero to the tolerance (undecided by this test; the paper's beam with
    t_L = 0, whose attitudes are all equilibria). For the paper's beam: True iff t_L > 0 (Theorem 3).
    """
    values = rotational_stiffness(anchors, rotation, forces, shape)
    if values.size == 0:
        return True
    return bool(values.min() > STIFFNESS_TOLERANCE * _moment_scale(anchors, rotation, forces))
