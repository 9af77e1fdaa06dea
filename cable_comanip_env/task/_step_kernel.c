/* The env's per-step task work in C: the compiled twin of the Python hot path.
 *
 * One StepKernel per env. After the physics has run, StepKernel.finish reads MuJoCo's state
 * buffers (qpos, qvel, qfrc_spring, sensordata, the warning counters) and does what
 * CablePhysics.snapshot, CableTask.read / check_termination / observe / evaluate and
 * RewardFunction do in Python, returning the parallel env's step tuple. write_actions parses
 * and clips the agents' actions into ctrl, as CableComanipEnv._parse_actions does for its fast
 * inputs (for any other input the env takes the Python path for the whole step).
 *
 * Every number equals the Python path's bit for bit (tests/test_step_kernel.py): the same
 * double operations in the same order (compiled with -ffp-contract=off: no fused multiply-add),
 * Python's own math.hypot for the Euclidean norms (CPython computes them with its own
 * algorithm, not libm's hypot), libm's acos/atan2/sqrt/fmod (which CPython's math module and
 * float % call) and Python's min/max/% semantics. The kernel covers the configurations
 * cable_comanip_env.task.step_kernel.kernel_support accepts (two point-mass robots, ideal
 * sensors, no disturbances, a constant reference, diagonal gains, no action-rate weight); for
 * the others the env runs the Python path.
 *
 * Units and frames are those of the Python modules: world frame, m, m/s, N, rad; the load's
 * angular velocity in the load frame.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <string.h>

#define NAGENTS 2
#define NSHARED 10    /* the shared info entries, in CableTask.evaluate's order */
#define MAXTERMS 6
#define NREASONS 7    /* TerminationReason, in order: non_finite_state first */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Reason codes: index into the reasons tuple (TerminationReason's order); -1 = none. */
enum { ROBOT_COLLISION = 1, ROBOT_HIT_BEAM = 2, CABLE_BROKEN = 3, LOAD_LEFT_WORKSPACE = 4,
       ROBOT_LEFT_WORKSPACE = 5, OVERSPEED = 6 };

typedef struct {
    PyObject_HEAD
    /* MuJoCo's buffers (NumPy views of MjData; referenced so that they stay alive) */
    PyObject *arrays[6];
    double *qpos, *qvel, *spring, *sensordata, *ctrl;
    char *warnings;            /* MjData.warning.number: int32, strided (a field of a struct array) */
    npy_intp warning_stride;   /* bytes */
    Py_ssize_t robot_q, robot_v, load_q, load_v, load_w, axis_s, anchor_s, ctrl_start, warning_start;
    double half_timestep;
    /* observations */
    PyObject *agents[NAGENTS];
    int obs_size[NAGENTS];
    double commands_block[NAGENTS][16];
    int command_size[NAGENTS];
    float low[NAGENTS][32], high[NAGENTS][32];
    /* termination */
    double breaking[NAGENTS], pair_clearance, beam_reach, beam_clearance[NAGENTS];
    double load_low[3], load_high[3], robot_low[3], robot_high[3], max_speed_sq, max_angular_speed_sq;
    /* task quantities */
    double target_position[3], target_axis[3], target_pitch, target_yaw, target_forces[6], target_robots[6];
    double alignment, offset, load_mass, load_inertia[3], inverse_stiffness[NAGENTS];
    double gain_m[6], gain_k[6];
    double success_position, success_attitude;
    /* thrusts */
    double thrust_mass[NAGENTS], thrust_limit[NAGENTS], gravity;
    /* reward */
    int team;
    double w_position, w_attitude, w_effort, w_band, w_storage;
    double band_low[NAGENTS], band_high[NAGENTS];
    /* names */
    PyObject *shared_keys[NSHARED], *agent_keys[3], *term_keys[MAXTERMS], *reasons[NREASONS];
    PyObject *hypot;
    /* the batched env's read-outs (BatchedPhysics.readouts) and info names */
    Py_ssize_t load_quaternion;
    double anchor_body[6], cable_stiffness[NAGENTS], cable_rest_length[NAGENTS];
    PyObject *batch_shared_keys[NSHARED], *batch_term_keys[MAXTERMS];
    /* the step's clipped commands (written by write_actions) */
    double commands[6];
    /* a scripted partner (set_partner): the admittance law with diagonal gains, for one agent */
    int has_partner;           /* 0 until set_partner (tp_new zeroes it) */
    int partner;               /* the partner's agent index */
    double partner_inverse_inertia[3], partner_damping[3], partner_stiffness[3], partner_scale;
    Py_ssize_t partner_start[4];  /* position, velocity, cable force, forcing input in its observation */
} StepKernel;

/* ------------------------------------------------------------------------- helpers */

static int fill_doubles(PyObject *sequence, double *out, Py_ssize_t n, const char *what) {
    PyObject *fast = PySequence_Fast(sequence, what);
    if (fast == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd numbers, got %zd", what, n, PySequence_Fast_GET_SIZE(fast));
        Py_DECREF(fast);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (out[i] == -1.0 && PyErr_Occurred()) { Py_DECREF(fast); return -1; }
    }
    Py_DECREF(fast);
    return 0;
}

static int item_doubles(PyObject *mapping, const char *key, double *out, Py_ssize_t n) {
    PyObject *value = PyMapping_GetItemString(mapping, key);
    if (value == NULL) return -1;
    int status = fill_doubles(value, out, n, key);
    Py_DECREF(value);
    return status;
}

