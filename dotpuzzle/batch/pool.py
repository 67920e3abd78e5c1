"""Making a batch's jobs: one job's files in a worker (:func:`make_files`), and many on an
executor (:func:`run_on`), the files written by the caller as they come back.

A worker gets the photo's bytes and the job's options and returns the PDF and sidecar bytes,
so it needs no path of the caller's: the same code runs on a local process pool
(:func:`run_jobs`) and on Dask (:mod:`~.cluster`), and gives the same bytes on both.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import replace
from pathlib import Path

from ..errors import DotpuzzleError, InputError
from .jobs import LEVEL_DIFFICULTY, Job, Outcome, job_model


def _is_done(outdir, name, key):
    pdf, side = Path(outdir) / f"{name}.pdf", Path(outdir) / f"{name}.json"
    if not (pdf.exists() and side.exists()):
        return False
    try:
        return json.loads(side.read_text(encoding="utf-8")).get("key") == key
    except (OSError, ValueError):
        return False


def _plans(job: Job, drawing, template):
    """(name, level, difficulty, title) of each puzzle, and the walk's span they share."""
    from .. import api
    from ..puzzle.template import dot_count

    plans = []
    for name, level in job.outputs():
        difficulty, title = job.difficulty, job.title
        if job.all_levels:
            difficulty = None if job.dots else LEVEL_DIFFICULTY.get(level, "expert")
            title = (job.title or api.default_title(job.photo)) + f" (level {level})"
        plans.append((name, level, difficulty, title))
    span = None
    if job.all_levels:
        k1 = dot_count(plans[0][2], job.dots, template)
        span = drawing.puzzle_span(1, k1)
    return plans, span


@contextlib.contextmanager
def _as_file(data: bytes, name: str):
    """``data`` as a private temporary file, for the loaders that read files; an error
    raised meanwhile names ``name`` (the caller's file), not the temporary one."""
    with tempfile.TemporaryDirectory(prefix="dotpuzzle-") as tmp:
        f = Path(tmp) / ("file" + Path(name).suffix.lower()[:10])
        f.write_bytes(data)
        try:
            yield str(f)
        except DotpuzzleError as e:
            e.message = e.message.replace(str(f), name)
            raise


def _load(job: Job, data: bytes):
    """The job's photo from its bytes: as its path would give it, and named by the path."""
    from ..image.load import load_photo
    with _as_file(data, job.photo) as f:
        return replace(load_photo(f, job.work_size), path=job.photo)


def _subject(job: Job, photo, mask, model=None, method="model"):
    """The job's subject; a mask file's ``mask`` bytes were read by the caller, its ``model``
    resolved by the caller (None: the shipped one); ``method`` as ``Params.subject_method``."""
    from .. import api
    if model is not None and not os.path.isfile(model.path):
        model = job_model(job)          # a worker on another machine (Dask): its own cache
    if mask is None:
        return api.photo_subject(photo, job.subject, model, method=method)
    with _as_file(mask, job.subject) as f:
        return api.photo_subject(photo, f)


def _puzzle_files(job: Job, data: bytes, key, template, mask=None, model=None):
    """Trace the job's photo once: (outcome, PDF bytes, sidecar text) of each puzzle."""
    from .. import api
    from ..puzzle.layout import puzzle_to_dict
    from ..puzzle.page import pdf_bytes

    params = api.params_from(job.sets, job.levels)
    photo = _load(job, data)
    # a bad box or mask: refused before the trace
    subject = _subject(job, photo, mask, model, params.subject_method)
    drawing = api.trace(photo, params, job.start, job.end, job.work_size)
    plans, span = _plans(job, drawing, template)
    files = []
    for name, level, difficulty, title in plans:
        puzzle = api.make_puzzle(drawing, level, job.dots, difficulty, template, title,
                                 job.page, job.seed, span=span, orientation=job.orientation,
                                 subject=subject, jumps=job.jumps)
        stats = api.result_json(drawing, puzzle=puzzle)["stats"]
        side = json.dumps({"key": key, "photo": job.photo, "stats": stats,
                           "puzzle": puzzle_to_dict(puzzle)}) + "\n"
        files.append((Outcome(name, job.photo, "made", "", 0.0,
                              {k: stats[k] for k in ("dots", "fidelity_p95_mm",
                                                     "labels_clear_of_line") if k in stats}),
                      pdf_bytes(puzzle), side))
    return files


