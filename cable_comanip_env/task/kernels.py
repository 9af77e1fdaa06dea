"""The task's numbers, written once: compiled array functions over (copies, robots, 3).

Every per-step quantity of the task lives here and nowhere else: the cable tensions, the storage
function V of eq. (18), the load's errors and the internal force of eq. (5), the termination
check, the reward terms and their weighted sum, and the observations' measured and command
blocks. The single env calls these functions with one copy (its own ``MjData``'s read-outs), the
batched env with its whole batch; both get the same numbers because they run the same code.
:mod:`cable_comanip_env.core` (``statics``, ``energy``, ``frames``) stays the readable NumPy
statement of the maths; the tests compare these functions with it to 1e-12.

The functions are compiled with numba (``@njit(cache=True)``: the first import compiles them
into numba's on-disk cache, later imports load them in a fraction of a second) because a plain
NumPy version costs about 0.35 ms per step at one copy, ten times the physics.

**Inputs** (float64, C-contiguous; C copies, R robots, world frame unless noted):

* ``readouts`` (C, K): one row of physics read-outs per copy, in the column layout of
  :mod:`cable_comanip_env.sim.readouts` (what ``CablePhysics.readouts`` and
  ``BatchedPhysics.readouts`` write);
* ``actions`` (C, R, 3): the clipped normalised actions of the step; ``previous`` (C, R, 3)
  those of the step before, NaN rows where the step is an episode's first;
* ``scalars`` (Cs, :data:`NUM_SCALARS`) and ``robots`` (Cs, R, :data:`NUM_ROBOT_PARAMS`): the
  task's constants (:class:`~cable_comanip_env.task.task_arrays.TaskArrays` builds them), indexed
  by the ``S_*`` and ``P_*`` constants below; Cs is 1 (one task for every copy) or C (a plant
  drawn per copy). ``clearances`` (R, R): the robots' pairwise collision clearances [m];
* ``commands`` (Cc, R, 9): each robot's pre-mission command blocks (forcing input, expected cable
  force, target position) [N, N, m]; Cc is 1 (a constant reference) or C.

Units: m, m/s, N, rad, J; rewards and terms as in :mod:`cable_comanip_env.task.rewards`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, typeof

from cable_comanip_env.sim.native import substeps
from cable_comanip_env.sim.readouts import gather_readouts, readout_offsets
from cable_comanip_env.sim.robots.point_mass import ideal_thrust

#: The compiler of every function here: cached on disk, no GIL, and NumPy's floating-point
#: semantics (a division by zero gives inf or NaN, as in NumPy, instead of raising).
_jit = njit(cache=True, nogil=True, error_model="numpy")
#: The compiler of the per-copy pieces below: :data:`_jit`, with each piece inlined into its callers
#: at numba's IR level. A call to a compiled function that takes array views (a copy's row, a
#: robot's slice) creates and reference-counts each view; in a loop over copies that cost more than
#: the arithmetic (:func:`evaluate` at 64 copies: 66 µs called, 37 µs inlined, the same numbers bit
#: for bit, and no longer to compile cold).
_inline = njit(cache=True, nogil=True, error_model="numpy", inline="always")


def compiled_for(dispatcher, arguments):
    """`dispatcher`'s machine code for arguments of the types of `arguments` (a tuple), compiled or
    loaded from numba's cache now: numba's ``Dispatcher.compile`` of their signature.

    Calling the result runs the same code as calling `dispatcher`, without the dispatcher's typing
    of every argument at every call (about 0.05 µs an array: 0.8 µs of the single env's
    23-argument :func:`step_data`, 2 % of its step). The result reads its arguments as these types
    without checking them, so it is only for a caller that builds arguments of exactly these
    types (dtype, number of dimensions, layout) at every call, as the single env does for its own
    arrays.
    """
    return dispatcher.compile(tuple(typeof(value) for value in arguments))


# ----------------------------------------------------------------------------- the actions
@_jit
def clip_finite_commands(commands):
    """THE action law's clip: `commands` (C-contiguous float64, any shape, normalised
    accelerations [-]) clipped into [-1, 1] in place; False (and the array left as it was) if any
    entry is NaN or infinite. Every env and reward rule clips through this (the batched env's
    actions, the single env's, the reward rules' ``actions``). One compiled pass replaces NumPy's
    ``isfinite(...).all()`` and ``clip(out=...)``, 15 µs of a 64-copy step."""
    flat = commands.reshape(-1)
    for k in range(flat.size):
        x = flat[k]
        if x - x != 0.0:  # NaN or +-inf (x - x is 0.0 exactly for every finite x)
            return False
    for k in range(flat.size):
        if flat[k] > 1.0:
            flat[k] = 1.0
        elif flat[k] < -1.0:
            flat[k] = -1.0
    return True


# ----------------------------------------------------------------------------- constants' layout
# task scalars (one row per task, or per copy), [unit]
S_TARGET_POSITION = 0        # 3: p̄_L [m]
S_TARGET_AXIS = 3            # 3: R̄_L e1 [-]
S_TARGET_PITCH = 6           # pitch of R̄_L e1 [rad]
S_TARGET_YAW = 7             # yaw of R̄_L e1 [rad]
S_ALIGNMENT = 8              # -U(R̄_L) = Σ_i f̄_i · R̄_L Lb_i: minus the anchors' potential at the target [J]
S_STORAGE_OFFSET = 9         # the constant that makes V zero at the target [J]
S_LOAD_MASS = 10             # m_L [kg]
S_LOAD_INERTIA = 11          # 3: the load's principal inertia [kg m²]
S_SUCCESS_POSITION = 14      # success tolerance [m]
S_SUCCESS_ATTITUDE = 15      # success tolerance [rad]
S_LOAD_LOW = 16              # 3: the load's workspace, low corner [m]
S_LOAD_HIGH = 19             # 3: high corner [m]
S_ROBOT_LOW = 22             # 3: the robots' box, low corner [m]
S_ROBOT_HIGH = 25            # 3: high corner [m]
S_MAX_SPEED_SQ = 28          # squared speed limit of robots and load [m²/s²]
S_MAX_ANGULAR_SPEED_SQ = 29  # squared angular speed limit of the load [rad²/s²]
S_BEAM_REACH = 30            # farther than this from the load's centre no robot touches the beam [m]
S_WEIGHTS = 31               # NUM_TERMS: the reward weights, in the order of TERM_ORDER
S_TEAM = 37                  # 1.0: team reward (per-robot terms averaged over robots), 0.0: individual
S_TARGET_QUATERNION = 38     # 4: R̄_L as (w, x, y, z) [-]
S_SHAPE = 42                 # the load's shape: SHAPE_BEAM, SHAPE_PLATE or SHAPE_POINT
NUM_SCALARS = 43
#: ``S_SHAPE``'s values: how the load's attitude error is measured (the beam's axis, a plate's whole
#: attitude, none for a point).
SHAPE_BEAM, SHAPE_PLATE, SHAPE_POINT = 0.0, 1.0, 2.0
# per-robot parameters (one (R, NUM_ROBOT_PARAMS) block per task, or per copy)
P_TARGET_FORCE = 0           # 3: f̄_i [N]
P_TARGET_POSITION = 3        # 3: p̄_Ri [m]
P_GAIN_INERTIA = 6           # 9: M_Ai, row-major [kg]
P_GAIN_STIFFNESS = 15        # 9: K_Ai, row-major [N/m]
P_INVERSE_STIFFNESS = 24     # 1 / k_i of the cable [m/N]
P_BREAKING_TENSION = 25      # [N]
P_BEAM_CLEARANCE = 26        # the robot's clearance from the beam's axis [m]
P_BAND_LOW = 27              # tension band of the tension_band term [N]
P_BAND_HIGH = 28             # [N]
P_THRUST_SCALE = 29          # m_Ri u_max,i: the force of a full normalised command [N]
P_WEIGHT = 30                # m_Ri g [N]
P_INTERNAL = 31              # 3: the internal-force pattern u_i / |u|² [1/N·N]: t = Σ_i f_i · P_INTERNAL_i
P_OUTLINE_NEXT = 34          # the anchor the load's outline runs to from this robot's (-1: none)
NUM_ROBOT_PARAMS = 35
#: The reward terms the kernel computes, in the order they are summed (``rewards.TERMS`` follows it).
TERM_ORDER = ("position_error", "attitude_error", "effort", "action_rate", "tension_band", "storage")
NUM_TERMS = 6
#: The termination checks in the order they are tested; :func:`termination_checks` returns the
#: 1-based index of the first violated one (0: none). ``termination.TerminationReason`` names them.
CHECK_ORDER = ("cable_broken", "robot_collision", "robot_hit_beam", "load_left_workspace",
               "robot_left_workspace", "overspeed")
#: Columns of :func:`evaluate`'s per-copy metrics.
METRICS = ("load_position_error", "load_attitude_error", "load_pitch_yaw_error", "internal_force", "storage",
           "is_success")
NUM_METRICS = 6
#: The observation's measured numbers per robot (position, velocity, cable force) and the command
#: numbers at most (forcing input, expected cable force, target position).
MEASURED_SIZE = 9
COMMAND_SIZE = 9
#: :func:`evaluate`'s clipping of the observations into their bounds.
CLIP_VIOLATED, CLIP_ALL, CLIP_NONE = 0, 1, 2


# ----------------------------------------------------------------------------- small pieces
@_inline
def _dot3(a, i, b, j):
    """a[i:i+3] . b[j:j+3]."""
    return a[i] * b[j] + a[i + 1] * b[j + 1] + a[i + 2] * b[j + 2]


@_inline
def _norm3(a, i):
    """|a[i:i+3]|."""
    return math.sqrt(a[i] * a[i] + a[i + 1] * a[i + 1] + a[i + 2] * a[i + 2])


@_inline
def _quadratic(matrix, m0, x, i, y, j):
    """(x[i:i+3] - y[j:j+3])' A (x[i:i+3] - y[j:j+3]) with A = matrix[m0:m0+9] row-major; y may be x
    with j = -1 for no offset."""
    d0 = x[i] - (y[j] if j >= 0 else 0.0)
    d1 = x[i + 1] - (y[j + 1] if j >= 0 else 0.0)
    d2 = x[i + 2] - (y[j + 2] if j >= 0 else 0.0)
    return (d0 * (matrix[m0] * d0 + matrix[m0 + 1] * d1 + matrix[m0 + 2] * d2)
            + d1 * (matrix[m0 + 3] * d0 + matrix[m0 + 4] * d1 + matrix[m0 + 5] * d2)
            + d2 * (matrix[m0 + 6] * d0 + matrix[m0 + 7] * d1 + matrix[m0 + 8] * d2))


@_inline
def _wrap(angle):
    """An angle in [-pi, pi) [rad] (``core.frames.wrap_angle``)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@_inline