static int item_double(PyObject *mapping, const char *key, double *out) {
    PyObject *value = PyMapping_GetItemString(mapping, key);
    if (value == NULL) return -1;
    *out = PyFloat_AsDouble(value);
    Py_DECREF(value);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int item_index(PyObject *mapping, const char *key, Py_ssize_t *out) {
    PyObject *value = PyMapping_GetItemString(mapping, key);
    if (value == NULL) return -1;
    *out = PyNumber_AsSsize_t(value, PyExc_OverflowError);
    Py_DECREF(value);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

/* A one-dimensional array of `type` (C-contiguous unless `strided`), kept in self->arrays[slot];
 * its data pointer. */
static void *bind_array(StepKernel *self, PyObject *params, const char *key, int type, int slot, int strided) {
    PyObject *value = PyMapping_GetItemString(params, key);
    if (value == NULL) return NULL;
    if (!PyArray_Check(value) || PyArray_TYPE((PyArrayObject *)value) != type || PyArray_NDIM((PyArrayObject *)value) != 1
            || !(strided || PyArray_IS_C_CONTIGUOUS((PyArrayObject *)value))) {
        PyErr_Format(PyExc_ValueError, "%s must be a one-dimensional%s array of the kernel's type", key,
                     strided ? "" : " C-contiguous");
        Py_DECREF(value);
        return NULL;
    }
    Py_XSETREF(self->arrays[slot], value);  /* the reference is the kernel's */
    return PyArray_DATA((PyArrayObject *)value);
}

/* Python's math.hypot of 2 or 3 floats (bit for bit what the Python path computes). */
static int py_hypot(StepKernel *self, double *out, Py_ssize_t n, double x, double y, double z) {
    PyObject *args[3];
    args[0] = PyFloat_FromDouble(x);
    args[1] = PyFloat_FromDouble(y);
    args[2] = n == 3 ? PyFloat_FromDouble(z) : NULL;
    PyObject *result = NULL;
    if (args[0] != NULL && args[1] != NULL && (n == 2 || args[2] != NULL))
        result = PyObject_Vectorcall(self->hypot, args, (size_t)n, NULL);
    Py_XDECREF(args[0]);
    Py_XDECREF(args[1]);
    Py_XDECREF(args[2]);
    if (result == NULL) return -1;
    *out = PyFloat_AS_DOUBLE(result);
    Py_DECREF(result);
    return 0;
}

/* Python's min(a, b) and max(a, b) of floats: the first argument unless the second is
 * strictly smaller (larger); NaN comparisons are false. */
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }

/* Python's float a % b: the remainder with the divisor's sign. */
static inline double py_mod(double a, double b) {
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* task.termination._segment_distance: distance from p to the segment [a, b]. */
static double segment_distance(const double *p, const double *a, const double *b) {
    double dx = b[0] - a[0], dy = b[1] - a[1], dz = b[2] - a[2];
    double px = p[0] - a[0], py = p[1] - a[1], pz = p[2] - a[2];
    double den = dx * dx + dy * dy + dz * dz;
    double s = den == 0.0 ? 0.0 : py_min(1.0, py_max(0.0, (px * dx + py * dy + pz * dz) / den));
    return sqrt(pow(px - s * dx, 2.0) + pow(py - s * dy, 2.0) + pow(pz - s * dz, 2.0));
}

/* rewards.band_violation */
static inline double band_violation(double tension, double low, double high) {
    if (tension < low) return (low - tension) * (low - tension);
    if (tension > high) return (tension - high) * (tension - high);
    return 0.0;
}

/* ------------------------------------------------------------------------- construction */

static void kernel_dealloc(StepKernel *self) {
    for (int i = 0; i < 6; i++) Py_XDECREF(self->arrays[i]);
    for (int i = 0; i < NAGENTS; i++) Py_XDECREF(self->agents[i]);
    for (int i = 0; i < NSHARED; i++) Py_XDECREF(self->shared_keys[i]);
    for (int i = 0; i < 3; i++) Py_XDECREF(self->agent_keys[i]);
    for (int i = 0; i < MAXTERMS; i++) Py_XDECREF(self->term_keys[i]);
    for (int i = 0; i < NREASONS; i++) Py_XDECREF(self->reasons[i]);
    for (int i = 0; i < NSHARED; i++) Py_XDECREF(self->batch_shared_keys[i]);
    for (int i = 0; i < MAXTERMS; i++) Py_XDECREF(self->batch_term_keys[i]);
    Py_XDECREF(self->hypot);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int set_strings(PyObject *params, const char *key, PyObject **out, Py_ssize_t n, int exact) {
    PyObject *value = PyMapping_GetItemString(params, key);
    if (value == NULL) return -1;
    PyObject *fast = PySequence_Fast(value, key);
    Py_DECREF(value);
    if (fast == NULL) return -1;
    Py_ssize_t size = PySequence_Fast_GET_SIZE(fast);
    if (exact ? size != n : size > n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %s%zd names, got %zd", key, exact ? "" : "at most ", n, size);
        Py_DECREF(fast);
        return -1;
    }
    for (Py_ssize_t i = 0; i < size; i++) {
        PyObject *item = PySequence_Fast_GET_ITEM(fast, i);
        if (!PyUnicode_Check(item)) {
            PyErr_Format(PyExc_TypeError, "%s must hold strings", key);
            Py_DECREF(fast);
            return -1;
        }
        Py_INCREF(item);
        PyUnicode_InternInPlace(&item);
        out[i] = item;
    }
    Py_DECREF(fast);
    return 0;
}

/* StepKernel(params): params is the mapping cable_comanip_env.task.step_kernel builds. */
static int kernel_init(StepKernel *self, PyObject *args, PyObject *kwds) {
    PyObject *params;
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "StepKernel takes no keyword arguments");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "O:StepKernel", &params)) return -1;
    if (!PyMapping_Check(params)) {
        PyErr_SetString(PyExc_TypeError, "StepKernel takes one mapping of parameters");
        return -1;
    }
    if (self->hypot != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "a StepKernel is initialised once");
        return -1;
    }
    if ((self->qpos = bind_array(self, params, "qpos", NPY_FLOAT64, 0, 0)) == NULL) return -1;
    if ((self->qvel = bind_array(self, params, "qvel", NPY_FLOAT64, 1, 0)) == NULL) return -1;
    if ((self->spring = bind_array(self, params, "qfrc_spring", NPY_FLOAT64, 2, 0)) == NULL) return -1;
    if ((self->sensordata = bind_array(self, params, "sensordata", NPY_FLOAT64, 3, 0)) == NULL) return -1;
    if ((self->ctrl = bind_array(self, params, "ctrl", NPY_FLOAT64, 4, 0)) == NULL) return -1;
    if ((self->warnings = bind_array(self, params, "warnings", NPY_INT32, 5, 1)) == NULL) return -1;
    self->warning_stride = PyArray_STRIDE((PyArrayObject *)self->arrays[5], 0);
    Py_ssize_t sizes[6];
    for (int i = 0; i < 6; i++) sizes[i] = PyArray_SIZE((PyArrayObject *)self->arrays[i]);
    if (item_index(params, "robot_qpos", &self->robot_q) || item_index(params, "robot_dofs", &self->robot_v)
            || item_index(params, "load_position_qpos", &self->load_q)
            || item_index(params, "load_velocity_dofs", &self->load_v)
            || item_index(params, "load_angular_velocity_dofs", &self->load_w)
            || item_index(params, "axis_sensor", &self->axis_s) || item_index(params, "anchor_sensors", &self->anchor_s)
            || item_index(params, "ctrl_start", &self->ctrl_start)
            || item_index(params, "warning_start", &self->warning_start))
        return -1;
    /* every address the kernel reads or writes lies inside its buffer */
    if (self->robot_q < 0 || self->robot_q + 6 > sizes[0] || self->load_q < 0 || self->load_q + 3 > sizes[0]
            || self->robot_v < 0 || self->robot_v + 6 > sizes[1] || self->robot_v + 6 > sizes[2]
            || self->load_v < 0 || self->load_v + 3 > sizes[1] || self->load_w < 0 || self->load_w + 3 > sizes[1]
            || self->axis_s < 0 || self->axis_s + 3 > sizes[3] || self->anchor_s < 0 || self->anchor_s + 6 > sizes[3]
            || self->ctrl_start < 0 || self->ctrl_start + 6 > sizes[4]
            || self->warning_start < 0 || self->warning_start + 3 > sizes[5]) {
        PyErr_SetString(PyExc_ValueError, "StepKernel: an address lies outside its MuJoCo buffer");
        return -1;
    }
    if (item_double(params, "half_timestep", &self->half_timestep)) return -1;
    if (set_strings(params, "agents", self->agents, NAGENTS, 1)) return -1;
    /* observations: per agent its size, its constant command blocks and its bounds */
    PyObject *commands = PyMapping_GetItemString(params, "commands");
    PyObject *lows = commands ? PyMapping_GetItemString(params, "observation_low") : NULL;
    PyObject *highs = lows ? PyMapping_GetItemString(params, "observation_high") : NULL;
    int status = highs == NULL ? -1 : 0;
    for (int i = 0; status == 0 && i < NAGENTS; i++) {
        PyObject *block = PySequence_GetItem(commands, i);
        PyObject *low = block ? PySequence_GetItem(lows, i) : NULL;
        PyObject *high = low ? PySequence_GetItem(highs, i) : NULL;
        if (high == NULL) { status = -1; }
        else {
            Py_ssize_t nc = PySequence_Size(block), nb = PySequence_Size(low);
            if (nc < 0 || nc > 16 || nb != 9 + nc || nb > 32 || PySequence_Size(high) != nb) {
                PyErr_SetString(PyExc_ValueError, "StepKernel: bad observation layout");
                status = -1;
            } else {
                double bound[32];
                self->command_size[i] = (int)nc;
                self->obs_size[i] = (int)nb;
                status = fill_doubles(block, self->commands_block[i], nc, "commands");
                if (status == 0) status = fill_doubles(low, bound, nb, "observation_low");
                for (Py_ssize_t k = 0; status == 0 && k < nb; k++) self->low[i][k] = (float)bound[k];
                if (status == 0) status = fill_doubles(high, bound, nb, "observation_high");
                for (Py_ssize_t k = 0; status == 0 && k < nb; k++) self->high[i][k] = (float)bound[k];
            }
        }
        Py_XDECREF(block);
        Py_XDECREF(low);
        Py_XDECREF(high);
    }
    Py_XDECREF(commands);
    Py_XDECREF(lows);
    Py_XDECREF(highs);
    if (status) return -1;
    if (item_doubles(params, "breaking", self->breaking, NAGENTS) || item_double(params, "pair_clearance", &self->pair_clearance)
            || item_double(params, "beam_reach", &self->beam_reach)
            || item_doubles(params, "beam_clearance", self->beam_clearance, NAGENTS)
            || item_doubles(params, "load_low", self->load_low, 3) || item_doubles(params, "load_high", self->load_high, 3)
            || item_doubles(params, "robot_low", self->robot_low, 3)
            || item_doubles(params, "robot_high", self->robot_high, 3)
            || item_double(params, "max_speed_sq", &self->max_speed_sq)
            || item_double(params, "max_angular_speed_sq", &self->max_angular_speed_sq)
            || item_doubles(params, "target_position", self->target_position, 3)
            || item_doubles(params, "target_axis", self->target_axis, 3)
            || item_double(params, "target_pitch", &self->target_pitch) || item_double(params, "target_yaw", &self->target_yaw)
            || item_doubles(params, "target_forces", self->target_forces, 6)
            || item_doubles(params, "target_robots", self->target_robots, 6)
            || item_double(params, "alignment", &self->alignment) || item_double(params, "offset", &self->offset)
            || item_double(params, "load_mass", &self->load_mass)
            || item_doubles(params, "load_inertia", self->load_inertia, 3)
            || item_doubles(params, "inverse_stiffness", self->inverse_stiffness, NAGENTS)
            || item_doubles(params, "gain_inertia", self->gain_m, 6)
            || item_doubles(params, "gain_stiffness", self->gain_k, 6)
            || item_double(params, "success_position", &self->success_position)
            || item_double(params, "success_attitude", &self->success_attitude)
            || item_doubles(params, "thrust_mass", self->thrust_mass, NAGENTS)
            || item_doubles(params, "thrust_limit", self->thrust_limit, NAGENTS)
            || item_double(params, "gravity", &self->gravity)
            || item_double(params, "w_position", &self->w_position) || item_double(params, "w_attitude", &self->w_attitude)
            || item_double(params, "w_effort", &self->w_effort) || item_double(params, "w_tension_band", &self->w_band)
            || item_double(params, "w_storage", &self->w_storage)
            || item_doubles(params, "band_low", self->band_low, NAGENTS)
            || item_doubles(params, "band_high", self->band_high, NAGENTS))
        return -1;
    double team;
    if (item_double(params, "team", &team)) return -1;
    self->team = team != 0.0;
    if (set_strings(params, "shared_keys", self->shared_keys, NSHARED, 1)
            || set_strings(params, "agent_keys", self->agent_keys, 3, 1)
            || set_strings(params, "term_keys", self->term_keys, MAXTERMS, 1)
            || set_strings(params, "reasons", self->reasons, NREASONS, 1)
            || set_strings(params, "batch_shared_keys", self->batch_shared_keys, NSHARED, 1)
            || set_strings(params, "batch_term_keys", self->batch_term_keys, MAXTERMS, 1))
        return -1;
    if (item_index(params, "load_quaternion_qpos", &self->load_quaternion)
            || item_doubles(params, "anchor_body", self->anchor_body, 6)
            || item_doubles(params, "cable_stiffness", self->cable_stiffness, NAGENTS)
            || item_doubles(params, "cable_rest_length", self->cable_rest_length, NAGENTS))
        return -1;
    if (self->load_quaternion < 0 || self->load_quaternion + 4 > sizes[0]) {
        PyErr_SetString(PyExc_ValueError, "StepKernel: the load quaternion lies outside qpos");
        return -1;
    }
    PyObject *math = PyImport_ImportModule("math");
    if (math == NULL) return -1;
    self->hypot = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    return self->hypot == NULL ? -1 : 0;
}

