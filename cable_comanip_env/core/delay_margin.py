"""The linearised closed loop about the target equilibrium, and its lag and delay margins (NumPy only).

The plant of the paper's regulation, linearised about Theorem 1's equilibrium of the task's target
(:func:`cable_comanip_env.core.statics.equilibrium`), closed by the admittance law of eq. (3),
sampled as the env samples it:

* **State** x (dimension 6 N + 12): the robots' positions p_Ri and velocities v_Ri (world
  frame), the load's position p_L and velocity v_L (world frame), its attitude error theta (a
  rotation vector in the load frame, R_L = R̄_L exp([theta]x)) and angular velocity w_L (load
  frame). Units m, m/s, rad, rad/s.
* **Dynamics**: the ideal robots d²p_Ri/dt² = a_Ri (eq. (2), a_Ri the applied acceleration);
  the unilateral springs of eq. (1) between the robots and the anchors p_L + R_L Lb_i (taut at
  the equilibrium, so smooth there: stiffness k_i along the cable and t_i / |l_i| across it);
  the load m_L dv_L/dt = sum_i f_i - m_L g e3 and J_L dw_L/dt = sum_i Lb_i x R_L^T f_i - B_L w_L
  - w_L x J_L w_L. The Jacobians are central finite differences of this vector field
  (:data:`FD_STEP`), so the cables' geometric stiffness and the load's rotation come out of the
  same eq. (1) the statics use, with no hand-derived terms.
* **Control**, as the env runs it: every control period T (``task.control_period``) each
  robot's command is eq. (3), c_Ri = M_Ai^-1 (-B_Ai v_Ri - K_Ai p_Ri - f_i + pi_Ai), from an
  observation ``d`` periods old (``observation_delay``), passed through the discrete first-order
  lag of ``actuation_lag`` tau (applied_k = applied_(k-1) + (1 - exp(-T / tau)) (c_k -
  applied_(k-1)), :mod:`cable_comanip_env.task.disturbances`) and held over the period
  (zero-order hold). The sampled plant is exact (the matrix exponential of the linear plant).

The closed loop is stable when the spectral radius of its one-period transition matrix is
below 1; a discrete eigenvalue z gives the continuous-time equivalent s = ln(z) / T, i.e. a
natural frequency |s| [rad/s] and damping ratio -Re(s) / |s|. :func:`critical_lag` finds the
lag at which the least-damped mode crosses |z| = 1 (bisection), :func:`critical_delay` the first
whole number of periods of observation delay that is unstable.

Not modelled: the quadrotor's inner loop and its motors (the rotor-level quadrotor's
``motor_time_constant_*``); the acceleration limit (a saturated command is clipped in the env);
slack cables. The linear model holds for small motions about the target only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from cable_comanip_env.core.constants import GRAVITY
from cable_comanip_env.core.frames import E3
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.statics import equilibrium

#: Central finite-difference step of the Jacobians [m, m/s, rad, rad/s].
FD_STEP = 1e-6
#: The bisection of :func:`critical_lag` stops when the bracket is this narrow [s].
LAG_TOLERANCE = 1e-5
#: Largest lag :func:`critical_lag` searches [s].
MAX_LAG = 1.0
#: Largest delay :func:`critical_delay` searches [control periods].
MAX_DELAY_STEPS = 100


@dataclass(frozen=True)
class LinearLoop:
    """The continuous-time linearisation about the target equilibrium (see the module docstring).

    Attributes:
        a: dx/dt = a x + b u, (n, n); x the state deviation from the equilibrium (without the
            load rotations no cable feels: the beam's roll about its axis, neutral; n = 6 N + 11
            for the paper's beam).
        b: (n, 3 N), u the robots' applied accelerations stacked robot-major [m/s²].
        gain: the admittance law's feedback u = gain x (the command's deviation), (3 N, n).
        period: the control period T [s].
        num_robots: N.
        basis: (6 N + 12, n) orthonormal columns: a full deviation [dp_R (N x 3), dv_R (N x 3),
            dp_L, dv_L, theta, w_L] is ``basis @ x``, and x is ``basis.T @`` it.
    """

    a: np.ndarray
    b: np.ndarray
    gain: np.ndarray
    period: float
    num_robots: int
    basis: np.ndarray

    @property
    def closed(self) -> np.ndarray:
        """a + b gain: the undelayed, unlagged loop in continuous time (no sampling)."""
        return self.a + self.b @ self.gain


@dataclass(frozen=True)
class Mode:
    """One oscillation mode: natural frequency [rad/s] and damping ratio (negative: growing)."""

    frequency: float
    damping_ratio: float


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation(theta: np.ndarray) -> np.ndarray:
    """exp([theta]x) (Rodrigues)."""
    angle = float(np.linalg.norm(theta))
    k = _skew(theta)
    if angle < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(angle) / angle * k + (1.0 - math.cos(angle)) / angle ** 2 * (k @ k)


def linearise(config: EnvConfig) -> LinearLoop:
    """The linear loop of `config`'s plant and gains about the equilibrium of its target.

    The plant is ``config.plant_model()`` (the load's mass, anchors and cables), the load's
    inertia and angular damping ``config.load``, the gains ``config.gains``; the equilibrium is
    Theorem 1's at the task's target and internal force (the controller's commands equal to the
    plant's, no mass or anchor error).

    Raises:
        ValueError: a cable is slack at the equilibrium (no linearisation of eq. (1) there).
    """
    model = config.plant_model()
    n = config.num_robots
    eq = equilibrium(config)
    anchors = model.anchors_body
    stiffness = np.asarray(model.stiffness, dtype=float)
    rest = np.asarray(model.rest_length, dtype=float)
    inertia = np.asarray(config.load.inertia, dtype=float)
    damping = float(config.load.angular_damping)
    mass = float(model.load_mass)
    rotation0 = eq.load_rotation
    cables = eq.robot_positions - (eq.load_position + anchors @ rotation0.T)
    if np.any(np.linalg.norm(cables, axis=1) <= rest):
        raise ValueError("a cable is slack at the target equilibrium: eq. (1) has no linearisation there")
    size = 6 * n + 12

    def unpack(x: np.ndarray):
        p_r = eq.robot_positions + x[:3 * n].reshape(n, 3)
        v_r = x[3 * n:6 * n].reshape(n, 3)
        o = 6 * n
        return p_r, v_r, eq.load_position + x[o:o + 3], x[o + 3:o + 6], x[o + 6:o + 9], x[o + 9:o + 12]

    def forces(x: np.ndarray) -> np.ndarray:
        """f_i, the force of cable i on the load (world) [N], (N, 3)."""
        p_r, _, p_l, _, theta, _ = unpack(x)
        rotation = rotation0 @ _rotation(theta)
        lines = p_r - (p_l + anchors @ rotation.T)
        lengths = np.linalg.norm(lines, axis=1)
        return (stiffness * np.maximum(lengths - rest, 0.0) / lengths)[:, None] * lines

    def field(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        _, v_r, _, v_l, theta, w = unpack(x)
        f = forces(x)
        rotation = rotation0 @ _rotation(theta)
        torque = np.cross(anchors, f @ rotation).sum(axis=0) - damping * w - np.cross(w, inertia * w)
        return np.concatenate([v_r.ravel(), u, v_l, f.sum(axis=0) / mass - GRAVITY * E3, w, torque / inertia])

    x0, u0 = np.zeros(size), np.zeros(3 * n)
    if np.max(np.abs(field(x0, u0))) > 1e-6:  # Theorem 1's point is a rest point of this field
        raise ValueError("the target equilibrium is not a rest point of the linearised model")
    a = np.empty((size, size))
    for j in range(size):
        dx = np.zeros(size)
        dx[j] = FD_STEP
        a[:, j] = (field(x0 + dx, u0) - field(x0 - dx, u0)) / (2 * FD_STEP)
    b = np.zeros((size, 3 * n))
    b[3 * n:6 * n] = np.eye(3 * n)
    keep = _kept_directions(anchors, size, 6 * n + 6)
    if np.max(np.abs(a @ (np.eye(size) - keep @ keep.T))) > 1e-6:  # pragma: no cover - a rotation the cables feel
        raise ValueError("a dropped rotation direction influences the loop")
    # eq. (3): c_i = M_i^-1 (-B_i v_i - K_i p_i - f_i + pi_i); its deviation is linear in x.
    df = np.empty((3 * n, size))
    for j in range(size):
        dx = np.zeros(size)
        dx[j] = FD_STEP
        df[:, j] = (forces(x0 + dx) - forces(x0 - dx)).ravel() / (2 * FD_STEP)
    gain = np.zeros((3 * n, size))
    for i, gains in enumerate(config.gains):
        m_inv = np.linalg.inv(np.asarray(gains.inertia, dtype=float))
        rows = slice(3 * i, 3 * i + 3)
        gain[rows, 3 * i:3 * i + 3] -= m_inv @ np.asarray(gains.stiffness, dtype=float)
        gain[rows, 3 * n + 3 * i:3 * n + 3 * i + 3] -= m_inv @ np.asarray(gains.damping, dtype=float)
        gain[rows] -= m_inv @ df[rows]
    return LinearLoop(keep.T @ a @ keep, keep.T @ b, gain @ keep, float(config.task.control_period), n, keep)


def _kept_directions(anchors: np.ndarray, size: int, start: int) -> np.ndarray:
    """(size, size - r): an orthonormal basis of the state without the r load rotations no cable
    feels (those about a line through every anchor and the CoM, e.g. the beam's roll about its
    axis): such an angle is neutral (an eigenvalue 0 of the loop) and nothing depends on it."""
    lever = np.vstack([_skew(anchor) for anchor in anchors])
    _, singular, vt = np.linalg.svd(lever)
    rank = int(np.sum(singular > 1e-9 * max(1.0, float(singular.max(initial=0.0)))))
    rotations = vt.T  # first `rank` columns felt, the rest not
    basis = np.eye(size)
    basis[start:start + 3, start:start + 3] = rotations
    return np.delete(basis, range(start + rank, start + 3), axis=1)


def expm(matrix: np.ndarray) -> np.ndarray:
    """The matrix exponential (scaling and squaring of an 18-term Taylor series; relative error
    near machine precision for the small, well-scaled matrices here)."""
    norm = float(np.max(np.sum(np.abs(matrix), axis=1)))
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0)
    scaled = matrix / 2.0 ** squarings
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def sampled(loop: LinearLoop) -> Tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): x_(k+1) = Ad x_k + Bd u_k for u held over one control period (zero-order hold)."""
    n, m = loop.b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = loop.a
    block[:n, n:] = loop.b
    exp = expm(block * loop.period)
    return exp[:n, :n], exp[:n, n:]


def transition(loop: LinearLoop, lag: float = 0.0, delay_steps: int = 0) -> np.ndarray:
    """The closed loop's one-period transition matrix with an actuation lag and an observation delay.

    State [x_k, applied_(k-1), q_(k-1), ..., q_(k-d)] with q_j = gain x_j the command computed
    from the state of period j and d = `delay_steps`; the command of period k is q_(k-d), the
    applied acceleration applied_k = applied_(k-1) + g (q_(k-d) - applied_(k-1)) with g = 1 -
    exp(-T / lag) (g = 1 without lag).

    Raises:
        ValueError: a negative or non-finite lag, or a negative delay.
    """
    if not (isinstance(lag, (int, float)) and math.isfinite(lag) and lag >= 0.0):
        raise ValueError(f"lag={lag!r}: expected a finite number >= 0 [s]")
    if not isinstance(delay_steps, int) or isinstance(delay_steps, bool) or delay_steps < 0:
        raise ValueError(f"delay_steps={delay_steps!r}: expected a whole number >= 0")
    ad, bd = sampled(loop)
    n, m = bd.shape
    d = delay_steps
    g = 1.0 if lag == 0.0 else -math.expm1(-loop.period / lag)
    size = n + m + d * m
    t = np.zeros((size, size))
    # the command of this period, as a map from the state
    command = np.zeros((m, size))
    if d == 0:
        command[:, :n] = loop.gain
    else:
        command[:, n + m + (d - 1) * m:] = np.eye(m)
    applied = g * command
    applied[:, n:n + m] += (1.0 - g) * np.eye(m)
    t[:n] = ad @ np.eye(n, size) + bd @ applied
    t[n:n + m] = applied
    if d > 0:
        t[n + m:n + 2 * m, :n] = loop.gain
        for j in range(1, d):
            t[n + m + j * m:n + m + (j + 1) * m, n + m + (j - 1) * m:n + m + j * m] = np.eye(m)
    return t


def spectral_radius(loop: LinearLoop, lag: float = 0.0, delay_steps: int = 0) -> float:
    """max |z| of :func:`transition` (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(transition(loop, lag, delay_steps)))))


def dominant_mode(loop: LinearLoop, lag: float = 0.0, delay_steps: int = 0) -> Mode:
    """The slowest-decaying oscillating mode of the sampled loop (the largest |z|; s = ln z / T)."""
    z = np.linalg.eigvals(transition(loop, lag, delay_steps))
    oscillating = z[np.abs(z.imag) > 1e-9]
    chosen = oscillating[np.argmax(np.abs(oscillating))] if oscillating.size else z[np.argmax(np.abs(z))]
    s = np.log(complex(chosen)) / loop.period
    return Mode(float(abs(s)), float(-s.real / abs(s)))


def continuous_modes(loop: LinearLoop) -> np.ndarray:
    """Eigenvalues of the continuous, unsampled, undelayed loop (a + b gain) [1/s], least damped first."""
    values = np.linalg.eigvals(loop.closed)
    return values[np.argsort(-values.real / np.maximum(np.abs(values), 1e-12))]


def critical_lag(loop: LinearLoop, delay_steps: int = 0) -> Optional[float]:
    """The actuation lag tau [s] at which the loop loses stability (None: stable up to :data:`MAX_LAG`).

    Raises:
        ValueError: the loop is unstable without lag.
    """
    if spectral_radius(loop, 0.0, delay_steps) >= 1.0:
        raise ValueError("the loop is unstable without lag")
    if spectral_radius(loop, MAX_LAG, delay_steps) < 1.0:
        return None
    low, high = 0.0, MAX_LAG
    while high - low > LAG_TOLERANCE:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if spectral_radius(loop, mid, delay_steps) < 1.0 else (low, mid)
    return 0.5 * (low + high)


def critical_delay(loop: LinearLoop, lag: float = 0.0) -> Optional[int]:
    """The smallest observation delay [control periods] that makes the loop unstable (None: none
    up to :data:`MAX_DELAY_STEPS`)."""
    for steps in range(MAX_DELAY_STEPS + 1):
        if spectral_radius(loop, lag, steps) >= 1.0:
            return steps
    return None
