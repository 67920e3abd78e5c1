"""The image kernels' rows shared out over threads.

Each kernel is a Cython function (``_lab.pyx``, ``_bilateral.pyx``, ``_fdog.pyx``, ...,
compiled with the package) that releases the GIL and works on a band of rows ``[y0, y1)``
(or of pixels); :func:`over_rows` runs it on one band per thread. Every pixel is computed on
its own, so the bytes do not depend on the thread count.

The filters (lab, bilateral, fdog) are built twice on x86-64, for any CPU (SSE2) and for CPUs
with AVX2 (setup.py): :func:`kernels` picks the build this CPU can run. Neither uses FMA or
fast-math, so both give the same bits.

How many cores are free (:func:`free_cores`, for the subject model's session): on Linux the
busy share of this process's CPUs in /proc/stat over a window the process spends anyway (from
the import of this module, or the start of the latest ``make``, to the question), less this
process's own CPU time over it; elsewhere the 1-minute load average. The load average counts
what waits on the disk and kernel threads in uninterruptible sleep (an idle machine here
reads 0.8-1.0, top 100% idle): a poor measure of the CPU others use.

Why not OpenMP (``prange``): it needs the compiler's OpenMP runtime at build time (clang on
macOS has none by default) and GNU OpenMP's threads spin while they wait for each other, which
on a loaded machine costs CPU time for nothing (docs/benchmarks.md, sections 13 and 14).
"""
from __future__ import annotations

import importlib
import os
import threading
import time


#: The environment variables that set the kernels' thread count, the first one set winning:
#: ours, and numba's name, which users and scripts set when these kernels were numba's
THREADS_ENV = ("DOTPUZZLE_THREADS", "NUMBA_NUM_THREADS")


def thread_count() -> int:
    """How many threads the kernels use: :func:`base_thread_count`, no more than
    :func:`share` allows the calling thread while the subject model runs beside it."""
    n = base_thread_count()
    cap = getattr(_CAP, "cell", None)
    return n if cap is None or cap[0] is None else max(1, min(n, cap[0]))


def base_thread_count() -> int:
    """``DOTPUZZLE_THREADS`` if set (or, failing it, ``NUMBA_NUM_THREADS``), else one per core
    this process may run on: the kernels' threads with no :func:`share` in force."""
    for name in THREADS_ENV:
        value = os.environ.get(name, "").strip()
        if value.isdigit():
            return max(1, int(value))
    return usable_cores()


# each thread's cap: a thread's make beside the model does not limit another thread's kernels
_CAP = threading.local()


def share(n: int | None):
    """At most ``n`` threads for the kernels the calling thread runs from now on (None: no
    limit again): ``make`` leaves the subject model's threads their cores while it runs
    beside the trace. Only the calling thread is limited (others' makes keep their own).

    Returns
    -------
    lift : callable
        Lifts this limit, from any thread (the subject's, once the model is done); a later
        :func:`share` on the calling thread is not lifted by it.
    """
    cell = _CAP.cell = [n]

    def lift():
        cell[0] = None
    return lift


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                  # no sched_getaffinity (macOS, Windows)
        return max(1, os.cpu_count() or 1)


#: The shortest window (seconds) over which /proc/stat's busy share is trusted: 10 of its
#: ticks (USER_HZ is 100) per CPU
MIN_WINDOW = 0.1


def _cpu_ticks():
    """(busy, all) clock ticks since boot of the CPUs this process may run on, summed, from
    /proc/stat's per-CPU lines (busy: user, nice, system, irq, softirq, steal; the rest idle
    and iowait; guest time is already in user); None where there is no /proc/stat."""
    try:
        with open("/proc/stat", "rb") as f:
            lines = f.read().splitlines()
        mine = os.sched_getaffinity(0)
    except (OSError, AttributeError):
        return None
    busy = total = 0
    for line in lines:
        name, _, rest = line.partition(b" ")
        if not (name.startswith(b"cpu") and name[3:].isdigit() and int(name[3:]) in mine):
            continue
        v = [int(x) for x in rest.split()[:8]] + [0] * 8
        b = v[0] + v[1] + v[2] + v[5] + v[6] + v[7]
        busy, total = busy + b, total + b + v[3] + v[4]
    return (busy, total) if total else None


def cpu_sample():
    """Now: (monotonic seconds, this process's CPU seconds, :func:`_cpu_ticks`)."""
    t = os.times()
    return time.monotonic(), t.user + t.system, _cpu_ticks()


def mark():
    """Start a window for :func:`free_cores` now (``make`` calls it as it starts)."""
    global _LATEST
    _LATEST = cpu_sample()


def _restart():
    # a forked child's CPU times start again from zero: its windows start at the fork
    global _IMPORTED, _LATEST
    _IMPORTED = _LATEST = cpu_sample()


_IMPORTED = _LATEST = cpu_sample()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_restart)


def used_elsewhere(since, now) -> float | None:
    """The cores of this process's CPUs that other processes kept busy between two
    :func:`cpu_sample` samples: the busy share of their ticks times their count, less this
    process's CPU seconds per second; None without /proc/stat or over less than
    :data:`MIN_WINDOW`."""
    (t0, c0, k0), (t1, c1, k1) = since, now
    if k0 is None or k1 is None or t1 - t0 < MIN_WINDOW or k1[1] <= k0[1]:
        return None
    cores = usable_cores()
    busy = cores * (k1[0] - k0[0]) / (k1[1] - k0[1])
    return max(0.0, busy - (c1 - c0) / (t1 - t0))


def free_cores() -> float:
    """The cores this process may run on that others leave free: :func:`usable_cores` less
    :func:`used_elsewhere` since the latest :func:`mark` (or, if that is younger than
    :data:`MIN_WINDOW`, since this module's import); where that cannot be measured (not
    Linux), less the 1-minute load average; without either, all of them."""
    now = cpu_sample()
    since = _LATEST if now[0] - _LATEST[0] >= MIN_WINDOW else _IMPORTED
    others = used_elsewhere(since, now)
    if others is None:
        try:
            others = os.getloadavg()[0]
        except (AttributeError, OSError):        # no load average (Windows)
            others = 0.0
    return usable_cores() - others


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
