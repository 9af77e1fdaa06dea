/* The quadrotor's inner loop in C: the compiled twin of QuadrotorRobot.inner_loop.
 *
 * One substep of Lee's geometric controller for every robot (see quadrotor.py's module docstring):
 * the desired force from the reference and the cable's pull, the collective thrust along body z,
 * the attitude error for a desired attitude of yaw 0, the torques, and the reference advanced by
 * one physics step. The same double operations in the same order as the Python code (compiled with
 * -ffp-contract=off: no fused multiply-add; sqrt is libm's, which math.sqrt calls), so the controls
 * and the references are the Python path's bit for bit (tests/test_quadrotor.py). Where the desired
 * force vanishes or points along e1 (the Python code's general path), LeeLoop.run declines and
 * changes nothing: the Python code runs that substep.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>

#define MAX_ROBOTS 8
#define PLAN_SIZE 24  /* QuadrotorRobot._plan: 11 addresses, then 13 constants */

typedef struct {
    PyObject_HEAD
    PyObject *arrays[5];  /* qpos, qvel, xmat (the robots' rows, flat), qfrc_spring, ctrl */
    double *qpos, *qvel, *xmat, *spring, *ctrl;
    Py_ssize_t sizes[5];
    Py_ssize_t ctrl_start;
    int robots;
    Py_ssize_t address[MAX_ROBOTS][11];  /* q0 q1 q2 d0 .. d5 x0 x9 */
    double constant[MAX_ROBOTS][13];     /* m k_x k_v kr1 kr2 kr3 kw1 kw2 kw3 c1 c2 c3 t_max */
    double h, g, tiny;
} LeeLoop;

static void loop_dealloc(LeeLoop *self) {
    for (int i = 0; i < 5; i++) Py_XDECREF(self->arrays[i]);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* LeeLoop(plan, qpos, qvel, xmat, qfrc_spring, ctrl, ctrl_start, timestep, gravity, tiny) */
static int loop_init(LeeLoop *self, PyObject *args, PyObject *kwds) {
    PyObject *plan, *arrays[5];
    Py_ssize_t ctrl_start;
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "LeeLoop takes no keyword arguments");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "OOOOOOnddd:LeeLoop", &plan, &arrays[0], &arrays[1], &arrays[2], &arrays[3],
                          &arrays[4], &ctrl_start, &self->h, &self->g, &self->tiny))
        return -1;
    for (int i = 0; i < 5; i++) {
        PyArrayObject *array = (PyArrayObject *)arrays[i];
        if (!PyArray_Check(arrays[i]) || PyArray_TYPE(array) != NPY_FLOAT64 || PyArray_NDIM(array) != 1
                || !PyArray_IS_C_CONTIGUOUS(array)) {
            PyErr_SetString(PyExc_ValueError, "LeeLoop: the MuJoCo arrays must be one-dimensional contiguous float64");
            return -1;
        }
        Py_INCREF(arrays[i]);
        Py_XSETREF(self->arrays[i], arrays[i]);
        self->sizes[i] = PyArray_SIZE(array);
    }
    self->qpos = PyArray_DATA((PyArrayObject *)arrays[0]);
    self->qvel = PyArray_DATA((PyArrayObject *)arrays[1]);
    self->xmat = PyArray_DATA((PyArrayObject *)arrays[2]);
    self->spring = PyArray_DATA((PyArrayObject *)arrays[3]);
    self->ctrl = PyArray_DATA((PyArrayObject *)arrays[4]);
    PyObject *rows = PySequence_Fast(plan, "plan must be a sequence of per-robot tuples");
    if (rows == NULL) return -1;
    Py_ssize_t robots = PySequence_Fast_GET_SIZE(rows);
    if (robots < 1 || robots > MAX_ROBOTS || ctrl_start < 0 || ctrl_start + 4 * robots > self->sizes[4]) {
        PyErr_SetString(PyExc_ValueError, "LeeLoop: bad robot count or ctrl address");
        Py_DECREF(rows);
        return -1;
    }
    self->robots = (int)robots;
    self->ctrl_start = ctrl_start;
    for (Py_ssize_t r = 0; r < robots; r++) {
        PyObject *row = PySequence_Fast(PySequence_Fast_GET_ITEM(rows, r), "plan rows must be sequences");
        if (row == NULL || PySequence_Fast_GET_SIZE(row) != PLAN_SIZE) {
            if (row != NULL) PyErr_SetString(PyExc_ValueError, "LeeLoop: a plan row has 24 entries");
            Py_XDECREF(row);
            Py_DECREF(rows);
            return -1;
        }
        for (int k = 0; k < 11; k++) {
            self->address[r][k] = PyNumber_AsSsize_t(PySequence_Fast_GET_ITEM(row, k), PyExc_OverflowError);
        }
        for (int k = 0; k < 13; k++) self->constant[r][k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(row, 11 + k));
        Py_DECREF(row);
        if (PyErr_Occurred()) {
            Py_DECREF(rows);
            return -1;
        }
        const Py_ssize_t *a = self->address[r];
        int inside = a[9] >= 0 && a[9] + 9 <= self->sizes[2];
        for (int k = 0; k < 3; k++) inside = inside && a[k] >= 0 && a[k] < self->sizes[0];
        for (int k = 3; k < 9; k++) inside = inside && a[k] >= 0 && a[k] < self->sizes[1] && a[k] < self->sizes[3];
        if (!inside) {
            PyErr_SetString(PyExc_ValueError, "LeeLoop: an address lies outside its MuJoCo array");
            Py_DECREF(rows);
            return -1;
        }
    }
    Py_DECREF(rows);
    return 0;
}

