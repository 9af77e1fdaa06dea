"""Offscreen rendering in forked processes: a clear error instead of a hang.

A process that has rendered through EGL (``MUJOCO_GL=egl``) holds an initialised EGL display and
the GL driver's threads. A child forked from it (``gymnasium.vector.AsyncVectorEnv``'s default
``context="fork"`` on Linux, ``multiprocessing`` pools) inherits the display handle but not the
threads: its first GL context blocks forever inside the driver. Nothing can repair that in the
child, so :func:`check_gl_usable` (called before a renderer creates its GL context) raises a
``RuntimeError`` saying what to do: start the workers with ``context="spawn"`` (or
``"forkserver"``), or create them before the parent's first ``render()``. Children forked from
a process that never rendered are not affected and render normally.
"""

from __future__ import annotations

import os
import sys

#: True in a process forked from one that had initialised offscreen GL (set after the fork).
_inherited_gl = False
#: True once this process has created a GL context (:func:`mark_gl_used`).
_gl_used = False


def gl_initialized() -> bool:
    """Whether this process has initialised offscreen GL (an EGL display, or a renderer of ours)."""
    egl = sys.modules.get("mujoco.egl")
    return _gl_used or (egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None)


def mark_gl_used() -> None:
    """Record that this process created a GL context (covers every ``MUJOCO_GL`` backend)."""
    global _gl_used
    _gl_used = True


def _after_fork_in_child() -> None:
    global _inherited_gl
    if gl_initialized():
        _inherited_gl = True


def check_gl_usable() -> None:
    """Raise before creating a GL context in a process that inherited GL state through fork.

    Raises:
        RuntimeError: this process was forked after its parent had rendered.
    """
    if _inherited_gl:
        raise RuntimeError(
            "render() in a process forked from one that had already rendered with OpenGL "
            f"(MUJOCO_GL={os.environ.get('MUJOCO_GL', 'unset')}): the inherited GL state would hang here. "
            "Start the workers in fresh interpreters, e.g. gymnasium.vector.AsyncVectorEnv(env_fns, "
            "context='spawn') (or 'forkserver'), or create them before the parent's first render()")


os.register_at_fork(after_in_child=_after_fork_in_child)
