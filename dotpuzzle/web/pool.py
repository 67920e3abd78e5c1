"""A bounded pool of engine processes for the web server.

Each worker is a process of its own that reads one job at a time from a pipe and answers with
its result. The pool admits at most ``workers + queue`` requests at once: one more is refused
(:class:`Busy`, answered 503 with Retry-After), so the server never holds an unbounded
backlog. A request asks for its place once its upload is in (read with a time limit), so a
slow client holds none while it sends. A job that runs longer than ``timeout`` seconds is
stopped by killing its worker, which is then replaced by a fresh one (:class:`Timeout`); a
worker that dies on its own (memory, a signal) is replaced too (:class:`WorkerLost`).

Workers are forked from a clean, single-threaded fork server with the engine already
imported, so a replacement is ready in a fraction of a second; each warms the engine's
compiled kernels on a tiny picture before its first job.
"""
from __future__ import annotations

import asyncio
import collections
import contextlib
import math
import multiprocessing
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor

#: The most workers ``dotpuzzle serve`` starts: each may use every core for its kernels.
MAX_WORKERS = 4


class Busy(Exception):
    """Every worker is busy and the queue is full: try again in ``retry_after`` seconds."""

    def __init__(self, retry_after: int):
        super().__init__(f"all workers are busy; try again in {retry_after} s")
        self.retry_after = retry_after


class Timeout(Exception):
    """A job ran past the pool's time limit; its worker was stopped and replaced."""


class WorkerLost(Exception):
    """A worker died during a job (out of memory, killed); it was replaced."""


class ClientGone(Exception):
    """The client left while its request waited for a worker: the job was not run."""


class JobError(Exception):
    """A job raised: ``kind`` is ``"usage"``, ``"input"`` or ``"internal"``.

    ``param`` names the option at fault (the API's name), when there is one.
    """

    def __init__(self, kind: str, message: str, param: str | None = None):
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.param = param


def default_workers() -> int:
    """The cores this process may use, at most :data:`MAX_WORKERS`."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(MAX_WORKERS, n))


def _worker_main(conn, warm: bool, models=()):
    """A worker's loop: ``(name, args, kwargs)`` in, ``("ok", result)`` or an error out;
    warm: the engine and the ``models``' sessions loaded before the first job."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the server stops its workers itself
    from ..errors import DotpuzzleError, InputError
    from . import work
    if warm:
        with contextlib.suppress(Exception):
            work.warm_up(models)
    while True:
        try:
            if not conn.poll(60):
                work.forget()                     # idle: drop drawings kept too long
                continue
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        name, args, kwargs = msg
        try:
            out = ("ok", work.JOBS[name](*args, **kwargs))
        except DotpuzzleError as e:
            kind = "input" if isinstance(e, InputError) else "usage"
            out = ("error", kind, work.say(e), e.param)
        except MemoryError:
            out = ("error", "internal", "the photo needs more memory than the server has",
                   None)
        except Exception as e:  # noqa: BLE001 - reported to the client as a 500
            out = ("error", "internal", f"{type(e).__name__}: {e}", None)
        try:
            conn.send(out)
        except (OSError, ValueError):
            return


class _Worker:
    def __init__(self, ctx, warm, models=()):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, warm, models), daemon=True,
                                name="dotpuzzle-worker")
        self.proc.start()
        child.close()

    @property
    def pid(self):
        return self.proc.pid

    def call(self, msg, timeout):
        """Send a job and wait for its answer (in a thread: this blocks)."""
        self.conn.send(msg)
        if not self.conn.poll(timeout):
            raise TimeoutError
        return self.conn.recv()

    def stop(self, kill=False):
        """Ask the worker to finish (or kill it) and wait for it to end."""
        if not kill:
            with contextlib.suppress(OSError, ValueError):
                self.conn.send(None)
            self.proc.join(2)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        with contextlib.suppress(OSError):
            self.conn.close()


class Ticket:
    """A request's place in the pool (see :meth:`Pool.admit`)."""

    def __init__(self, pool):
        self._pool = pool

    def release(self):
        if self._pool is not None:
            self._pool._admitted -= 1
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


