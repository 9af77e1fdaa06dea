"""The switch of the compiled hot paths (the step kernel, the quadrotor's inner loop).

The package's C extensions (``task/_step_kernel.c``, ``sim/robots/_lee_loop.c``) are compiled twins
of Python code that stays the specification: they give the same numbers bit for bit and only run
faster. Setting :data:`PURE_PYTHON_VARIABLE` to a value other than ``0`` in the environment makes
every env built afterwards run the Python code (comparisons, debugging).
"""

from __future__ import annotations

import os

#: Set to 1 to run the Python paths even where the C extensions are built.
PURE_PYTHON_VARIABLE = "CABLE_COMANIP_PURE_PYTHON"


def compiled_paths_allowed() -> bool:
    """False when :data:`PURE_PYTHON_VARIABLE` asks for the Python paths (read at every call)."""
    return os.environ.get(PURE_PYTHON_VARIABLE, "") in ("", "0")