/* ------------------------------------------------------------------------- methods */

/* Read one action (an exact float32/float64 ndarray of shape (3,)) into out; 0 if it is not one,
 * or not finite (the Python path then parses it and says what is wrong). */
static int read_action(PyObject *value, double *out) {
    if (!PyArray_CheckExact(value)) return 0;
    PyArrayObject *array = (PyArrayObject *)value;
    if (PyArray_NDIM(array) != 1 || PyArray_DIM(array, 0) != 3) return 0;
    int type = PyArray_TYPE(array);
    const char *data = PyArray_BYTES(array);
    npy_intp stride = PyArray_STRIDE(array, 0);
    for (int k = 0; k < 3; k++) {
        if (type == NPY_FLOAT32) out[k] = (double)*(const float *)(data + k * stride);
        else if (type == NPY_FLOAT64) out[k] = *(const double *)(data + k * stride);
        else return 0;
        if (!isfinite(out[k])) return 0;
    }
    return 1;
}

static void write_ctrl(StepKernel *self) {
    memcpy(self->ctrl + self->ctrl_start, self->commands, 6 * sizeof(double));
}

/* Keep the six commands clipped to [-1, 1] (as the Python path, and MuJoCo, do) and write them to ctrl. */
static void store_commands(StepKernel *self, const double *commands) {
    for (int j = 0; j < 6; j++) {
        double c = commands[j];
        self->commands[j] = c > 1.0 ? 1.0 : c < -1.0 ? -1.0 : c;
    }
    write_ctrl(self);
}

