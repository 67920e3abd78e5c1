"""Batches on the process pool and on Dask distributed, in one run (docs/benchmarks.md).

    python benchmarks/dask_batch.py [--count 50] [--workers 2] [--work-size 1024]

The photos are benchmarks/batch.py's (scikit-image's samples at 1155x866, cycled to
--count). In this order, each into a fresh folder and with a book:

1. the process pool of --workers processes (``make_batch(jobs_n=...)``);
2. a LocalCluster of --workers single-threaded worker processes (``scheduler="local"``);
3. a LocalCluster of 1 worker, then of 2, ... up to --workers, each warmed up first (its
   workers started and through a puzzle each): the scaling table, in the steady state of a
   cluster that runs all day, its CPU time that of the workers' processes and the client.

For each: the wall time, the CPU time of the client and of its worker processes together
(``getrusage`` of the children once they have ended), and the overhead per task: the workers'
time that was not spent making puzzles, ``(wall x workers - time in make_files) / count``.
On a shared, loaded machine the wall time stretches but the CPU time per puzzle does not, so
the CPU time is the figure to size a cluster by. Last, the framework's own cost of a task: a
round trip of a photo-sized payload through each executor, with nothing computed.
"""
import argparse
import contextlib
import os
import resource
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from batch import NAMES, photo  # noqa: E402

from dotpuzzle.batch import Job, cluster, collect_jobs, make_batch  # noqa: E402
from dotpuzzle.batch.pool import run_on  # noqa: E402


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _photos(folder, count):
    from skimage import data
    avail = [n for n in NAMES if hasattr(data, n) or n == "motorcycle"]
    for i in range(count):
        name = avail[i % len(avail)]
        photo(name).save(os.path.join(folder, f"{i:02d}-{name}.jpg"), quality=90)


def _run(label, jobs, out, workers, **how):
    """One batch: a row of figures (and the book's bytes)."""
    load0, cpu0, kids0 = os.getloadavg()[0], time.process_time(), _children_cpu()
    t0 = time.perf_counter()
    report = make_batch(jobs, out, book=os.path.join(out, "book.pdf"), force=True, **how)
    wall = time.perf_counter() - t0
    time.sleep(0.5)                             # the workers have ended and been waited for
    client_cpu = time.process_time() - cpu0
    cpu = client_cpu + _children_cpu() - kids0
    n = len(report.outcomes)
    inside = sum(o.seconds for o in report.outcomes)
    assert not report.failed, report.failed
    return {"label": label, "workers": workers, "n": n, "wall": wall, "cpu": cpu,
            "client_cpu": client_cpu, "inside": inside, "load": (load0, os.getloadavg()[0]),
            "overhead": (wall * workers - inside) / n,
            "pdfs": {o.name: Path(out, f"{o.name}.pdf").read_bytes() for o in report.outcomes},
            "book": Path(out, "book.pdf").read_bytes()}


def _process_cpu():
    """This process's CPU seconds, all its threads (a worker's, on Dask)."""
    import psutil
    t = psutil.Process().cpu_times()
    return t.user + t.system


@contextlib.contextmanager
def _environ(**env):
    """Environment variables that worker processes started meanwhile inherit."""
    before = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in before.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)


def _warm(jobs, out, workers, **env):
    """A batch on a warm LocalCluster (its workers started and through a first puzzle each,
    as on a cluster that runs all day): wall and the workers' and client's CPU time."""
    with _environ(**env), cluster.connect("local", workers) as c:
        make_batch(jobs[:workers], out + "-warm-up", client=c)
        cpu0, kids0 = time.process_time(), sum(c.run(_process_cpu).values())
        t0 = time.perf_counter()
        report = make_batch(jobs, out, client=c, force=True)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0 + sum(c.run(_process_cpu).values()) - kids0
    assert not report.failed, report.failed
    return {"workers": workers, "n": len(report.outcomes), "wall": wall, "cpu": cpu,
            "load": os.getloadavg()[0], "env": " ".join(f"{k}={v}" for k, v in env.items()),
            "pdfs": {o.name: Path(out, f"{o.name}.pdf").read_bytes() for o in report.outcomes}}


def _round_trips(executor, size, count=100, window=4):
    """Seconds per task of an empty task that carries ``size`` bytes there and back."""
    payload = os.urandom(size)
    t0 = time.perf_counter()
    pending = []
    for _ in range(count):
        pending.append(executor.submit(bytes, payload))
        if len(pending) >= window:
            pending.pop(0).result()
    for f in pending:
        f.result()
    return (time.perf_counter() - t0) / count