def make_files(job: Job, data: bytes, key: str, template, mask: bytes | None = None,
               model=None) -> list:
    """Make a job's puzzles from its photo's bytes (in a worker); never raises for a bad photo.

    With ``all_levels`` one drawing gives a puzzle at every detail level, all over the same
    stretch of the walk (so the same start and end), the difficulty rising with the level.

    Parameters
    ----------
    job : Job
    data : bytes
        The photo file's bytes.
    key : str
        The job's :meth:`Job.key`, stored in each sidecar (reruns skip by it).
    template : Template
        The job's template, loaded by the caller (a template file may be the caller's only).
    mask : bytes, optional
        The bytes of the job's subject mask file, when its ``subject`` is one.
    model : SubjectModel, optional
        The job's model, resolved by the caller (:func:`~.jobs.job_model`); None: the
        shipped one. A worker where its file is not (another machine) resolves it there.

    Returns
    -------
    list of (Outcome, bytes or None, str or None)
        Per puzzle of :meth:`Job.outputs`: its outcome, PDF and sidecar JSON (None if failed).
    """
    t0 = time.perf_counter()
    try:
        files = _puzzle_files(job, data, key, template, mask, model)
        for o, _, _ in files:
            o.seconds = (time.perf_counter() - t0) / len(files)
        return files
    except DotpuzzleError as e:
        reason = str(e)
    except Exception as e:  # noqa: BLE001 - one bad photo must not stop the batch
        reason = f"internal error: {type(e).__name__}: {e}"
    return [(Outcome(name, job.photo, "failed", reason, time.perf_counter() - t0), None, None)
            for name, _ in job.outputs()]


def _failed(job: Job, reason):
    return [Outcome(name, job.photo, "failed", reason) for name, _ in job.outputs()]


def _task(job: Job, outdir, force):
    """What the caller does before sending a job: ``(outcomes, None)`` when there is nothing
    to make (made before, or unreadable), else ``(None, make_files's arguments)``."""
    from ..puzzle.template import load_template

    key = job.key()
    if not force and all(_is_done(outdir, name, key) for name, _ in job.outputs()):
        return [Outcome(name, job.photo, "skipped", "already made")
                for name, _ in job.outputs()], None
    try:
        template = load_template(job.template)
        mask = _mask_bytes(job.subject)
        model = job_model(job)                         # resolved once, before the pool
        data = Path(job.photo).read_bytes()            # read now, not up front
    except DotpuzzleError as e:
        return _failed(job, str(e)), None
    except OSError as e:
        return _failed(job, _unreadable(job.photo, e)), None
    return None, (job, data, key, template, mask, model)


def _mask_bytes(subject):
    """The bytes of a subject mask file, or None when ``subject`` is not one."""
    from .. import api
    if not isinstance(subject, str) or api.subject_spec(subject)[0] != "mask":
        return None
    try:
        return Path(subject).read_bytes()
    except OSError as e:
        raise InputError(f"{subject}: cannot read ({e.strerror or e})") from None


def _unreadable(photo, error):
    """Why a photo file cannot be read, as the loader says it (no such file, a folder...)."""
    from ..image.load import load_photo
    try:
        load_photo(photo)           # fails on the file's checks, before decoding anything
    except DotpuzzleError as e:
        return str(e)
    return f"{photo}: cannot read ({error.strerror or error})"


def _write(outdir, files):
    """Write each puzzle's files (atomically) as they come back; their outcomes."""
    from ..output import write_bytes, write_text
    for o, pdf, side in files:
        if pdf is not None:
            write_bytes(Path(outdir) / f"{o.name}.pdf", pdf)
            write_text(Path(outdir) / f"{o.name}.json", side)
    return [o for o, _, _ in files]


def _written(outdir, job: Job, result):
    """The outcomes of a job whose files ``result()`` gives, the files written."""
    try:
        files = result()
    except Exception as e:  # noqa: BLE001 - a worker died (memory, a signal), or Dask gave up
        return _failed(job, f"worker died: {type(e).__name__}: {e}")
    try:
        return _write(outdir, files)
    except OSError as e:
        return _failed(job, f"cannot write into {outdir}: {e.strerror or e}")


def make_one(job: Job, outdir: str, force: bool) -> list:
    """Make a job's puzzles here and write them into ``outdir``.

    A rerun skips a job whose files exist with its :meth:`Job.key`, unless ``force``.

    Returns
    -------
    list of Outcome
        One per puzzle of :meth:`Job.outputs`.
    """
    outcomes, args = _task(job, outdir, force)
    return outcomes if args is None else _written(outdir, job, lambda: make_files(*args))