static int read_floats(PyObject *sequence, double *out, Py_ssize_t n) {
    if (!(PyList_CheckExact(sequence) || PyTuple_CheckExact(sequence)) || PySequence_Fast_GET_SIZE(sequence) != n) {
        PyErr_SetString(PyExc_ValueError, "LeeLoop.run: commands are 3-tuples and references 6-lists of floats");
        return -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        out[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(sequence, k));
        if (out[k] == -1.0 && PyErr_Occurred()) return -1;
    }
    return 0;
}

/* run(commands, references) -> bool: one substep for every robot (QuadrotorRobot.inner_loop):
 * commands [(ux, uy, uz)] [m/s^2] and references [[p_ref, v_ref]] (updated in place), ctrl written.
 * False, with nothing changed, where the Python code's general attitude path is needed. */
static PyObject *loop_run(LeeLoop *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2 || !PyList_CheckExact(args[0]) || !PyList_CheckExact(args[1])
            || PyList_GET_SIZE(args[0]) != self->robots || PyList_GET_SIZE(args[1]) != self->robots) {
        PyErr_SetString(PyExc_TypeError, "run(commands, references): one entry per robot in each list");
        return NULL;
    }
    double out[MAX_ROBOTS][4], next[MAX_ROBOTS][6];
    const double *q = self->qpos, *v = self->qvel, *xm = self->xmat, *s = self->spring;
    const double h = self->h, g = self->g;
    for (int r = 0; r < self->robots; r++) {
        double u[3], ref[6];
        if (read_floats(PyList_GET_ITEM(args[0], r), u, 3) || read_floats(PyList_GET_ITEM(args[1], r), ref, 6))
            return NULL;
        const Py_ssize_t *a = self->address[r];
        const double *c = self->constant[r];
        double m = c[0], k_x = c[1], k_v = c[2], kr1 = c[3], kr2 = c[4], kr3 = c[5];
        double kw1 = c[6], kw2 = c[7], kw3 = c[8], c1 = c[9], c2 = c[10], c3 = c[11], t_max = c[12];
        double ux = u[0], uy = u[1], uz = u[2];
        double rpx = ref[0], rpy = ref[1], rpz = ref[2], rvx = ref[3], rvy = ref[4], rvz = ref[5];
        /* desired force: feedforward, reference tracking, and the cable's pull (s) cancelled */
        double fx = m * ux + k_x * (rpx - q[a[0]]) + k_v * (rvx - v[a[3]]) - s[a[3]];
        double fy = m * uy + k_x * (rpy - q[a[1]]) + k_v * (rvy - v[a[4]]) - s[a[4]];
        double fz = m * (uz + g) + k_x * (rpz - q[a[2]]) + k_v * (rvz - v[a[5]]) - s[a[5]];
        const double *R = xm + a[9];
        double r00 = R[0], r01 = R[1], r02 = R[2], r10 = R[3], r11 = R[4], r12 = R[5], r20 = R[6], r21 = R[7],
               r22 = R[8];
        double thrust = fx * r02 + fy * r12 + fz * r22;
        thrust = thrust < 0.0 ? 0.0 : thrust > t_max ? t_max : thrust;
        double norm = sqrt(fx * fx + fy * fy + fz * fz);
        double n = 0.0, x = 0.0, y = 0.0, z = 0.0;
        if (norm > self->tiny) {
            double inv = 1.0 / norm;
            x = fx * inv;
            y = fy * inv;
            z = fz * inv;
            n = sqrt(y * y + z * z);
        }
        if (!(n > self->tiny)) Py_RETURN_FALSE;  /* the general path: Python's */
        double inv = 1.0 / n;
        double yz2 = (y * r12 + z * r22) * inv, yz1 = (y * r11 + z * r21) * inv;
        double e1 = x * r01 + y * r11 + z * r21 - (z * r12 - y * r22) * inv;
        double e2 = n * r02 - x * yz2 - x * r00 - y * r10 - z * r20;
        double e3 = (z * r10 - y * r20) * inv - n * r01 + x * yz1;
        double w1 = v[a[6]], w2 = v[a[7]], w3 = v[a[8]];
        out[r][0] = thrust;
        out[r][1] = kw1 * w1 - kr1 * e1 + c1 * w2 * w3;
        out[r][2] = kw2 * w2 - kr2 * e2 + c2 * w3 * w1;
        out[r][3] = kw3 * w3 - kr3 * e3 + c3 * w1 * w2;
        /* the reference advanced as MuJoCo advances the ideal robot (semi-implicit Euler) */
        rvx += h * ux;
        rvy += h * uy;
        rvz += h * uz;
        double advanced[6] = {rpx + h * rvx, rpy + h * rvy, rpz + h * rvz, rvx, rvy, rvz};
        for (int k = 0; k < 6; k++) next[r][k] = advanced[k];
    }
    /* every robot is computed: write the new floats first, so that an allocation failure leaves
     * the references as they were, then the controls */
    PyObject *values[MAX_ROBOTS][6];
    for (int r = 0; r < self->robots; r++)
        for (int k = 0; k < 6; k++) {
            values[r][k] = PyFloat_FromDouble(next[r][k]);
            if (values[r][k] == NULL) {
                for (int i = 0; i <= r; i++)
                    for (int j = 0; j < (i == r ? k : 6); j++) Py_DECREF(values[i][j]);
                return NULL;
            }
        }
    for (int r = 0; r < self->robots; r++) {
        PyObject *ref = PyList_GET_ITEM(args[1], r);
        for (int k = 0; k < 6; k++) PyList_SetItem(ref, k, values[r][k]);  /* steals */
        for (int k = 0; k < 4; k++) self->ctrl[self->ctrl_start + 4 * r + k] = out[r][k];
    }
    Py_RETURN_TRUE;
}

static PyMethodDef loop_methods[] = {
    {"run", (PyCFunction)(void (*)(void))loop_run, METH_FASTCALL,
     "run(commands, references) -> bool: one substep of every robot's inner loop (ctrl written, references "
     "advanced in place); False, with nothing changed, where the Python code's general path is needed."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject LeeLoopType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "cable_comanip_env.sim.robots._lee_loop.LeeLoop",
    .tp_doc = "The quadrotor's inner loop in C (see cable_comanip_env.sim.robots.quadrotor).",
    .tp_basicsize = sizeof(LeeLoop),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)loop_init,
    .tp_dealloc = (destructor)loop_dealloc,
    .tp_methods = loop_methods,
};

static struct PyModuleDef loop_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_lee_loop",
    .m_doc = "The quadrotor's inner loop in C.",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__lee_loop(void) {
    import_array();
    if (PyType_Ready(&LeeLoopType) < 0) return NULL;
    PyObject *module = PyModule_Create(&loop_module);
    if (module == NULL) return NULL;
    Py_INCREF(&LeeLoopType);
    if (PyModule_AddObject(module, "LeeLoop", (PyObject *)&LeeLoopType) < 0) {
        Py_DECREF(&LeeLoopType);
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