def _segment_distance(x, p, a, b):
    """Distance from point x[p:p+3] to the segment [x[a:a+3], x[b:b+3]] [m] (``core.geometry``)."""
    dx, dy, dz = x[b] - x[a], x[b + 1] - x[a + 1], x[b + 2] - x[a + 2]
    px, py, pz = x[p] - x[a], x[p + 1] - x[a + 1], x[p + 2] - x[a + 2]
    den = dx * dx + dy * dy + dz * dz
    s = 0.0
    if den > 0.0:
        s = min(1.0, max(0.0, (px * dx + py * dy + pz * dz) / den))
    ex, ey, ez = px - s * dx, py - s * dy, pz - s * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@_inline
def _band_violation(tension, low, high):
    """``max(0, low - T)² + max(0, T - high)²`` [N²] of one cable's tension T [N]."""
    if tension < low:
        return (low - tension) * (low - tension)
    if tension > high:
        return (tension - high) * (tension - high)
    return 0.0


# ----------------------------------------------------------------------------- one copy
# Each quantity of one copy, from its read-outs row x (o: readout_offsets), its task row s and its
# robots' rows p. The array functions below loop these over the copies; evaluate() calls them per
# copy straight into its output row, with no temporary arrays (at one copy, allocating and handing
# back arrays would cost more than the arithmetic).
@_inline
def _tensions_of(x, o, robots, out):
    """|f_i| of every cable [N] into out[:robots]."""
    for i in range(robots):
        out[i] = _norm3(x, o[6] + 3 * i)