static PyObject *kernel_write_actions(StepKernel *self, PyObject *actions) {
    /* Fast inputs only: a dict of exactly the two agents, each a finite float (3,) array. */
    if (!PyDict_CheckExact(actions) || PyDict_GET_SIZE(actions) != NAGENTS) Py_RETURN_FALSE;
    double commands[6];
    for (int i = 0; i < NAGENTS; i++) {
        PyObject *value = PyDict_GetItemWithError(actions, self->agents[i]);
        if (value == NULL) {
            if (PyErr_Occurred()) return NULL;
            Py_RETURN_FALSE;
        }
        if (!read_action(value, commands + 3 * i)) Py_RETURN_FALSE;
    }
    store_commands(self, commands);
    Py_RETURN_TRUE;
}

/* set_partner(agent_index, inverse_inertia, damping, stiffness, scale, starts) */
static PyObject *kernel_set_partner(StepKernel *self, PyObject *args) {
    int index;
    PyObject *inverse_inertia, *damping, *stiffness, *starts;
    double scale, m[3], d[3], k[3], start[4];
    if (!PyArg_ParseTuple(args, "iOOOdO:set_partner", &index, &inverse_inertia, &damping, &stiffness, &scale, &starts))
        return NULL;
    if (index < 0 || index >= NAGENTS) {
        PyErr_Format(PyExc_ValueError, "set_partner: agent index %d out of range", index);
        return NULL;
    }
    if (fill_doubles(inverse_inertia, m, 3, "inverse_inertia") || fill_doubles(damping, d, 3, "damping")
            || fill_doubles(stiffness, k, 3, "stiffness") || fill_doubles(starts, start, 4, "starts"))
        return NULL;
    for (int i = 0; i < 4; i++) {
        if (start[i] != floor(start[i]) || start[i] < 0 || start[i] + 3 > self->obs_size[index]) {
            PyErr_SetString(PyExc_ValueError, "set_partner: starts must index three entries of the observation");
            return NULL;
        }
    }
    self->partner = index;
    memcpy(self->partner_inverse_inertia, m, sizeof m);
    memcpy(self->partner_damping, d, sizeof d);
    memcpy(self->partner_stiffness, k, sizeof k);
    self->partner_scale = scale;
    for (int i = 0; i < 4; i++) self->partner_start[i] = (Py_ssize_t)start[i];
    self->has_partner = 1;
    Py_RETURN_NONE;
}

/* Entry i of a float32 or float64 array's data, as a double. */
static inline double entry(const char *data, npy_intp stride, int type, Py_ssize_t i) {
    return type == NPY_FLOAT32 ? (double)*(const float *)(data + i * stride) : *(const double *)(data + i * stride);
}

/* write_scripted(action, partner_observation) -> int: the learner's action and the scripted
 * partner's, which the kernel computes from the partner's observation as AdmittanceAgent's
 * diagonal form does (u_j = m_j ((-b_j v_j - k_j p_j) - f_j + pi_j) scale, rounded to float32),
 * clipped into ctrl as write_actions does; 1 if the partner's action exceeded [-1, 1] (the agent's
 * saturation count), 0 if not, -1 (nothing written) for any input the fast path does not cover. */
static PyObject *kernel_write_scripted(StepKernel *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "write_scripted(action, partner_observation)");
        return NULL;
    }
    if (!self->has_partner) return PyLong_FromLong(-1);
    int partner = self->partner;
    double commands[6];
    if (!read_action(args[0], commands + 3 * (1 - partner))) return PyLong_FromLong(-1);
    PyObject *value = args[1];
    if (!PyArray_CheckExact(value)) return PyLong_FromLong(-1);
    PyArrayObject *array = (PyArrayObject *)value;
    int type = PyArray_TYPE(array);
    if (PyArray_NDIM(array) != 1 || PyArray_DIM(array, 0) != self->obs_size[partner]
            || (type != NPY_FLOAT32 && type != NPY_FLOAT64))
        return PyLong_FromLong(-1);
    const char *data = PyArray_BYTES(array);
    npy_intp stride = PyArray_STRIDE(array, 0);
    const Py_ssize_t *start = self->partner_start;
    double action[3];
    for (int j = 0; j < 3; j++) {  /* Python's order: ((d v - k p) - f) + pi, then (m * that) * scale */
        double inner = self->partner_damping[j] * entry(data, stride, type, start[1] + j)
                       - self->partner_stiffness[j] * entry(data, stride, type, start[0] + j);
        inner = inner - entry(data, stride, type, start[2] + j);
        inner = inner + entry(data, stride, type, start[3] + j);
        action[j] = self->partner_inverse_inertia[j] * inner * self->partner_scale;
    }
    double largest = fabs(action[0]);
    if (fabs(action[1]) > largest) largest = fabs(action[1]);
    if (fabs(action[2]) > largest) largest = fabs(action[2]);
    for (int j = 0; j < 3; j++) {
        double rounded = (double)(float)action[j];  /* the agent hands out float32 */
        if (!isfinite(rounded)) return PyLong_FromLong(-1);  /* the Python path refuses it */
        commands[3 * partner + j] = rounded;
    }
    store_commands(self, commands);
    return PyLong_FromLong(largest > 1.0);
}

static PyObject *kernel_set_plant(StepKernel *self, PyObject *args) {
    PyObject *inertia, *inverse_stiffness;
    double load_mass, values[3], inverse[NAGENTS];
    if (!PyArg_ParseTuple(args, "dOO:set_plant", &load_mass, &inertia, &inverse_stiffness)) return NULL;
    if (fill_doubles(inertia, values, 3, "load_inertia") || fill_doubles(inverse_stiffness, inverse, NAGENTS,
                                                                          "inverse_stiffness"))
        return NULL;
    self->load_mass = load_mass;
    memcpy(self->load_inertia, values, sizeof values);
    memcpy(self->inverse_stiffness, inverse, sizeof inverse);
    Py_RETURN_NONE;
}

/* The limits after the distance checks (TerminationCheck.__call__'s order): the workspaces and
 * the speeds; the first violated, or -1. */
static int termination_tail(StepKernel *self, const double *p, const double *rv, const double *lp,
                            const double *lv, const double *w) {
    const double *l = self->load_low, *h = self->load_high;
    if (!(l[0] < lp[0] && lp[0] < h[0] && l[1] < lp[1] && lp[1] < h[1] && l[2] < lp[2] && lp[2] < h[2]))
        return LOAD_LEFT_WORKSPACE;
    l = self->robot_low;
    h = self->robot_high;
    for (int j = 0; j < 6; j += 3)
        if (!(l[0] < p[j] && p[j] < h[0] && l[1] < p[j + 1] && p[j + 1] < h[1] && l[2] < p[j + 2] && p[j + 2] < h[2]))
            return ROBOT_LEFT_WORKSPACE;
    double limit = self->max_speed_sq;
    for (int j = 0; j < 6; j += 3)
        if (rv[j] * rv[j] + rv[j + 1] * rv[j + 1] + rv[j + 2] * rv[j + 2] > limit) return OVERSPEED;
    if (lv[0] * lv[0] + lv[1] * lv[1] + lv[2] * lv[2] > limit
            || w[0] * w[0] + w[1] * w[1] + w[2] * w[2] > self->max_angular_speed_sq)
        return OVERSPEED;
    return -1;
}