class Pool:
    """``workers`` engine processes and room for ``queue`` waiting requests.

    Parameters
    ----------
    workers : int
        Worker processes (default: the cores, at most :data:`MAX_WORKERS`).
    queue : int, optional
        Requests that may wait for a worker beyond those being served (default 2 per worker).
    timeout : float
        Seconds one job may run before its worker is stopped and replaced.
    warm : bool
        Warm each worker's kernels on a tiny picture before its first job.
    models : tuple of SubjectModel
        The models besides the shipped one whose sessions each worker loads as it warms.
    """

    def __init__(self, workers: int | None = None, queue: int | None = None,
                 timeout: float = 60.0, warm: bool = True, models=()):
        self.size = max(1, int(workers or default_workers()))
        self.queue = 2 * self.size if queue is None else max(0, int(queue))
        self.timeout = float(timeout)
        self.warm = warm
        self.models = tuple(models)
        self.replaced = 0
        self._admitted = 0
        self._workers: list[_Worker] = []
        self._idle: asyncio.Queue | None = None
        self._threads = None
        self._recent = collections.deque(maxlen=20)     # seconds of recent jobs
        self._ctx = multiprocessing.get_context("forkserver")
        self._ctx.set_forkserver_preload(["dotpuzzle.web.work"])

    # -- life --------------------------------------------------------------------------
    async def start(self):
        """Start the workers (in a thread: forking them blocks)."""
        loop = asyncio.get_running_loop()
        self._threads = ThreadPoolExecutor(self.size + 1, thread_name_prefix="dotpuzzle-pool")
        self._idle = asyncio.LifoQueue()     # the worker used last: its caches are warm
        workers = await loop.run_in_executor(
            self._threads,
            lambda: [_Worker(self._ctx, self.warm, self.models) for _ in range(self.size)])
        self._workers = workers
        for w in workers:
            self._idle.put_nowait(w)

    async def close(self):
        """Stop every worker."""
        loop = asyncio.get_running_loop()
        workers, self._workers = self._workers, []
        await loop.run_in_executor(self._threads, lambda: [w.stop() for w in workers])
        self._threads.shutdown(wait=False)

    @property
    def pids(self):
        return [w.pid for w in self._workers]

    # -- admission ---------------------------------------------------------------------
    def admit(self) -> "Ticket":
        """Reserve room for one request, or raise :class:`Busy` at once.

        The ticket is a context manager; ``release()`` it when the request is answered (a
        streamed answer releases it when its last line is sent).
        """
        if self._admitted >= self.size + self.queue:
            raise Busy(self.retry_after())
        self._admitted += 1
        return Ticket(self)

    def retry_after(self) -> int:
        """Seconds until a place is likely free: the queue ahead at recent jobs' pace."""
        per_job = sorted(self._recent)[len(self._recent) // 2] if self._recent else 2.0
        return max(1, math.ceil(per_job * (self._admitted + 1) / self.size))

    # -- jobs --------------------------------------------------------------------------
    async def run(self, name: str, *args, gone=None, **kwargs):
        """Run ``work.JOBS[name](*args, **kwargs)`` on a free worker and return its result.

        ``gone``, an async callable, is asked once a worker is free whether the client has
        left meanwhile (a preview the page has replaced); then the job is not run.

        Raises
        ------
        Busy
            No worker came free within ``timeout`` seconds.
        ClientGone
            ``gone()`` said the client has left.
        JobError
            The job raised (a bad photo or option, or an internal error).
        Timeout, WorkerLost
            The worker was stopped or died; a new one has taken its place.
        """
        try:        # the wait for a worker is bounded too: no request waits for ever
            w = await asyncio.wait_for(self._idle.get(), self.timeout)
        except TimeoutError:
            raise Busy(self.retry_after()) from None
        try:
            left = gone is not None and await gone()
        except BaseException:
            self._idle.put_nowait(w)
            raise
        if left:
            self._idle.put_nowait(w)
            raise ClientGone
        # shielded: a request cancelled mid-job (the client left) still gets its worker
        # back to the pool only once the worker is free again
        task = asyncio.ensure_future(self._job(w, (name, args, kwargs)))
        task.add_done_callback(lambda t: t.cancelled() or t.exception())
        out = await asyncio.shield(task)
        if out[0] == "ok":
            return out[1]
        _, kind, message, param = out
        raise JobError(kind, message, param)

    async def _job(self, w: _Worker, msg):
        loop = asyncio.get_running_loop()
        t0 = time.perf_counter()
        try:
            out = await loop.run_in_executor(self._threads, w.call, msg, self.timeout)
        except TimeoutError:
            w = await self._replace(w)
            raise Timeout(f"the photo took longer than {self.timeout:g} s to make into a "
                          f"puzzle; try a smaller photo or fewer dots") from None
        except (EOFError, OSError):
            w = await self._replace(w)
            raise WorkerLost("the engine stopped while making the puzzle (out of memory?); "
                             "try a smaller photo") from None
        finally:
            self._idle.put_nowait(w)
        self._recent.append(time.perf_counter() - t0)
        return out

    async def _replace(self, w: _Worker) -> _Worker:
        loop = asyncio.get_running_loop()

        def swap():
            w.stop(kill=True)
            return _Worker(self._ctx, self.warm, self.models)
        new = await loop.run_in_executor(self._threads, swap)
        self._workers = [new if x is w else x for x in self._workers]
        self.replaced += 1
        return new