def run_on(executor, jobs, outdir, force=False, done=None, window=None):
    """Make every job on ``executor``, writing the files here; outcomes per job, in order.

    Parameters
    ----------
    executor : concurrent.futures.Executor
        Where :func:`make_files` runs (a process pool, Dask's ``client.get_executor()``):
        it gets the photo's bytes and returns the files' bytes.
    jobs : list of Job
    outdir : str
    force : bool
    done : callable, optional
        ``done(outcomes)`` with each job's outcomes as it finishes, in finishing order.
    window : int or callable, optional
        At most this many jobs sent and not yet written (default 8), or a function that
        says how many now (a cluster that grows): the photos are read only as their job is
        sent, and results are written and dropped as they arrive.

    Returns
    -------
    list of list of Outcome
        A worker that dies (memory, a signal) fails its job's puzzles, not the batch.
    """
    outcomes, todo, pending = [None] * len(jobs), iter(enumerate(jobs)), {}

    def finish(i, outs):
        outcomes[i] = outs
        if done is not None:
            done(outs)

    try:
        while True:
            limit = window() if callable(window) else (window or 8)
            for i, job in todo:                        # top up the window
                outs, args = _task(job, outdir, force)
                if args is None:
                    finish(i, outs)
                    continue
                pending[executor.submit(make_files, *args)] = i
                if len(pending) >= limit:
                    break
            if not pending:
                return outcomes
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = pending.pop(fut)
                finish(i, _written(outdir, jobs[i], fut.result))
    finally:
        for fut in pending:                            # Ctrl-C: nothing more is started
            fut.cancel()


def counted(jobs, progress=None):
    """``done(outcomes)`` for :func:`run_on` that calls ``progress(outcome, done, total)``
    once per puzzle."""
    total = sum(len(j.outputs()) for j in jobs)
    count = [0]

    def done(outs):
        for o in outs:
            count[0] += 1
            if progress is not None:
                progress(o, count[0], total)
    return done


def _pool_context():
    """How to start workers: the platform's default (a fork on Linux: they inherit the
    modules loaded). The engine's kernels' threads live for one call (image/rows.py); the
    subject model's session runs on up to two intra-op threads of onnxruntime's own pool
    (subject/model.py, MAX_THREADS), which do not spin, and a child forked after the parent
    ran it gets the same saliency (tried at 2 threads), so a process that has run the engine
    forks too."""
    import multiprocessing
    return multiprocessing.get_context(None)


def run_jobs(jobs, outdir, jobs_n=None, force=False, progress=None, models=()):
    """Make every job, ``jobs_n`` processes at a time (default: one per CPU).

    Parameters
    ----------
    jobs : list of Job
    outdir : str or Path
        Created if need be; each puzzle becomes ``<name>.pdf`` and ``<name>.json`` in it.
    jobs_n : int, optional
    force : bool
        Redo puzzles already made.
    progress : callable, optional
        ``progress(outcome, done, total)`` as each puzzle is made, skipped or fails.
    models : tuple of SubjectModel
        The models the jobs use (:func:`~.run.fetch_models`): each worker loads their
        sessions once, as it starts.

    Returns
    -------
    list of Outcome
        One per puzzle, in the jobs' order.
    """
    outdir = str(outdir)
    os.makedirs(outdir, exist_ok=True)
    n = jobs_n or os.cpu_count() or 1
    done = counted(jobs, progress)
    if n == 1 or len(jobs) == 1:
        outcomes = []
        for job in jobs:
            outcomes.append(make_one(job, outdir, force))
            done(outcomes[-1])
    else:
        outcomes = _on_processes(jobs, outdir, min(n, len(jobs)), force, done, models)
    return [o for outs in outcomes for o in outs]


def _deaf():
    """A worker's start: Ctrl-C is its caller's to act on. The engine's compiled kernels run
    inside ctypes callbacks, which swallow a KeyboardInterrupt: the job went on for
    minutes while its caller waited for it."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def warm_worker(models=()):
    """A worker's start: deaf to Ctrl-C (:func:`_deaf`), the models' sessions loaded once,
    before its first job."""
    from .. import api
    _deaf()
    for m in models:
        api.warm_subject_model(m)


def _on_processes(jobs, outdir, n, force, done, models=()):
    """:func:`run_on` on ``n`` worker processes; on Ctrl-C (any exception) the workers are
    stopped at once, not waited for: every file written so far is whole (they are written
    here, atomically), and nothing more is made."""
    import multiprocessing
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=n, mp_context=_pool_context(),
                               initializer=warm_worker, initargs=(tuple(models),))
    try:
        outcomes = run_on(pool, jobs, outdir, force, done, window=2 * n)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        workers = set(multiprocessing.active_children()) - before
        for p in workers:
            p.terminate()
        for p in workers:
            p.join(5)
        raise
    pool.shutdown()
    return outcomes