/* TaskQuantities.storage for two robots with diagonal gains: V [J]. */
static double storage(StepKernel *self, const double *p, const double *v, const double *tensions,
                      const double *vl, const double *w, const double *axis, const double *b) {
    const double *pr = self->target_robots, *f = self->target_forces, *m = self->gain_m, *k = self->gain_k;
    double e[6];
    for (int j = 0; j < 6; j++) e[j] = pr[j] - p[j];
    double twice_kinetic = 0.0;
    for (int j = 0; j < 6; j++) twice_kinetic = twice_kinetic + (m[j] * v[j] * v[j] + k[j] * e[j] * e[j]);
    double work = 0.0;
    for (int j = 0; j < 6; j++) work = work + (p[j] - b[j]) * f[j];
    const double *inertia = self->load_inertia;
    twice_kinetic += (self->load_mass * (vl[0] * vl[0] + vl[1] * vl[1] + vl[2] * vl[2])
                      + inertia[0] * w[0] * w[0] + inertia[1] * w[1] * w[1] + inertia[2] * w[2] * w[2]);
    double spring = 0.0 + tensions[0] * tensions[0] * self->inverse_stiffness[0]
                    + tensions[1] * tensions[1] * self->inverse_stiffness[1];
    const double *t = self->target_axis;
    double alignment = self->alignment * (1.0 - (axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2]));
    return 0.5 * (twice_kinetic + spring) - work + alignment + self->offset;
}

/* Steal `value` into dict[key]; -1 on error (value released). */
static int put(PyObject *dict, PyObject *key, PyObject *value) {
    if (value == NULL) return -1;
    int status = PyDict_SetItem(dict, key, value);
    Py_DECREF(value);
    return status;
}

static PyObject *terms_dict(StepKernel *self, double position_error, double attitude_error, double effort,
                            double band, double storage_value) {
    PyObject *terms = PyDict_New();
    if (terms == NULL) return NULL;
    /* term_keys: position_error, attitude_error, effort, action_rate, tension_band, storage */
    if (put(terms, self->term_keys[0], PyFloat_FromDouble(position_error))
            || put(terms, self->term_keys[1], PyFloat_FromDouble(attitude_error))
            || put(terms, self->term_keys[2], PyFloat_FromDouble(effort))
            || (self->w_band != 0.0 && put(terms, self->term_keys[4], PyFloat_FromDouble(band)))
            || (self->w_storage != 0.0 && put(terms, self->term_keys[5], PyFloat_FromDouble(storage_value)))) {
        Py_DECREF(terms);
        return NULL;
    }
    return terms;
}

/* One state's read-outs: CablePhysics.Snapshot's fields as flat arrays (agent order, world frame). */
typedef struct {
    double p[6], v[6], f[6], lp[3], lv[3], w[3], axis[3], anchors[6];
} State;

/* What the task makes of one state and the step's commands. */
typedef struct {
    double tensions[NAGENTS], V;
    int reason;  /* TerminationReason index, -1 for none */
    double position_error, attitude_error, pitch_yaw, internal;
    int success;
    double thrusts[NAGENTS], rewards[NAGENTS], efforts[NAGENTS], bands[NAGENTS];
} Outcome;

/* |(x, y[, z])|: Python's math.hypot where the single env's numbers must be reproduced bit for bit
 * (`exact`), else the square root of the sum of squares (the batched env's NumPy formula). */
static int norm(StepKernel *self, int exact, double *out, Py_ssize_t n, double x, double y, double z) {
    if (exact) return py_hypot(self, out, n, x, y, z);
    *out = n == 3 ? sqrt(x * x + y * y + z * z) : sqrt(x * x + y * y);
    return 0;
}

/* The termination check with the norms of `exact` (see norm): the first violated limit
 * (TerminationCheck.__call__'s order), -1 for none, -2 on a Python error. */
static int check_state(StepKernel *self, int exact, const State *s, const double *tensions) {
    const double *p = s->p, *lp = s->lp;
    for (int i = 0; i < NAGENTS; i++)
        if (tensions[i] > self->breaking[i]) return CABLE_BROKEN;
    double d;
    if (norm(self, exact, &d, 3, p[0] - p[3], p[1] - p[4], p[2] - p[5])) return -2;
    if (d < self->pair_clearance) return ROBOT_COLLISION;
    for (int i = 0; i < NAGENTS; i++) {
        const double *robot = p + 3 * i;
        if (norm(self, exact, &d, 3, robot[0] - lp[0], robot[1] - lp[1], robot[2] - lp[2])) return -2;
        if (d < self->beam_reach && segment_distance(robot, s->anchors, s->anchors + 3) < self->beam_clearance[i])
            return ROBOT_HIT_BEAM;
    }
    return termination_tail(self, s->p, s->v, s->lp, s->lv, s->w);
}

/* CableTask.read, check_termination and evaluate, RewardFunction and the thrusts of one state; -1 on
 * a Python error. */
static int evaluate_state(StepKernel *self, int exact, const State *s, const double *c, Outcome *o) {
    const double *f = s->f, *axis = s->axis, *lp = s->lp;
    for (int i = 0; i < NAGENTS; i++)
        if (norm(self, exact, &o->tensions[i], 3, f[3 * i], f[3 * i + 1], f[3 * i + 2])) return -1;
    o->V = storage(self, s->p, s->v, o->tensions, s->lv, s->w, axis, s->anchors);
    o->reason = check_state(self, exact, s, o->tensions);
    if (o->reason == -2) return -1;
    double pitch_norm;
    if (norm(self, exact, &o->position_error, 3, lp[0] - self->target_position[0], lp[1] - self->target_position[1],
             lp[2] - self->target_position[2]))
        return -1;
    const double *t = self->target_axis;
    o->attitude_error = acos(py_min(1.0, py_max(-1.0, axis[0] * t[0] + axis[1] * t[1] + axis[2] * t[2])));
    if (norm(self, exact, &pitch_norm, 2, axis[0], axis[1], 0.0)) return -1;
    double two_pi = 2.0 * M_PI;
    double pitch_error = py_mod(atan2(-axis[2], pitch_norm) - self->target_pitch + M_PI, two_pi) - M_PI;
    double yaw_error = py_mod(atan2(axis[1], axis[0]) - self->target_yaw + M_PI, two_pi) - M_PI;
    o->pitch_yaw = fabs(pitch_error) + fabs(yaw_error);
    o->internal = 0.5 * ((f[0] - f[3]) * t[0] + (f[1] - f[4]) * t[1] + (f[2] - f[5]) * t[2]);
    o->success = o->position_error < self->success_position && o->attitude_error < self->success_attitude;
    /* physics.thrusts (the point-mass robot's) */
    for (int i = 0, j = 0; i < NAGENTS; i++, j += 3) {
        double mass = self->thrust_mass[i], scale = mass * self->thrust_limit[i];
        double fx = scale * c[j] + f[j];
        double fy = scale * c[j + 1] + f[j + 1];
        double fz = scale * c[j + 2] + mass * self->gravity + f[j + 2];
        o->thrusts[i] = sqrt(fx * fx + fy * fy + fz * fz);
    }
    /* RewardFunction.__call__ */
    if (self->team) {
        double total_effort = 0.0;
        for (int j = 0; j < 6; j += 3) total_effort += c[j] * c[j] + c[j + 1] * c[j + 1] + c[j + 2] * c[j + 2];
        double team_effort = total_effort / NAGENTS;
        double total = self->w_position * o->position_error + self->w_attitude * o->attitude_error
                       + self->w_effort * team_effort;
        double band = 0.0;
        if (self->w_band != 0.0) {
            double sum = 0.0;
            for (int i = 0; i < NAGENTS; i++)
                sum += band_violation(o->tensions[i], self->band_low[i], self->band_high[i]);
            band = sum / NAGENTS;
            total += self->w_band * band;
        }
        if (self->w_storage != 0.0) total += self->w_storage * o->V;
        for (int i = 0; i < NAGENTS; i++) {
            o->rewards[i] = -total;
            o->efforts[i] = team_effort;
            o->bands[i] = band;
        }
    } else {
        double shared = self->w_position * o->position_error + self->w_attitude * o->attitude_error;
        for (int i = 0, j = 0; i < NAGENTS; i++, j += 3) {
            o->efforts[i] = c[j] * c[j] + c[j + 1] * c[j + 1] + c[j + 2] * c[j + 2];
            double total = shared + self->w_effort * o->efforts[i];
            o->bands[i] = 0.0;
            if (self->w_band != 0.0) {
                o->bands[i] = (0.0 + band_violation(o->tensions[i], self->band_low[i], self->band_high[i])) / 1;
                total += self->w_band * o->bands[i];
            }
            if (self->w_storage != 0.0) total += self->w_storage * o->V;
            o->rewards[i] = -total;
        }
    }
    return 0;
}