@_inline
def _storage_of(x, o, robots, tensions, s, p):
    """V of eq. (18) [J] (see :func:`storage_function`)."""
    twice = 0.0
    work = 0.0
    spring = 0.0
    for i in range(robots):
        row = p[i]
        twice += _quadratic(row, P_GAIN_INERTIA, x, o[1] + 3 * i, x, -1)
        twice += _quadratic(row, P_GAIN_STIFFNESS, x, o[0] + 3 * i, row, P_TARGET_POSITION)
        spring += tensions[i] * tensions[i] * row[P_INVERSE_STIFFNESS]
        for k in range(3):
            work += (x[o[0] + 3 * i + k] - x[o[8] + 3 * i + k]) * row[P_TARGET_FORCE + k]
    vl, w = o[4], o[5]
    twice += s[S_LOAD_MASS] * (x[vl] * x[vl] + x[vl + 1] * x[vl + 1] + x[vl + 2] * x[vl + 2])
    twice += (s[S_LOAD_INERTIA] * x[w] * x[w] + s[S_LOAD_INERTIA + 1] * x[w + 1] * x[w + 1]
              + s[S_LOAD_INERTIA + 2] * x[w + 2] * x[w + 2])
    alignment = s[S_ALIGNMENT]  # U(R_L) - U(R̄_L), U(R) = -Σ_i f̄_i · R Lb_i with R_L Lb_i = b_i - p_L
    for i in range(robots):
        for k in range(3):
            alignment -= (x[o[8] + 3 * i + k] - x[o[2] + k]) * p[i, P_TARGET_FORCE + k]
    return 0.5 * (twice + spring) - work + alignment + s[S_STORAGE_OFFSET]


