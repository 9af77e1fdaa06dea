"""MuJoCo's stepping functions, callable from numba-compiled code.

The env's hot path is one compiled call per control step (physics substeps, read-outs and the
task's numbers): crossing from Python into MuJoCo and back into the compiled task at every
step costs more than the task's arithmetic. numba calls a C function by its symbol name
(``types.ExternalFunction``) once the library holding it is loaded into the process
(``llvmlite.binding.load_library_permanently``); the symbol is resolved when the compiled code is
linked, so numba's on-disk cache keeps working. The library is the one the ``mujoco`` package
itself loads (``libmujoco.so.<version>`` next to its modules), so both reach the same code.

The functions take the addresses of an ``MjModel`` and an ``MjData`` (their ``_address``
attribute, a C pointer as an integer). They are MuJoCo's own ``mj_step``, ``mj_step1`` and
``mj_step2``, bit for bit (a test compares :func:`substeps` with ``mujoco.mj_step``).

MuJoCo reports a diverging state through its warning counters and carries on (the env reads
them). A fatal MuJoCo error (``mju_error``: e.g. an exhausted arena) inside a compiled call would
end the process rather than raise ``mujoco.FatalError`` as the Python bindings do; the package's
scenes (a few bodies and tendons, few contacts) stay far from MuJoCo's default arena.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding
import mujoco
from numba import njit, types


def _library_path() -> str:
    """The MuJoCo shared library the ``mujoco`` package ships (Linux, macOS or Windows names)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in (f"libmujoco.so.{mujoco.__version__}", "libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    raise ImportError(f"cable_comanip_env: MuJoCo's shared library was not found in {folder} "  # pragma: no cover
                      f"(mujoco {mujoco.__version__}); reinstall it: pip install --force-reinstall mujoco")


#: The shared library the compiled code calls (the ``mujoco`` package's own).
LIBRARY = _library_path()
llvmlite.binding.load_library_permanently(LIBRARY)

_STEP_SIGNATURE = types.void(types.intp, types.intp)  # (const mjModel*, mjData*) as addresses
mj_step = types.ExternalFunction("mj_step", _STEP_SIGNATURE)
mj_step1 = types.ExternalFunction("mj_step1", _STEP_SIGNATURE)
mj_step2 = types.ExternalFunction("mj_step2", _STEP_SIGNATURE)


@njit(cache=True, nogil=True)
def substeps(model, data, nstep):
    """`nstep` physics substeps of the data at address `data` (model at `model`): ``mj_step2``
    (finishing the step whose position stage is current), ``mj_step`` ``nstep - 1`` times, then
    ``mj_step1`` on the final state, so every derived quantity (sites, tendons, spring forces,
    sensors) is that of the final state. The same computations as ``mj_step(nstep)`` followed by
    the next step's ``mj_step1``: no extra physics, the same numbers."""
    mj_step2(model, data)
    for _ in range(nstep - 1):
        mj_step(model, data)
    mj_step1(model, data)