/* One agent's observation into `out` (float32, its layout), clipped into its space if `clip`. */
static void write_observation(StepKernel *self, int i, const State *s, int clip, float *out) {
    int j = 3 * i, size = self->obs_size[i];
    for (int k = 0; k < 3; k++) {
        out[k] = (float)s->p[j + k];
        out[3 + k] = (float)s->v[j + k];
        out[6 + k] = (float)s->f[j + k];
    }
    for (int k = 0; k < self->command_size[i]; k++) out[9 + k] = (float)self->commands_block[i][k];
    if (clip) {  /* np.clip(obs, low, high) of finite values */
        for (int k = 0; k < size; k++) {
            float x = out[k];
            out[k] = x < self->low[i][k] ? self->low[i][k] : x > self->high[i][k] ? self->high[i][k] : x;
        }
    }
}

/* finish(steps, time, data_time, max_episode_steps) -> (observations, rewards, terminations,
 * truncations, infos, done), or None when the state diverged (the env then ends the episode). */
static PyObject *kernel_finish(StepKernel *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "finish(steps, time, data_time, max_episode_steps)");
        return NULL;
    }
    long steps = PyLong_AsLong(args[0]);
    double time = PyFloat_AsDouble(args[1]);
    double data_time = PyFloat_AsDouble(args[2]);
    long max_steps = PyLong_AsLong(args[3]);
    if (PyErr_Occurred()) return NULL;
    /* CablePhysics.snapshot */
    State s;
    for (int j = 0; j < 6; j++) {
        s.p[j] = self->qpos[self->robot_q + j];
        s.v[j] = self->qvel[self->robot_v + j];
        s.f[j] = -self->spring[self->robot_v + j];
        s.anchors[j] = self->sensordata[self->anchor_s + j];
    }
    for (int j = 0; j < 3; j++) {
        s.lp[j] = self->qpos[self->load_q + j];
        s.lv[j] = self->qvel[self->load_v + j];
        s.w[j] = self->qvel[self->load_w + j];
        s.axis[j] = self->sensordata[self->axis_s + j];
    }
    Outcome o;
    if (evaluate_state(self, 1, &s, self->commands, &o)) return NULL;
    /* a non-finite V (V depends on every state variable) or CablePhysics.was_reset: diverged */
    const char *counts = self->warnings + self->warning_start * self->warning_stride;
    npy_intp stride = self->warning_stride;
    int bad_state = *(const int *)counts + *(const int *)(counts + stride) + *(const int *)(counts + 2 * stride);
    if (!isfinite(o.V) || fabs(data_time - time) > self->half_timestep || bad_state > 0)
        Py_RETURN_NONE;
    int terminated = o.reason >= 0;
    int truncated = !terminated && steps >= max_steps;
    /* the step tuple */
    PyObject *observations = PyDict_New(), *reward_dict = PyDict_New(), *terminations = PyDict_New();
    PyObject *truncations = PyDict_New(), *infos = PyDict_New();
    PyObject *result = NULL;
    if (observations == NULL || reward_dict == NULL || terminations == NULL || truncations == NULL || infos == NULL)
        goto done;
    double shared_values[7] = {o.position_error, o.attitude_error, o.position_error, o.attitude_error, o.pitch_yaw,
                               o.internal, o.V};
    for (int i = 0; i < NAGENTS; i++) {
        PyObject *agent = self->agents[i];
        npy_intp size = self->obs_size[i];
        PyObject *observation = PyArray_SimpleNew(1, &size, NPY_FLOAT32);
        if (observation != NULL)
            write_observation(self, i, &s, terminated, (float *)PyArray_DATA((PyArrayObject *)observation));
        if (put(observations, agent, observation) || put(reward_dict, agent, PyFloat_FromDouble(o.rewards[i]))
                || PyDict_SetItem(terminations, agent, terminated ? Py_True : Py_False)
                || PyDict_SetItem(truncations, agent, truncated ? Py_True : Py_False))
            goto done;
        PyObject *info = PyDict_New();
        if (put(infos, agent, info)) goto done;  /* infos holds it now; `info` stays valid */
        for (int k = 0; k < 7; k++)
            if (put(info, self->shared_keys[k], PyFloat_FromDouble(shared_values[k]))) goto done;
        if (PyDict_SetItem(info, self->shared_keys[7], o.success ? Py_True : Py_False)
                || put(info, self->shared_keys[8], PyFloat_FromDouble(time))
                || PyDict_SetItem(info, self->shared_keys[9], terminated ? self->reasons[o.reason] : Py_None)
                || put(info, self->agent_keys[0], PyFloat_FromDouble(o.tensions[i]))
                || put(info, self->agent_keys[1], PyFloat_FromDouble(o.thrusts[i]))
                || put(info, self->agent_keys[2], terms_dict(self, o.position_error, o.attitude_error, o.efforts[i],
                                                             o.bands[i], o.V)))
            goto done;
    }
    result = PyTuple_Pack(6, observations, reward_dict, terminations, truncations, infos,
                          (terminated || truncated) ? Py_True : Py_False);
done:
    Py_XDECREF(observations);
    Py_XDECREF(reward_dict);
    Py_XDECREF(terminations);
    Py_XDECREF(truncations);
    Py_XDECREF(infos);
    return result;
}