@_inline
def _load_metrics_of(x, o, robots, s, p, out):
    """The load's position error, attitude error, pitch-yaw error and internal force into out[:4]
    (see :func:`load_metrics`)."""
    d0 = x[o[2]] - s[S_TARGET_POSITION]
    d1 = x[o[2] + 1] - s[S_TARGET_POSITION + 1]
    d2 = x[o[2] + 2] - s[S_TARGET_POSITION + 2]
    out[0] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    shape = s[S_SHAPE]
    if shape == SHAPE_BEAM:
        out[1] = math.acos(min(1.0, max(-1.0, _dot3(x, o[7], s, S_TARGET_AXIS))))
        ax, ay, az = x[o[7]], x[o[7] + 1], x[o[7] + 2]
        pitch = math.atan2(-az, math.hypot(ax, ay))
        yaw = math.atan2(ay, ax)
        out[2] = abs(_wrap(pitch - s[S_TARGET_PITCH])) + abs(_wrap(yaw - s[S_TARGET_YAW]))
    elif shape == SHAPE_PLATE:  # the angle of R̄_Lᵀ R_L: 2 acos |q̄ · q| (q normalised)
        q = o[3]
        norm = math.sqrt(x[q] * x[q] + x[q + 1] * x[q + 1] + x[q + 2] * x[q + 2] + x[q + 3] * x[q + 3])
        t = S_TARGET_QUATERNION
        dot = (x[q] * s[t] + x[q + 1] * s[t + 1] + x[q + 2] * s[t + 2] + x[q + 3] * s[t + 3]) / norm
        out[1] = 2.0 * math.acos(min(1.0, abs(dot)))
        out[2] = out[1]
    else:  # a point load has no attitude
        out[1] = 0.0
        out[2] = 0.0
    internal = 0.0
    for i in range(robots):
        internal += _dot3(x, o[6] + 3 * i, p[i], P_INTERNAL)
    out[3] = internal


