"""Whether offscreen GL works here: the frame tests' skip condition (tests/test_rendering.py, test_clients.py).

``MUJOCO_GL=egl`` is set (conftest.py) before mujoco is imported; where no GL context can be made
(no EGL/OSMesa library, no device), the tests that draw frames skip with the reason.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import pytest  # noqa: E402

import cable_comanip_env  # noqa: E402


def _gl_available() -> str:
    """'' if an offscreen GL context can be made here, else why not."""
    try:
        env = cable_comanip_env.parallel_env()
        renderer = mujoco.Renderer(env.physics.model, 32, 32)
        renderer.close()
        return ""
    except Exception as error:  # no EGL/OSMesa library, no device
        return f"no offscreen GL ({type(error).__name__}: {str(error)[:120]})"


#: Why no frame can be drawn here ('' if one can).
NO_GL = _gl_available()
#: Skips a test that draws frames where no offscreen GL context can be made.
needs_gl = pytest.mark.skipif(bool(NO_GL), reason=NO_GL or "GL available")
