"""One thread at a time in an env: a clear error instead of a crash.

An env owns one MuJoCo ``MjData`` (the batched env one ``mujoco.batch.Batch``), its generator
and its episode's bookkeeping; MuJoCo releases Python's GIL while it steps, so two threads
stepping one env at once write the same memory from C and can kill the process (SIGSEGV). An env
is therefore not thread-safe, and says so: its ``step``, ``reset`` and ``render`` run under the
env's :class:`ThreadGuard` (the :func:`guarded` decorator), a lock taken without blocking. A
second thread entering while the first is inside gets a ``RuntimeError`` at once (it never waits,
never deadlocks, and the first call is untouched); calls one after the other, from any threads,
run as usual. The cost on the normal path is one uncontended lock acquire and release per call.
"""

from __future__ import annotations

import functools
import threading
from typing import Any, Callable, Tuple, TypeVar


class ThreadGuard:
    """A non-blocking lock around an env's ``step``/``reset``/``render`` (``env._guard``).

    Args:
        owner: the env's name for the error message (e.g. ``"CableComanipEnv"``).

    A guard pickles and deep-copies as a new, free guard (a lock cannot be pickled; a copied env
    is a new env).
    """

    __slots__ = ("owner", "acquire", "release")

    def __init__(self, owner: str):
        self.owner = owner
        lock = threading.Lock()
        #: ``acquire(False)`` -> whether this call got the env; ``release()`` gives it back.
        self.acquire, self.release = lock.acquire, lock.release

    def busy(self) -> RuntimeError:
        """The error for a thread that found another one inside the env."""
        return RuntimeError(
            f"{self.owner} is not thread-safe: another thread is inside its step(), reset() or render(). "
            "Use one env per thread, or one batched env (cable_comanip_env.batched_env(n)) stepping all "
            "copies from a single thread")

    def __reduce__(self) -> Tuple[Any, Tuple[str]]:
        return ThreadGuard, (self.owner,)


Method = TypeVar("Method", bound=Callable[..., Any])


def guarded(method: Method) -> Method:
    """Run an env method under the env's :class:`ThreadGuard` (``self._guard``): a second thread
    entering while another is inside gets :meth:`ThreadGuard.busy`'s error at once."""

    @functools.wraps(method)
    def call(self: Any, *args: Any, **kwargs: Any) -> Any:
        guard = self._guard
        if not guard.acquire(False):
            raise guard.busy()
        try:
            return method(self, *args, **kwargs)
        finally:
            guard.release()

    return call  # type: ignore[return-value]