@_inline
def _check_of(x, o, robots, tensions, s, p, clearances):
    """The first violated limit, 1-based in :data:`CHECK_ORDER` (0: none; see :func:`termination_checks`)."""
    for i in range(robots):
        if tensions[i] > p[i, P_BREAKING_TENSION]:
            return 1
    for i in range(robots):
        for j in range(i + 1, robots):
            a, b = o[0] + 3 * i, o[0] + 3 * j
            d0, d1, d2 = x[a] - x[b], x[a + 1] - x[b + 1], x[a + 2] - x[b + 2]
            if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) < clearances[i, j]:
                return 2
    for i in range(robots):
        r = o[0] + 3 * i
        d0, d1, d2 = x[r] - x[o[2]], x[r + 1] - x[o[2] + 1], x[r + 2] - x[o[2] + 2]
        if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) < s[S_BEAM_REACH]:
            for j in range(robots):
                k = int(p[j, P_OUTLINE_NEXT])
                if k >= 0 and _segment_distance(x, r, o[8] + 3 * j, o[8] + 3 * k) < p[i, P_BEAM_CLEARANCE]:
                    return 3
    for k in range(3):
        if not (s[S_LOAD_LOW + k] < x[o[2] + k] < s[S_LOAD_HIGH + k]):
            return 4
    for i in range(robots):
        for k in range(3):
            if not (s[S_ROBOT_LOW + k] < x[o[0] + 3 * i + k] < s[S_ROBOT_HIGH + k]):
                return 5
    limit = s[S_MAX_SPEED_SQ]
    for i in range(robots):
        if _dot3(x, o[1] + 3 * i, x, o[1] + 3 * i) > limit:
            return 6
    if _dot3(x, o[4], x, o[4]) > limit or _dot3(x, o[5], x, o[5]) > s[S_MAX_ANGULAR_SPEED_SQ]:
        return 6
    return 0


@_inline
def _learner_terms_of(position_error, attitude_error, storage, actions, previous, tensions, low, high, first, count,
                      out):
    """The unweighted terms of one learner owning robots ``first:first + count`` and their cables
    into out (NUM_TERMS,), in the order of :data:`TERM_ORDER`: the load's position and attitude
    error and V (given), then the mean over its robots of ``effort`` |a_i|², ``action_rate``
    |a_i - a_i,prev|² (0 where ``previous`` is NaN: an episode's first step) and ``tension_band``
    (:func:`_band_violation` of each cable's tension T_i against [low_i, high_i]). actions,
    previous (k, 3); tensions, low, high (k,), indexed by robot (indices, not slices: a slice is a
    new array view, which in a loop over copies costs more than these sums). The one
    implementation of the terms: the env's reward (a learner per robot, or the whole team) and the
    training reward rules (``envs.reward_rules``) all use it."""
    effort = 0.0
    rate = 0.0
    band = 0.0
    for i in range(first, first + count):
        a0, a1, a2 = actions[i, 0], actions[i, 1], actions[i, 2]
        effort += a0 * a0 + a1 * a1 + a2 * a2
        e0, e1, e2 = a0 - previous[i, 0], a1 - previous[i, 1], a2 - previous[i, 2]
        change = e0 * e0 + e1 * e1 + e2 * e2
        rate += 0.0 if math.isnan(change) else change
        band += _band_violation(tensions[i], low[i], high[i])
    out[0] = position_error
    out[1] = attitude_error
    out[2] = effort / count
    out[3] = rate / count
    out[4] = band / count
    out[5] = storage


@_jit
def learner_terms(position_error, attitude_error, storage, actions, previous, tensions, low, high):
    """:func:`_learner_terms_of` of C copies of L learners, (C, L, NUM_TERMS): position_error,
    attitude_error, storage (C, L); actions, previous (C, L, k, 3); tensions (C, L, k); low, high
    (L, k), the bands of each learner's k cables."""
    copies, learners = actions.shape[0], actions.shape[1]
    out = np.empty((copies, learners, NUM_TERMS))
    for c in range(copies):
        for j in range(learners):
            _learner_terms_of(position_error[c, j], attitude_error[c, j], storage[c, j], actions[c, j],
                              previous[c, j], tensions[c, j], low[j], high[j], 0, tensions.shape[2], out[c, j])
    return out


@_inline
def _terms_of(position_error, attitude_error, storage, actions, previous, tensions, s, p, out):
    """Every agent's unweighted terms into out (R, NUM_TERMS) (see :func:`reward_terms`): each agent
    a learner of its own robot (:func:`_learner_terms_of`), or with a team reward every agent the
    learner of the whole team."""
    robots = tensions.shape[0]
    low = p[:, P_BAND_LOW]
    high = p[:, P_BAND_HIGH]
    if s[S_TEAM] != 0.0:
        _learner_terms_of(position_error, attitude_error, storage, actions, previous, tensions, low, high, 0, robots,
                          out[0])
        for i in range(1, robots):
            for k in range(NUM_TERMS):
                out[i, k] = out[0, k]
        return
    for i in range(robots):
        _learner_terms_of(position_error, attitude_error, storage, actions, previous, tensions, low, high, i, 1,
                          out[i])


