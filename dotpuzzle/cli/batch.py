"""``dotpuzzle batch``: jobs from the arguments, the library's batch, a summary on stderr.

Exit status 1 when some puzzle could not be made (each is named with its reason), else 0.
"""
from __future__ import annotations

import contextlib
import sys

from ..errors import UsageError


def _defaults(args):
    """The options every job shares, from the command line (``--paper``: the paper's values
    as ``--set`` items before the user's, so a job carries them and the user's still win)."""
    from ..batch import Job
    from ..params import paper_sets
    sets = (paper_sets() if args.paper else ()) + tuple(args.set)
    return Job(photo="", title=args.title, level=args.level, difficulty=args.difficulty,
               dots=args.dots, template=args.template, page=args.page,
               orientation=args.orientation, start=args.start, end=args.end, seed=args.seed,
               work_size=args.work_size, sets=sets, levels=args.levels,
               all_levels=args.all_levels, subject=args.subject, jumps=args.jumps,
               subject_model=args.subject_model)


def _log(o, done, total):
    tail = f" ({o.reason})" if o.reason and o.status == "failed" else ""
    print(f"[{done}/{total}] {o.status} {o.name}{tail} {o.seconds:.1f} s", file=sys.stderr,
          flush=True)


@contextlib.contextmanager
def _progress(total):
    """A progress bar on a terminal (with tqdm), else one line per puzzle."""
    if sys.stderr.isatty():
        try:
            from tqdm import tqdm
        except ImportError:
            pass
        else:
            with tqdm(total=total, unit="puzzle", file=sys.stderr) as bar:
                yield lambda o, done, total: (bar.set_postfix_str(f"{o.name}: {o.status}"),
                                              bar.update(1))
            return
    yield _log


def _say_cluster(client):
    """The Dask cluster a batch runs on, and its dashboard when it has one."""
    from ..batch import cluster
    workers = client.nthreads()
    n, threads = len(workers), sum(workers.values())
    link = cluster.dashboard(client)
    print(f"dask: {n} worker{'s' * (n != 1)}, {threads} thread{'s' * (threads != 1)} at "
          f"{client.scheduler.address}" + (f"; dashboard {link}" if link else ""),
          file=sys.stderr, flush=True)


def _summary(report):
    made, skipped, failed = report.count("made"), report.count("skipped"), report.failed
    print(f"batch: {made} made, {skipped} skipped, {len(failed)} failed in "
          f"{report.seconds:.1f} s"
          + (f"; book {report.book} ({report.book_pages} pages)" if report.book else ""),
          file=sys.stderr)
    for o in failed:
        print(f"  failed {o.photo}: {o.reason}", file=sys.stderr)


def cmd_batch(args):
    from .. import batch

    if not args.inputs and not args.manifest:
        raise UsageError("batch: give photos, folders or --manifest")
    defaults = _defaults(args)
    batch.check_batch(args.output, args.book, defaults)
    if args.scheduler is not None:
        batch.check_scheduler(args.scheduler)
    jobs = batch.collect_jobs(args.inputs, args.manifest, defaults)
    with _progress(sum(len(j.outputs()) for j in jobs)) as progress:
        report = batch.make_batch(jobs, args.output, jobs_n=args.jobs, force=args.force,
                                  book=args.book, book_title=args.book_title, cover=args.cover,
                                  progress=progress, scheduler=args.scheduler,
                                  on_client=_say_cluster)
    _summary(report)
    return 1 if report.failed else 0