def _print_runs(rows):
    print("| run | workers | puzzles | wall s | wall s per puzzle | in make_files s per "
          "puzzle | CPU s per puzzle (client) | overhead per task s | load avg (1 min) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['label']} | {r['workers']} | {r['n']} | {r['wall']:.1f} | "
              f"{r['wall'] / r['n']:.2f} | {r['inside'] / r['n']:.2f} | "
              f"{r['cpu'] / r['n']:.2f} ({r['client_cpu'] / r['n']:.3f}) | "
              f"{r['overhead']:.2f} | {r['load'][0]:.1f} -> {r['load'][1]:.1f} |")


def _print_scaling(rows):
    base = rows[0]["wall"]
    print("| Dask workers (warm) | wall s | puzzles per hour (wall) | speed-up | "
          "CPU s per puzzle | puzzles per hour per core (CPU) | load avg after |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        per = r["cpu"] / r["n"]
        print(f"| {r['workers']}{' (' + r['env'] + ')' if r['env'] else ''} | {r['wall']:.1f} | {3600 * r['n'] / r['wall']:.0f} | "
              f"{base / r['wall']:.2f} | {per:.2f} | {3600 / per:.0f} | {r['load']:.1f} |")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--work-size", type=int, default=1024)
    a = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "photos")
        os.makedirs(src)
        _photos(src, a.count)
        jobs = collect_jobs([src], defaults=Job(photo="", work_size=a.work_size))
        out = lambda name: os.path.join(tmp, name)  # noqa: E731
        pool = _run("process pool", jobs, out("pool"), a.workers, jobs_n=a.workers)
        with _environ(DOTPUZZLE_THREADS=str(os.cpu_count())):     # as the pool's workers
            dask = _run("Dask LocalCluster", jobs, out("dask"), a.workers, scheduler="local",
                        jobs_n=a.workers)
        same = pool["pdfs"] == dask["pdfs"] and pool["book"] == dask["book"]
        print(f"\nsame PDFs and book on the pool and on Dask: {'yes' if same else 'NO'}\n")
        _print_runs([pool, dask])
        # numba's kernels on a thread per core in each worker (numba's default), then on
        # one thread in each single-threaded worker (the local cluster's default)
        cores = str(os.cpu_count())
        scaling = [_warm(jobs, out(f"dask{w}"), w, DOTPUZZLE_THREADS=cores)
                   for w in range(1, a.workers + 1)]
        scaling.append(_warm(jobs, out("dask-nt1"), a.workers, DOTPUZZLE_THREADS="1"))
        same = all(r["pdfs"] == pool["pdfs"] for r in scaling)
        print(f"\nsame PDFs on every cluster as on the pool: {'yes' if same else 'NO'}")
        print()
        _print_scaling(scaling)
    size = 400_000                              # a 1155x866 JPEG, about the PDF's size too
    with ProcessPoolExecutor(a.workers) as ex:
        ex.submit(bytes, b"").result()
        pool_rt = _round_trips(ex, size)
    with cluster.connect("local", a.workers) as c:
        ex = c.get_executor(pure=False)
        ex.submit(bytes, b"").result()
        dask_rt = _round_trips(ex, size)
        _round_trips_through_run_on(c, size, 8)           # the workers import the engine
        direct = _round_trips_through_run_on(c, size)
    print(f"\nempty task with {size // 1000} kB there and back: process pool "
          f"{1000 * pool_rt:.1f} ms, Dask {1000 * dask_rt:.1f} ms; a job of run_on on Dask "
          f"whose photo is not an image {1000 * direct:.1f} ms")


def _round_trips_through_run_on(client, size, count=100):
    """Seconds per job of run_on on Dask for photos of ``size`` bytes that are not images:
    the client's checks, the bytes there, the worker's failure back, the outcome."""
    with tempfile.TemporaryDirectory() as tmp:
        junk = Path(tmp, "junk.jpg")
        junk.write_bytes(os.urandom(size))
        jobs = [Job(photo=str(junk), name=f"p{i}", work_size=64) for i in range(count)]
        t0 = time.perf_counter()
        run_on(client.get_executor(pure=False), jobs, tmp, window=4)
        return (time.perf_counter() - t0) / count


if __name__ == "__main__":
    main()