@_inline
def _weighted_of(terms, s):
    """Minus the weighted sum of one agent's terms (NUM_TERMS,), in the order of :data:`TERM_ORDER`,
    skipping terms of zero weight (``rewards.weighted_reward``'s sum)."""
    total = 0.0
    for k in range(terms.shape[0]):
        weight = s[S_WEIGHTS + k]
        if weight != 0.0:
            total += weight * terms[k]
    return -total


@_inline
def _observe_of(x, o, robots, command, sizes, low, high, clip, out):
    """Each agent's observation into out (R, D) float32 (see :func:`observe`)."""
    for i in range(robots):
        for k in range(3):
            out[i, k] = x[o[0] + 3 * i + k]
            out[i, 3 + k] = x[o[1] + 3 * i + k]
            out[i, 6 + k] = x[o[6] + 3 * i + k]
        for k in range(sizes[i] - MEASURED_SIZE):
            out[i, MEASURED_SIZE + k] = command[i, k]
        for k in range(sizes[i], out.shape[1]):
            out[i, k] = 0.0
        if clip:
            for k in range(sizes[i]):
                out[i, k] = min(max(out[i, k], low[i, k]), high[i, k])


# ----------------------------------------------------------------------------- the quantities
@_jit
def cable_tensions(readouts, robots):
    """|f_i| of every cable, (C, R) [N]."""
    o = readout_offsets(robots)
    out = np.empty((readouts.shape[0], robots))
    for c in range(readouts.shape[0]):
        _tensions_of(readouts[c], o, robots, out[c])
    return out


@_jit
def storage_function(readouts, tensions, scalars, params):
    """The storage function V of eq. (18), (C,) [J], zero at the target:

    V = ½ Σ_i (v_Ri' M_Ai v_Ri + e_i' K_Ai e_i + T_i² / k_i) + ½ (m_L |v_L|² + w_L' J_L w_L)
        - Σ_i (p_Ri - b_i) · f̄_i + Σ_i f̄_i · (R̄_L - R_L) Lb_i + V_0,

    e_i = p_Ri - p̄_Ri, T_i the cable tension (k δ² = T² / k), the alignment term U(R_L) - U(R̄_L)
    of the anchors' potential U(R) = -Σ_i f̄_i · R Lb_i (for the paper's beam 2 d t_L (1 - R_L e1 ·
    R̄_L e1), eq. (18) with its corrected coefficient; docs/model.md for N robots), V_0 the offset
    that zeroes V at the target (``core.energy.storage_function`` is the readable form).
    """
    copies, robots = tensions.shape
    o = readout_offsets(robots)
    out = np.empty(copies)
    for c in range(copies):
        out[c] = _storage_of(readouts[c], o, robots, tensions[c], scalars[min(c, scalars.shape[0] - 1)],
                             params[min(c, params.shape[0] - 1)])
    return out


@_jit
def load_metrics(readouts, robots, scalars, params):
    """Per copy (C, 4): the load's position error |p_L - p̄_L| [m]; its attitude error [rad]: for a
    beam angle(R_L e1, R̄_L e1), for a plate the angle of R̄_Lᵀ R_L, 0 for a point; the pitch-yaw
    error |Δpitch| + |Δyaw| of a beam's axis [rad] (a plate's attitude error; 0 for a point); and
    the internal force t = Σ_i f_i · u_i / |u|² [N], the coordinate of the cable forces along the
    default internal forces u (``core.team_statics.edge_tension_forces`` at the target, per unit
    tension): for the paper's beam u = (R̄_L e1, -R̄_L e1), so t is eq. (5)'s
    t_L = ½ (f_1 - f_2) · R̄_L e1; for N robots the edge tension of the anchor polygon."""
    o = readout_offsets(robots)
    out = np.empty((readouts.shape[0], 4))
    for c in range(readouts.shape[0]):
        _load_metrics_of(readouts[c], o, robots, scalars[min(c, scalars.shape[0] - 1)],
                         params[min(c, params.shape[0] - 1)], out[c])
    return out


