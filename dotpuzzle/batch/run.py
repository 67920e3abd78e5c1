"""A whole batch from plain values: check, make the jobs, the book, the report."""
from __future__ import annotations

import time
from dataclasses import replace

from ..errors import UsageError
from . import cluster
from .jobs import Job, find_photos, job_model, name_jobs
from .manifest import read_manifest
from .pool import run_jobs
from .report import Report, write_book


def collect_jobs(inputs=(), manifest=None, defaults: Job = Job(photo="")):
    """Every job of a batch, named: one per photo of ``inputs``, then one per manifest row.

    Parameters
    ----------
    inputs : paths
        Photo files and folders (see :func:`find_photos`).
    manifest : path, optional
        A CSV with one row per puzzle (see :func:`~.manifest.read_manifest`).
    defaults : Job
        The options of every job that its row does not set.

    Raises
    ------
    UsageError
        A bad manifest (``param="manifest"``), or no photo at all (``param="inputs"``).
    """
    jobs = [replace(defaults, photo=p) for p in find_photos(inputs)]
    if manifest:
        jobs += read_manifest(manifest, defaults)
    if not jobs:
        raise UsageError("no photos found in the inputs", param="inputs")
    return name_jobs(jobs)


def check_batch(outdir, book=None, defaults: Job | None = None):
    """Check a batch's outdir, book and shared options before any work.

    The book may go into the outdir although it does not exist yet: the batch makes it.

    Raises
    ------
    UsageError
        ``param`` ``outdir`` or ``book``, or an option of ``defaults`` as
        :func:`dotpuzzle.api.check_make_options` names it.
    InputError
        A template file that cannot be used.
    """
    from ..output import check_folder_path, check_output_path

    check_folder_path(outdir, "outdir")
    if book:
        check_output_path(book, "book", [], (".pdf",), made_folder=outdir)
    if defaults is not None:
        check_job(defaults)


def check_job(job: Job):
    """Check a job's options as :func:`dotpuzzle.api.make` would, before any work."""
    from .. import api
    api.check_make_options(params=api.params_from(job.sets, job.levels),
                           work_size=job.work_size, level=job.level, dots=job.dots,
                           difficulty=job.difficulty, template=job.template, title=job.title,
                           page=job.page, orientation=job.orientation, start=job.start,
                           end=job.end, seed=job.seed, subject=job.subject, jumps=job.jumps,
                           subject_model=job.subject_model)


def fetch_models(jobs) -> tuple:
    """Every model the jobs find subjects with, resolved here before any worker starts (a
    known model is downloaded once, here, not in each worker); the workers load them.

    Raises
    ------
    UsageError
        ``param="subject_model"``: a model that cannot be downloaded or differs from its
        published sha256.
    """
    from ..subject.zoo import shipped_model
    models = {}
    for job in jobs:
        m = job_model(job)
        if m is None and job.subject_model is None and _finds(job):
            m = shipped_model()
        if m is not None:
            models[m.path] = m
    return tuple(models.values())


def _finds(job: Job) -> bool:
    from .. import api
    return api.subject_spec(job.subject)[0] in ("auto", "rect")


def make_batch(jobs, outdir, *, jobs_n=None, force=False, book=None,
               book_title="Connect the dots", cover=False, progress=None, scheduler=None,
               client=None, on_client=None) -> Report:
    """Make every job's puzzles into ``outdir``, and optionally one book of them all.

    Parameters
    ----------
    jobs : list of Job
        Named (see :func:`collect_jobs`).
    outdir : str or Path
        Made if need be; ``<name>.pdf`` and ``<name>.json`` per puzzle, and ``report.json``.
    jobs_n : int, optional
        Processes at a time (default: one per CPU); with ``scheduler="local"``, the
        LocalCluster's workers.
    force : bool
        Redo puzzles already made with the same options (else they are skipped).
    book : path, optional
        Also write a book of every puzzle made there.
    book_title, cover
        The book's title, and whether it has a cover and contents.
    progress : callable, optional
        ``progress(outcome, done, total)`` as each puzzle is made, skipped or fails.
    scheduler : str, optional
        Run on Dask distributed (:mod:`~.cluster`, the ``dask`` extra) instead of a local
        process pool: ``"local"`` starts a LocalCluster here, else the address of a running
        scheduler (``"tcp://HOST:8786"``). The same bytes either way.
    client : distributed.Client, optional
        Or a Dask client already connected (left open).
    on_client : callable, optional
        ``on_client(client)`` once the Dask client is connected (to show its dashboard).

    Returns
    -------
    Report
        Also written to ``OUTDIR/report.json``. A photo that fails is reported there with
        its reason; it does not stop the batch.

    Raises
    ------
    UsageError
        A bad outdir or book path, a book of no puzzle, a scheduler that cannot be used
        (``param="scheduler"``), or a model that cannot be had (``param="subject_model"``,
        before any puzzle is made).
    """
    check_batch(outdir, book)
    if scheduler is not None and client is None:
        cluster.check_scheduler(scheduler)
    t0 = time.perf_counter()
    models = fetch_models(jobs)
    if client is not None or scheduler is not None:
        outcomes = cluster.run_batch(jobs, str(outdir), scheduler, client, jobs_n, force,
                                     progress, on_client)
    else:
        outcomes = run_jobs(jobs, str(outdir), jobs_n, force, progress, models)
    elapsed = time.perf_counter() - t0
    pages = write_book(book, str(outdir), outcomes, book_title, cover) if book else None
    report = Report(str(outdir), elapsed, tuple(outcomes), book and str(book), pages)
    report.save()
    return report
