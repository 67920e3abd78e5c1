"""The image kernels' rows shared out over threads, in place of numba's ``parallel=True``.

Each kernel is a serial numba function, compiled with ``nogil=True``, that works on a band of
rows ``[y0, y1)`` (or of pixels); :func:`over_rows` runs it on one band per thread. Every
pixel is computed on its own as before, so the bytes do not depend on the thread count.

Why not ``prange``: a parallel kernel takes numba about 2.4 times as long to compile as the
same loop serial (the first ``make`` after an install compiles every kernel), and GNU
OpenMP's threads spin while they wait for each other, which on a loaded machine costs CPU
time for nothing (docs/benchmarks.md, sections 13 and 14). The thread count is numba's,
``NUMBA_NUM_THREADS`` (one per core unless set), as it was for the parallel kernels.
"""
from __future__ import annotations

import threading

import numba


def thread_count() -> int:
    """How many threads the kernels use: ``NUMBA_NUM_THREADS``, one per core by default."""
    return max(1, int(numba.config.NUMBA_NUM_THREADS))


def over_rows(kernel, n: int, *args) -> None:
    """``kernel(*args, start, stop)`` on equal bands of ``range(n)``, one band per thread.

    The calling thread takes the first band; the others run on short-lived threads (a
    thread costs some 0.1 ms to start, nothing next to a kernel, and none is left behind
    to break a later ``fork``).
    """
    count = min(thread_count(), max(n, 1))
    bounds = [n * k // count for k in range(count + 1)]
    if count == 1:
        kernel(*args, 0, n)
        return
    errors = []

    def band(k):
        try:
            kernel(*args, bounds[k], bounds[k + 1])
        except BaseException as e:  # raised in the caller's thread below
            errors.append(e)

    threads = [threading.Thread(target=band, args=(k,), daemon=True) for k in range(1, count)]
    for t in threads:
        t.start()
    band(0)
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