@_jit
def termination_checks(readouts, tensions, scalars, params, clearances):
    """The first violated limit of each copy, (C,) int64: the 1-based index into
    :data:`CHECK_ORDER` (0: none). Tested in that order: a cable above its breaking tension, two
    robots closer than their clearance, a robot within its clearance of the load's outline (the
    segments ``P_OUTLINE_NEXT`` draws between anchors: the beam's between its outermost two, a
    plate's around its anchor polygon, none for a point), the load or a robot outside its box (a
    NaN is outside), a robot or the load faster than the speed limit, or the load spinning faster
    than its limit."""
    copies, robots = tensions.shape
    o = readout_offsets(robots)
    out = np.zeros(copies, np.int64)
    for c in range(copies):
        out[c] = _check_of(readouts[c], o, robots, tensions[c], scalars[min(c, scalars.shape[0] - 1)],
                           params[min(c, params.shape[0] - 1)], clearances)
    return out


@_jit
def reward_terms(position_error, attitude_error, storage, actions, previous, tensions, scalars, params):
    """Every agent's unweighted reward terms, (C, R, NUM_TERMS) in the order of :data:`TERM_ORDER`.

    The load's terms (position and attitude error, V) are every agent's. Per robot: ``effort``
    |a_i|², ``action_rate`` |a_i - a_i,prev|² (0 on an episode's first step, where ``previous`` is
    NaN), ``tension_band`` (:func:`_band_violation` of its cable's tension). With a team reward
    every agent gets the mean over robots of each per-robot term.
    """
    copies, robots = tensions.shape
    out = np.empty((copies, robots, NUM_TERMS))
    for c in range(copies):
        _terms_of(position_error[c], attitude_error[c], storage[c], actions[c], previous[c], tensions[c],
                  scalars[min(c, scalars.shape[0] - 1)], params[min(c, params.shape[0] - 1)], out[c])
    return out


@_jit
def weighted_rewards(terms, scalars):
    """Each agent's reward, (C, R): minus the weighted sum of its terms, summed in the order of
    :data:`TERM_ORDER` and skipping terms of zero weight (``rewards.weighted_reward``'s sum)."""
    copies, robots = terms.shape[0], terms.shape[1]
    out = np.empty((copies, robots))
    for c in range(copies):
        for i in range(robots):
            out[c, i] = _weighted_of(terms[c, i], scalars[min(c, scalars.shape[0] - 1)])
    return out


@_jit
def observe(readouts, robots, commands, sizes, low, high, clip):
    """Each agent's local observation, (C, R, D) float32 (agent i's first ``sizes[i]`` numbers, then
    zeros): its own position, velocity and cable force read from its row, then its first
    ``sizes[i] - 9`` command numbers, each rounded to float32; copies where ``clip`` is set are
    clipped into [low[i], high[i]] (D,). Nothing of another robot or of the load enters robot i's row."""
    o = readout_offsets(robots)
    out = np.empty((readouts.shape[0], robots, low.shape[1]), np.float32)
    for c in range(readouts.shape[0]):
        _observe_of(readouts[c], o, robots, commands[min(c, commands.shape[0] - 1)], sizes, low, high, clip[c],
                    out[c])
    return out


# ----------------------------------------------------------------------------- one step
#: The columns of :func:`evaluate`'s per-copy output row: the metrics of :data:`METRICS`, the
#: termination check (as a float), then per robot :data:`ROBOT_BLOCK` numbers: its reward, its
#: cable tension [N], the thrust an ideal robot needs [N], and its NUM_TERMS unweighted terms.
OUT_CHECK = NUM_METRICS
OUT_ROBOTS = NUM_METRICS + 1
ROBOT_REWARD, ROBOT_TENSION, ROBOT_THRUST, ROBOT_TERMS = 0, 1, 2, 3
ROBOT_BLOCK = 3 + NUM_TERMS
#: Where V sits in a row of :func:`evaluate`'s output (its place in :data:`METRICS`).
OUT_STORAGE = METRICS.index("storage")


def output_width(robots: int) -> int:
    """The width of :func:`evaluate`'s output rows for `robots` robots."""
    return OUT_ROBOTS + ROBOT_BLOCK * robots