/* A new (n,) or (n, m) array of `type` into *out; -1 on error. */
static int new_array(PyObject **out, npy_intp n, npy_intp m, int type) {
    npy_intp dims[2] = {n, m};
    *out = PyArray_SimpleNew(m > 0 ? 2 : 1, dims, type);
    return *out == NULL ? -1 : 0;
}

static int is_array(PyObject *value, int type, int ndim, npy_intp columns, npy_intp rows) {
    if (!PyArray_Check(value)) return 0;
    PyArrayObject *array = (PyArrayObject *)value;
    return PyArray_TYPE(array) == type && PyArray_NDIM(array) == ndim && PyArray_IS_C_CONTIGUOUS(array)
           && (rows < 0 || PyArray_DIM(array, 0) == rows) && (ndim == 1 || columns < 0 || PyArray_DIM(array, 1) == columns);
}

/* finish_batch(states, qpos_start, qvel_start, commands, time) -> (observations, rewards, codes, infos)
 *
 * The batched env's task of N copies: states (N, nstate) float64 (MuJoCo integration states, the
 * copies' qpos at column qpos_start, qvel at qvel_start), commands (N, 6) float64 clipped, time (N,)
 * float64 [s]. Returns per agent (lists in agent order) the (N, d) float32 observations and (N,)
 * rewards, the (N,) int64 termination codes (TERMINATION_REASONS), and per agent a dict of (N,)
 * arrays with BatchedTask.evaluate's keys in its order (shared quantities one array in both dicts).
 * The beam axis, the anchors and the cable forces are computed from the state as
 * BatchedPhysics.readouts does; norms are square roots of sums of squares, as BatchedTask's. */
static PyObject *kernel_finish_batch(StepKernel *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "finish_batch(states, qpos_start, qvel_start, commands, time)");
        return NULL;
    }
    PyObject *states_obj = args[0], *commands_obj = args[3], *time_obj = args[4];
    Py_ssize_t qpos_start = PyNumber_AsSsize_t(args[1], PyExc_OverflowError);
    Py_ssize_t qvel_start = PyNumber_AsSsize_t(args[2], PyExc_OverflowError);
    if (PyErr_Occurred()) return NULL;
    if (!is_array(states_obj, NPY_FLOAT64, 2, -1, -1)) {
        PyErr_SetString(PyExc_ValueError, "states must be a C-contiguous (N, nstate) float64 array");
        return NULL;
    }
    npy_intp n = PyArray_DIM((PyArrayObject *)states_obj, 0), width = PyArray_DIM((PyArrayObject *)states_obj, 1);
    if (!is_array(commands_obj, NPY_FLOAT64, 2, 6, n) || !is_array(time_obj, NPY_FLOAT64, 1, -1, n)) {
        PyErr_SetString(PyExc_ValueError, "commands must be a C-contiguous (N, 6) and time an (N,) float64 array");
        return NULL;
    }
    Py_ssize_t q_end = self->robot_q + 6, v_end = self->robot_v + 6;
    if (self->load_q + 3 > q_end) q_end = self->load_q + 3;
    if (self->load_quaternion + 4 > q_end) q_end = self->load_quaternion + 4;
    if (self->load_v + 3 > v_end) v_end = self->load_v + 3;
    if (self->load_w + 3 > v_end) v_end = self->load_w + 3;
    if (qpos_start < 0 || qvel_start < 0 || qpos_start + q_end > width || qvel_start + v_end > width) {
        PyErr_SetString(PyExc_ValueError, "finish_batch: the state columns lie outside the state rows");
        return NULL;
    }
    enum { POS, ATT, PITCH_YAW, INTERNAL, STORAGE, SHARED_DOUBLES };
    PyObject *obs[NAGENTS] = {NULL}, *rewards[NAGENTS] = {NULL}, *tension[NAGENTS] = {NULL};
    PyObject *thrust[NAGENTS] = {NULL}, *effort[NAGENTS] = {NULL}, *band[NAGENTS] = {NULL};
    PyObject *shared[SHARED_DOUBLES] = {NULL}, *success = NULL, *codes = NULL, *result = NULL;
    PyObject *observations = NULL, *reward_list = NULL, *infos = NULL;
    int status = 0;
    for (int i = 0; i < NAGENTS && status == 0; i++)
        status = new_array(&obs[i], n, self->obs_size[i], NPY_FLOAT32) || new_array(&rewards[i], n, 0, NPY_FLOAT64)
                 || new_array(&tension[i], n, 0, NPY_FLOAT64) || new_array(&thrust[i], n, 0, NPY_FLOAT64)
                 || new_array(&effort[i], n, 0, NPY_FLOAT64) || new_array(&band[i], n, 0, NPY_FLOAT64);
    for (int k = 0; k < SHARED_DOUBLES && status == 0; k++) status = new_array(&shared[k], n, 0, NPY_FLOAT64);
    if (status == 0) status = new_array(&success, n, 0, NPY_BOOL) || new_array(&codes, n, 0, NPY_INT64);
    if (status) goto done;
    const double *rows = (const double *)PyArray_DATA((PyArrayObject *)states_obj);
    const double *all_commands = (const double *)PyArray_DATA((PyArrayObject *)commands_obj);
    double *shared_data[SHARED_DOUBLES];
    for (int k = 0; k < SHARED_DOUBLES; k++) shared_data[k] = (double *)PyArray_DATA((PyArrayObject *)shared[k]);
    npy_bool *success_data = (npy_bool *)PyArray_DATA((PyArrayObject *)success);
    npy_int64 *code_data = (npy_int64 *)PyArray_DATA((PyArrayObject *)codes);
    for (npy_intp r = 0; r < n; r++) {
        const double *qpos = rows + r * width + qpos_start, *qvel = rows + r * width + qvel_start;
        State s;
        for (int j = 0; j < 6; j++) {
            s.p[j] = qpos[self->robot_q + j];
            s.v[j] = qvel[self->robot_v + j];
        }
        for (int j = 0; j < 3; j++) {
            s.lp[j] = qpos[self->load_q + j];
            s.lv[j] = qvel[self->load_v + j];
            s.w[j] = qvel[self->load_w + j];
        }
        /* BatchedPhysics.readouts: mju_normalize4, mju_quat2Mat, the site transform, the cable spring */
        const double *q = qpos + self->load_quaternion;
        double scale = 1.0 / sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        double qw = q[0] * scale, qx = q[1] * scale, qy = q[2] * scale, qz = q[3] * scale;
        double ww = qw * qw, xx = qx * qx, yy = qy * qy, zz = qz * qz;
        double xy = qx * qy, xz = qx * qz, yz = qy * qz, wx = qw * qx, wy = qw * qy, wz = qw * qz;
        double R[3][3] = {{ww + xx - yy - zz, 2.0 * (xy - wz), 2.0 * (xz + wy)},
                          {2.0 * (xy + wz), ww - xx + yy - zz, 2.0 * (yz - wx)},
                          {2.0 * (xz - wy), 2.0 * (yz + wx), ww - xx - yy + zz}};
        for (int k = 0; k < 3; k++) {
            s.axis[k] = R[k][0];
            for (int i = 0; i < NAGENTS; i++) {
                const double *b = self->anchor_body + 3 * i;
                s.anchors[3 * i + k] = (R[k][0] * b[0] + R[k][1] * b[1] + R[k][2] * b[2]) + s.lp[k];
            }
        }
        for (int i = 0; i < NAGENTS; i++) {
            double cable[3];
            for (int k = 0; k < 3; k++) cable[k] = s.p[3 * i + k] - s.anchors[3 * i + k];
            double length = sqrt(cable[0] * cable[0] + cable[1] * cable[1] + cable[2] * cable[2]);
            double stretch = length - self->cable_rest_length[i];
            double pull = self->cable_stiffness[i] * (stretch < 0.0 ? 0.0 : stretch);
            for (int k = 0; k < 3; k++) s.f[3 * i + k] = cable[k] * (pull / length);
        }
        Outcome o;
        if (evaluate_state(self, 0, &s, all_commands + 6 * r, &o)) goto done;
        int terminated = o.reason >= 0;
        for (int i = 0; i < NAGENTS; i++) {
            write_observation(self, i, &s, terminated, (float *)PyArray_GETPTR2((PyArrayObject *)obs[i], r, 0));
            ((double *)PyArray_DATA((PyArrayObject *)rewards[i]))[r] = o.rewards[i];
            ((double *)PyArray_DATA((PyArrayObject *)tension[i]))[r] = o.tensions[i];
            ((double *)PyArray_DATA((PyArrayObject *)thrust[i]))[r] = o.thrusts[i];
            ((double *)PyArray_DATA((PyArrayObject *)effort[i]))[r] = o.efforts[i];
            ((double *)PyArray_DATA((PyArrayObject *)band[i]))[r] = o.bands[i];
        }
        shared_data[POS][r] = o.position_error;
        shared_data[ATT][r] = o.attitude_error;
        shared_data[PITCH_YAW][r] = o.pitch_yaw;
        shared_data[INTERNAL][r] = o.internal;
        shared_data[STORAGE][r] = o.V;
        success_data[r] = (npy_bool)o.success;
        code_data[r] = terminated ? o.reason + 1 : 0;  /* TERMINATION_REASONS: "none" first */
    }
    observations = PyList_New(NAGENTS);
    reward_list = PyList_New(NAGENTS);
    infos = PyList_New(NAGENTS);
    if (observations == NULL || reward_list == NULL || infos == NULL) goto done;
    PyObject *shared_values[NSHARED] = {shared[POS], shared[ATT], shared[POS], shared[ATT], shared[PITCH_YAW],
                                        shared[INTERNAL], shared[STORAGE], success, time_obj, codes};
    for (int i = 0; i < NAGENTS; i++) {
        Py_INCREF(obs[i]);
        PyList_SET_ITEM(observations, i, obs[i]);
        Py_INCREF(rewards[i]);
        PyList_SET_ITEM(reward_list, i, rewards[i]);
        PyObject *info = PyDict_New();
        if (info == NULL) goto done;
        PyList_SET_ITEM(infos, i, info);
        for (int k = 0; k < NSHARED; k++)
            if (PyDict_SetItem(info, self->batch_shared_keys[k], shared_values[k])) goto done;
        /* reward_term_*: position_error, attitude_error, effort, [tension_band], [storage] */
        if (PyDict_SetItem(info, self->agent_keys[0], tension[i]) || PyDict_SetItem(info, self->agent_keys[1], thrust[i])
                || PyDict_SetItem(info, self->batch_term_keys[0], shared[POS])
                || PyDict_SetItem(info, self->batch_term_keys[1], shared[ATT])
                || PyDict_SetItem(info, self->batch_term_keys[2], effort[i])
                || (self->w_band != 0.0 && PyDict_SetItem(info, self->batch_term_keys[4], band[i]))
                || (self->w_storage != 0.0 && PyDict_SetItem(info, self->batch_term_keys[5], shared[STORAGE])))
            goto done;
    }
    result = PyTuple_Pack(4, observations, reward_list, codes, infos);
