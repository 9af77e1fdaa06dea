"""Per-copy compiled work over a batch's rows, on two threads when the batch has two.

MuJoCo's ``Batch.step`` runs the copies on the batch's threads; what follows it in a step (the
read-outs and the task's kernels, compiled with ``nogil=True``) is per copy too, but ran on one
thread, so at 2 threads it was the largest part of the batched env's overhead (0.9 ms of 1.3 ms a
step at 256 copies, N = 6). :class:`RowSplitter` runs ``work(start, stop)`` on the first half of
the rows in one worker thread and on the second half in the calling thread, then returns. The
halves are disjoint row ranges of the same arrays and each row's numbers depend on that row
alone, so the result is bit for bit the one-thread result (a test). Handing work to a thread has a
fixed cost (:data:`MIN_SPLIT_ROWS`), so only large batches are split.

The worker is a ``ThreadPoolExecutor`` of one thread, made on first use and again in a forked
child (a thread does not survive ``fork``; the pool it leaves behind would never run the work).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Optional

#: Split only from this many rows on. On the 2-core machines of docs/benchmarks.md a worker picks
#: the work up ~140 µs after a ``Batch.step`` (median; 76 µs for the whole hand-over when idle), and
#: the work itself runs ~3x slower than warm right after a batch step: at 256 copies (N = 6) the
#: split saved nothing measurable, at 1024 copies (N = 2) 1.5-2 % of the step.
MIN_SPLIT_ROWS = 512


class RowSplitter:
    """Run per-row work over ``rows`` rows on ``threads`` threads (1 or 2).

    Args:
        threads: the threads to use (more than 2 are treated as 2: the machines this is tuned on
            have two cores, and MuJoCo's own threads are idle between steps).
        min_rows: split only from this many rows on (:data:`MIN_SPLIT_ROWS`).
    """

    def __init__(self, threads: int, min_rows: int = MIN_SPLIT_ROWS) -> None:
        self.threads = 2 if threads >= 2 else 1
        self.min_rows = min_rows
        self._pool: Optional[ThreadPoolExecutor] = None
        self._pid = -1

    def splits(self, rows: int) -> bool:
        """Whether :meth:`run` splits `rows` rows over two threads (else it calls ``work(0, rows)``)."""
        return self.threads >= 2 and rows >= self.min_rows

    def run(self, work: Callable[[int, int], None], rows: int) -> None:
        """``work(0, rows)``, or ``work(0, h)`` on the worker and ``work(h, rows)`` here (``h = rows // 2``).

        Raises:
            whatever `work` raises (the worker's exception after the caller's half finished).
        """
        if not self.splits(rows):
            work(0, rows)
            return
        half = rows // 2
        future = self._worker().submit(work, 0, half)
        try:
            work(half, rows)
        finally:
            future.result()

    def close(self) -> None:
        """Stop the worker thread (a later :meth:`run` starts a new one)."""
        if self._pool is not None and self._pid == os.getpid():
            self._pool.shutdown(wait=True)
        self._pool = None

    def _worker(self) -> ThreadPoolExecutor:
        if self._pool is None or self._pid != os.getpid():
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cable-comanip-rows")
            self._pid = os.getpid()
        return self._pool