@_jit
def evaluate(readouts, actions, previous, scalars, params, clearances, commands, sizes, low, high, clip_mode,
             observations, out):
    """Everything the task computes of a step, for every copy, written into two buffers.

    ``clip_mode`` says which observations are clipped into their bounds: :data:`CLIP_VIOLATED`
    (the copies whose state violates a limit: a terminated episode's last observation),
    :data:`CLIP_ALL` (a reset's, which may start beyond the limits) or :data:`CLIP_NONE` (the
    sensor models clip after adding their noise).

    Writes ``observations`` (C, R, D) float32 (:func:`observe`) and ``out`` (C, output_width(R))
    float64: per copy the metrics of :data:`METRICS` (``is_success`` as 1.0 or 0.0), the first
    violated check (:func:`termination_checks`), then per robot its reward, tension [N], ideal
    thrust (:func:`~cable_comanip_env.sim.robots.point_mass.ideal_thrust`) [N] and unweighted
    terms (:func:`reward_terms`). Two caller-owned buffers, not new arrays: handing new arrays back
    to Python costs a microsecond each, as much as computing them.
    """
    robots = actions.shape[1]
    o = readout_offsets(robots)
    tensions = np.empty(robots)
    load = np.empty(4)
    terms = np.empty((robots, NUM_TERMS))
    p0 = params[0]
    for c in range(readouts.shape[0]):
        x = readouts[c]
        s = scalars[min(c, scalars.shape[0] - 1)]
        p = params[min(c, params.shape[0] - 1)]
        a = actions[c]
        _tensions_of(x, o, robots, tensions)
        storage = _storage_of(x, o, robots, tensions, s, p)
        _load_metrics_of(x, o, robots, s, p, load)
        check = _check_of(x, o, robots, tensions, s, p, clearances)
        clip = clip_mode == CLIP_ALL or (clip_mode == CLIP_VIOLATED and check != 0)
        _observe_of(x, o, robots, commands[min(c, commands.shape[0] - 1)], sizes, low, high, clip, observations[c])
        _terms_of(load[0], load[1], storage, a, previous[c], tensions, s, p, terms)
        row = out[c]
        for k in range(4):
            row[k] = load[k]
        row[4] = storage
        row[5] = 1.0 if load[0] < s[S_SUCCESS_POSITION] and load[1] < s[S_SUCCESS_ATTITUDE] else 0.0
        row[OUT_CHECK] = check
        for i in range(robots):
            b = OUT_ROBOTS + ROBOT_BLOCK * i
            row[b + ROBOT_REWARD] = _weighted_of(terms[i], s)
            row[b + ROBOT_TENSION] = tensions[i]
            f = o[6] + 3 * i
            row[b + ROBOT_THRUST] = ideal_thrust(p0[i, P_THRUST_SCALE], p0[i, P_WEIGHT], a[i, 0], a[i, 1], a[i, 2],
                                                 x[f], x[f + 1], x[f + 2])
            for k in range(NUM_TERMS):
                row[b + ROBOT_TERMS + k] = terms[i, k]


@_jit
def step_data(model, data, nstep, qpos, qvel, spring, sensordata, index, forces_start, forces_stop, actions,
              previous, scalars, params, clearances, commands, sizes, low, high, clip_mode, readouts, observations,
              out):
    """The single env's control step in one call: `nstep` physics substeps of the ``MjData`` at
    address `data` (:func:`~cable_comanip_env.sim.native.substeps`; its controls already written;
    none for ``nstep == 0``), then the task's numbers of the new state: its read-outs row gathered
    from the ``MjData``'s arrays into ``readouts`` (1, K)
    (:func:`~cable_comanip_env.sim.readouts.gather_readouts`) and :func:`evaluate`d. Crossing into
    MuJoCo and back into the task from Python costs more than the task's arithmetic; one crossing
    per step is the least. One entry point for every single-env call (a step, a reset with
    ``nstep == 0``), so a fresh install compiles it once."""
    if nstep > 0:
        substeps(model, data, nstep)
    gather_readouts(qpos, qvel, spring, sensordata, index, forces_start, forces_stop, readouts)
    evaluate(readouts, actions, previous, scalars, params, clearances, commands, sizes, low, high, clip_mode,
             observations, out)