done:
    for (int i = 0; i < NAGENTS; i++) {
        Py_XDECREF(obs[i]);
        Py_XDECREF(rewards[i]);
        Py_XDECREF(tension[i]);
        Py_XDECREF(thrust[i]);
        Py_XDECREF(effort[i]);
        Py_XDECREF(band[i]);
    }
    for (int k = 0; k < SHARED_DOUBLES; k++) Py_XDECREF(shared[k]);
    Py_XDECREF(success);
    Py_XDECREF(codes);
    Py_XDECREF(observations);
    Py_XDECREF(reward_list);
    Py_XDECREF(infos);
    return result;
}

static PyMethodDef kernel_methods[] = {
    {"write_actions", (PyCFunction)kernel_write_actions, METH_O,
     "write_actions(actions) -> bool: clip a dict of the two agents' finite float (3,) arrays into ctrl and keep "
     "them as the step's commands; False (nothing written) for any other input."},
    {"set_partner", (PyCFunction)kernel_set_partner, METH_VARARGS,
     "set_partner(agent_index, inverse_inertia, damping, stiffness, scale, starts): the scripted "
     "partner's diagonal admittance law (damping is -B_A), for write_scripted."},
    {"write_scripted", (PyCFunction)(void (*)(void))kernel_write_scripted, METH_FASTCALL,
     "write_scripted(action, partner_observation) -> int: the learner's action and the scripted partner's into "
     "ctrl; 1 if the partner's action saturated, 0 if not, -1 (nothing written) without a partner or for other "
     "inputs."},
    {"set_plant", (PyCFunction)kernel_set_plant, METH_VARARGS,
     "set_plant(load_mass, load_inertia, inverse_stiffness): the episode's plant for the storage function V."},
    {"finish", (PyCFunction)(void (*)(void))kernel_finish, METH_FASTCALL,
     "finish(steps, time, data_time, max_episode_steps) -> (observations, rewards, terminations, truncations, "
     "infos, done) after the physics ran, or None when the state diverged."},
    {"finish_batch", (PyCFunction)(void (*)(void))kernel_finish_batch, METH_FASTCALL,
     "finish_batch(states, qpos_start, qvel_start, commands, time) -> (observations, rewards, codes, infos) of N "
     "copies of the batched env, as arrays."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject StepKernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "cable_comanip_env.task._step_kernel.StepKernel",
    .tp_doc = "The env's per-step task work in C (see cable_comanip_env.task.step_kernel).",
    .tp_basicsize = sizeof(StepKernel),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)kernel_init,
    .tp_dealloc = (destructor)kernel_dealloc,
    .tp_methods = kernel_methods,
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_step_kernel",
    .m_doc = "The env's per-step task work in C.",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__step_kernel(void) {
    import_array();
    if (PyType_Ready(&StepKernelType) < 0) return NULL;
    PyObject *module = PyModule_Create(&kernel_module);
    if (module == NULL) return NULL;
    Py_INCREF(&StepKernelType);
    if (PyModule_AddObject(module, "StepKernel", (PyObject *)&StepKernelType) < 0) {
        Py_DECREF(&StepKernelType);
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
