"""Batches on Dask distributed: ``dotpuzzle batch --scheduler local|tcp://HOST:PORT``.

Each job goes to a Dask worker as one task that carries the photo's bytes and the job's
options, never a path the worker may not see, and comes back as the PDF and sidecar bytes;
the client writes them atomically into the outdir as they arrive (:func:`~.pool.run_on`, the
same code the process pool runs), so a shared filesystem is not needed and a worker never
writes into the user's folder. At most a few tasks per worker thread are in flight at once:
the photos are read when their task is sent, and the results are written and dropped as they
come back. A worker that dies during a task has it rerun on another worker by the scheduler
(and a task that raises is retried :data:`RETRIES` times); a task that fails again is reported
as that puzzle's failure.

Dask is an optional extra: ``pip install 'dotpuzzle[dask]'``.

>>> from dotpuzzle.batch import collect_jobs, make_batch
>>> report = make_batch(collect_jobs(["photos/"]), "out", scheduler="local")
>>> report = make_batch(jobs, "out", scheduler="tcp://10.0.0.5:8786")
"""
from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import signal
import threading

from ..errors import UsageError

#: The modules of the ``dask`` extra.
NEEDS = ("dask", "distributed")
INSTALL_HINT = "needs Dask: pip install 'dotpuzzle[dask]'"
#: How many times a task that raised is run again (a worker dying is the scheduler's
#: ``allowed-failures`` instead: a task on a worker that died is always rerun elsewhere).
RETRIES = 1
#: How many times a task of a local cluster may be on a worker that dies before it is failed.
ALLOWED_FAILURES = 1
#: Tasks in flight per worker thread: enough to keep every worker busy while results travel.
IN_FLIGHT = 2
CONNECT_TIMEOUT = "10s"


def missing() -> list[str]:
    """The modules of the ``dask`` extra that are not installed."""
    return [m for m in NEEDS if importlib.util.find_spec(m) is None]


def check_scheduler(scheduler):
    """Refuse a scheduler that cannot be used, before any work.

    Raises
    ------
    UsageError
        ``param="scheduler"``: Dask is not installed (the message says how to install it),
        or the address is empty.
    """
    if missing():
        raise UsageError(INSTALL_HINT, param="scheduler", value=scheduler)
    if not str(scheduler or "").strip():
        raise UsageError("expected local or an address such as tcp://HOST:8786",
                         param="scheduler", value=scheduler)


@contextlib.contextmanager
def _sigint_ignored():
    """Ctrl-C ignored while worker processes start, so that they inherit it: Ctrl-C then
    stops the client, which closes its cluster, instead of every worker printing a
    traceback of its own."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


def worker_env() -> dict:
    """The environment of a local cluster's workers: the engine's image kernels on one thread
    each, as the workers are one per core (unless ``DOTPUZZLE_THREADS`` or
    ``NUMBA_NUM_THREADS`` is set already; image/rows.py).

    On 2 cores, 2 workers whose kernels each took a thread per core spent 3.2 s of CPU per
    puzzle (the threads spinning against each other), against 2.3 s on one thread each
    (docs/benchmarks.md, section 13). The bytes are the same: the kernels' threads share out
    rows of pixels, each pixel computed on its own.
    """
    from ..image.rows import THREADS_ENV
    chosen = any(os.environ.get(name, "").strip().isdigit() for name in THREADS_ENV)
    return {} if chosen else {THREADS_ENV[0]: "1"}


def _local_cluster(workers):
    """A LocalCluster of ``workers`` single-threaded processes (a dashboard on a free port)."""
    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}), \
            _sigint_ignored():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.ERROR,
                            env=worker_env())


@contextlib.contextmanager
def connect(scheduler="local", workers=None):
    """A Dask client of ``scheduler``, closed (with its local cluster) on leaving.

    Parameters
    ----------
    scheduler : str
        ``local``: a :class:`distributed.LocalCluster` started here, of ``workers``
        single-threaded worker processes (default one per CPU; see :func:`worker_env`).
        Else the address of a running scheduler, ``tcp://HOST:PORT``.
    workers : int, optional

    Raises
    ------
    UsageError
        ``param="scheduler"``: Dask is missing, or the scheduler cannot be reached.
    """
    check_scheduler(scheduler)
    from distributed import Client
    if str(scheduler).strip().lower() == "local":
        with _local_cluster(workers or os.cpu_count() or 1) as cluster, Client(cluster) as c:
            yield c
        return
    try:
        client = Client(str(scheduler).strip(), timeout=CONNECT_TIMEOUT)
    except (OSError, ValueError, TypeError) as e:
        raise UsageError(f"cannot reach the scheduler ({e})", param="scheduler",
                         value=scheduler) from None
    with client:
        yield client


def dashboard(client) -> str | None:
    """The address of the cluster's dashboard, or None when it has none (Bokeh missing)."""
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - only a nicety
        return None
    if "dashboard" not in services:
        return None
    if client.cluster is not None and importlib.util.find_spec("bokeh") is None:
        return None         # a local dashboard without Bokeh only says to install it
    return client.dashboard_link


def in_flight(client) -> int:
    """How many tasks to keep sent at once: :data:`IN_FLIGHT` per worker thread now (workers
    may join during a batch), at least 4."""
    return max(4, IN_FLIGHT * sum(client.nthreads().values()))


def run_dask(client, jobs, outdir, force=False, done=None):
    """Make every job on the Dask cluster of ``client``; outcomes per job, in jobs' order.

    Parameters
    ----------
    client : distributed.Client
    jobs : list of Job
    outdir : str
        Where the client writes each result (the workers never see it).
    force : bool
    done : callable, optional
        ``done(outcomes)`` with each job's outcomes as it finishes.

    Returns
    -------
    list of list of Outcome
        A task whose worker died more often than the scheduler allows (``KilledWorker``)
        fails its puzzles with that reason; the others go on.
    """
    import dask

    from .pool import run_on

    executor = client.get_executor(pure=False, retries=RETRIES)
    # a photo's bytes travel in its task: a large one is expected, not a mistake to warn of
    with dask.config.set({"distributed.admin.large-graph-warning-threshold": "1GiB"}):
        return run_on(executor, jobs, outdir, force, done, window=lambda: in_flight(client))


def run_batch(jobs, outdir, scheduler=None, client=None, workers=None, force=False,
              progress=None, on_client=None):
    """:func:`run_dask` on ``client``, or on a client of ``scheduler`` (:func:`connect`).

    Parameters
    ----------
    jobs : list of Job
    outdir : str
    scheduler : str, optional
        ``local`` or an address, when no ``client`` is given.
    client : distributed.Client, optional
        Used as it is and left open.
    workers : int, optional
        A local cluster's worker processes (default one per CPU, at most one per job).
    force : bool
    progress : callable, optional
        ``progress(outcome, done, total)`` as each puzzle is made, skipped or fails.
    on_client : callable, optional
        ``on_client(client)`` once connected, before any task is sent.

    Returns
    -------
    list of Outcome
        One per puzzle, in the jobs' order.
    """
    from .pool import counted
    n = min(workers or os.cpu_count() or 1, max(1, len(jobs)))
    with contextlib.nullcontext(client) if client is not None else connect(scheduler, n) as c:
        os.makedirs(outdir, exist_ok=True)          # once connected: a bad address makes none
        if on_client is not None:
            on_client(c)
        outcomes = run_dask(c, jobs, outdir, force, counted(jobs, progress))
    return [o for outs in outcomes for o in outs]
