"""The image kernels' rows shared out over threads.

Each kernel is a Cython function (``_lab.pyx``, ``_bilateral.pyx``, ``_fdog.pyx``, ...,
compiled with the package) that releases the GIL and works on a band of rows ``[y0, y1)``
(or of pixels); :func:`over_rows` runs it on one band per thread. Every pixel is computed on
its own, so the bytes do not depend on the thread count.

The filters (lab, bilateral, fdog) are built twice on x86-64, for any CPU (SSE2) and for CPUs
with AVX2 (setup.py): :func:`kernels` picks the build this CPU can run. Neither uses FMA or
fast-math, so both give the same bits.

Why not OpenMP (``prange``): it needs the compiler's OpenMP runtime at build time (clang on
macOS has none by default) and GNU OpenMP's threads spin while they wait for each other, which
on a loaded machine costs CPU time for nothing (docs/benchmarks.md, sections 13 and 14).
"""
from __future__ import annotations

import importlib
import os
import threading


#: The environment variables that set the kernels' thread count, the first one set winning:
#: ours, and numba's name, which users and scripts set when these kernels were numba's
THREADS_ENV = ("DOTPUZZLE_THREADS", "NUMBA_NUM_THREADS")


def thread_count() -> int:
    """How many threads the kernels use: ``DOTPUZZLE_THREADS`` if set (or, failing it,
    ``NUMBA_NUM_THREADS``), else one per core this process may run on."""
    for name in THREADS_ENV:
        value = os.environ.get(name, "").strip()
        if value.isdigit():
            return max(1, int(value))
    return usable_cores()


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                  # no sched_getaffinity (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def _has_avx2() -> bool:
    try:                                    # numpy's own run-time dispatch table
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:                     # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__
    return bool(__cpu_features__.get("AVX2"))


def kernels(name: str):
    """The compiled module ``dotpuzzle.image.<name>``, or its AVX2 build ``<name>_avx2`` where
    it was built and this CPU has AVX2."""
    if _has_avx2():
        try:
            return importlib.import_module(f"{__package__}.{name}_avx2")
        except ImportError:                 # built without it (not x86-64)
            pass
    return importlib.import_module(f"{__package__}.{name}")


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
