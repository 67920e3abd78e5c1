"""Batches on Dask distributed: a LocalCluster of 2 single-threaded worker processes gives the
pool's bytes, reports a bad photo, survives a worker killed mid-batch, reports a task that
kills every worker it runs on, and skips on reruns."""
import json
import os
import shutil
import signal
import threading
import time

import pytest
from PIL import Image

pytest.importorskip("distributed")

from dotpuzzle.batch import Job, cluster, collect_jobs, make_batch, run_on  # noqa: E402
from dotpuzzle.cli.main import main  # noqa: E402

from conftest import SAMPLES  # noqa: E402

OPTIONS = Job(photo="", work_size=256, difficulty="easy", seed=3)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    shutil.copy(SAMPLES / "chelsea.jpg", d / "cat.jpg")
    shutil.copy(SAMPLES / "astronaut.jpg", d / "astronaut.jpg")
    (d / "broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    mask = Image.new("L", (90, 60))                     # the cat's face, at another size
    mask.paste(255, (20, 5, 60, 45))
    mask.save(d / "face.png")
    (d / "manifest.csv").write_text("photo,subject\ncat.jpg,face.png\nastronaut.jpg,\n"
                                    "broken.jpg,\n")
    return d


def _kernel_threads():
    from dotpuzzle.image.rows import thread_count
    return thread_count()


@pytest.fixture(scope="module")
def client():
    with cluster.connect("local", workers=2) as c:
        assert sorted(c.nthreads().values()) == [1, 1]
        if not {"DOTPUZZLE_THREADS", "NUMBA_NUM_THREADS"} & set(os.environ):
            # one thread per worker, and yet the pool's bytes
            assert set(c.run(_kernel_threads).values()) == {1}
        yield c


@pytest.fixture(scope="module")
def pool(folder, tmp_path_factory):
    """The process pool's batch of the manifest's three photos, with its book."""
    out = tmp_path_factory.mktemp("pool")
    jobs = collect_jobs(manifest=folder / "manifest.csv", defaults=OPTIONS)
    report = make_batch(jobs, out, jobs_n=2, book=out / "book.pdf")
    assert [o.status for o in report.outcomes] == ["made", "made", "failed"]
    return out


def _files(out):
    return {f.name: f.read_bytes() for f in out.iterdir() if f.suffix in (".pdf", ".json")
            and f.name != "report.json"}


def test_same_bytes_and_book_as_the_pool_and_reruns_skip(folder, pool, client, tmp_path,
                                                         capsys):
    # the command line, on the running cluster's address: a shared folder is not needed,
    # the workers get bytes and the client writes
    out = tmp_path / "dask"
    argv = ["batch", "--manifest", str(folder / "manifest.csv"), "-o", str(out), "--book",
            str(out / "book.pdf"), "--scheduler", client.scheduler.address, "--work-size",
            "256", "--difficulty", "easy", "--seed", "3"]
    assert main(argv) == 1                                  # the broken photo failed
    err = capsys.readouterr().err
    assert f"dask: 2 workers, 2 threads at {client.scheduler.address}" in err
    assert "2 made, 0 skipped, 1 failed" in err
    reasons = [{p["name"]: p["reason"] for p in json.loads((d / "report.json").read_text())
                ["puzzles"]} for d in (pool, out)]
    assert reasons[0] == reasons[1] and "broken.jpg: " in reasons[1]["broken"]
    assert reasons[1]["broken"] in err
    made = _files(out)
    assert sorted(made) == ["astronaut.json", "astronaut.pdf", "book.pdf", "cat.json",
                            "cat.pdf"]
    assert made == _files(pool)                             # PDFs, sidecars, book
    assert json.loads(made["cat.json"])["puzzle"]["subject"]["mode"] == "mask"
    assert not [f for f in out.iterdir() if f.name.endswith(".part")]
    # a rerun skips what is made, on Dask as on the pool
    jobs = collect_jobs(manifest=folder / "manifest.csv", defaults=OPTIONS)
    again = make_batch(jobs, out, client=client)
    assert [o.status for o in again.outcomes] == ["skipped", "skipped", "failed"]
    assert json.loads((out / "report.json").read_text())["skipped"] == 2


def test_a_worker_needs_no_file_of_the_callers(folder, tmp_path):
    # the photo and the mask travel as bytes, the template as loaded: paths that do not
    # exist where the worker runs are only names
    from dotpuzzle.batch import make_files
    from dotpuzzle.puzzle.template import load_template
    job = Job(photo="/nowhere/cat.jpg", name="cat", subject="/nowhere/face.png", seed=3,
              work_size=128, dots=20)
    files = make_files(job, (folder / "cat.jpg").read_bytes(), "k",
                       load_template("classroom"), (folder / "face.png").read_bytes())
    (outcome, pdf, side), = files
    assert outcome.status == "made", outcome.reason
    assert pdf.startswith(b"%PDF") and json.loads(side)["photo"] == "/nowhere/cat.jpg"
    assert json.loads(side)["puzzle"]["subject"]["mode"] == "mask"
    # and a bad photo's message names the caller's file, not the worker's temporary copy
    (outcome, pdf, _), = make_files(job, b"not an image", "k", load_template(None), None)
    assert outcome.status == "failed" and pdf is None
    assert outcome.reason.startswith("/nowhere/cat.jpg: ") and "dotpuzzle-" not in outcome.reason


def _kill_when_busy(client, killed):
    """Kill (SIGKILL) the process of the first worker seen running a task."""
    pids = client.run(os.getpid)
    deadline = time.time() + 120
    while time.time() < deadline:
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            time.sleep(0.3)                                 # well into the task
            killed.append(pids[busy[0]])
            os.kill(pids[busy[0]], signal.SIGKILL)
            return
        time.sleep(0.05)


def test_a_worker_killed_mid_batch_has_its_puzzle_made_elsewhere(folder, pool, client,
                                                                 tmp_path):
    before = set(client.run(os.getpid).values())
    killed = []
    killer = threading.Thread(target=_kill_when_busy, args=(client, killed))
    jobs = collect_jobs(manifest=folder / "manifest.csv", defaults=OPTIONS)
    killer.start()
    report = make_batch(jobs, tmp_path / "out", client=client)
    killer.join()
    assert killed and killed[0] in before
    assert [o.status for o in report.outcomes] == ["made", "made", "failed"]
    for name in ("cat.pdf", "astronaut.pdf"):
        assert (tmp_path / "out" / name).read_bytes() == (pool / name).read_bytes()
    assert killed[0] not in set(client.run(os.getpid).values())


class _Doomed:
    """An executor whose task for one job kills the worker it runs on, every time."""

    def __init__(self, executor, name):
        self.executor, self.name = executor, name

    def submit(self, fn, job, *args):
        if job.name == self.name:
            return self.executor.submit(os._exit, 1)
        return self.executor.submit(fn, job, *args)


def test_a_task_that_kills_its_worker_again_is_reported(folder, tmp_path):
    # retried once on another worker (allowed-failures), then reported; the others go on.
    # A cluster of its own: the shared one is not left waiting for its workers' restarts.
    from concurrent.futures import ThreadPoolExecutor
    jobs = [Job(photo=str(folder / "broken.jpg"), name="doomed", work_size=64),
            Job(photo=str(folder / "broken.jpg"), name="broken", work_size=64)]
    with cluster.connect("local", workers=2) as c, ThreadPoolExecutor(1) as waiter:
        executor = _Doomed(c.get_executor(pure=False, retries=cluster.RETRIES), "doomed")
        doomed, broken = waiter.submit(run_on, executor, jobs, str(tmp_path)).result(300)
    assert doomed[0].status == "failed" and "worker died: KilledWorker" in doomed[0].reason
    assert broken[0].status == "failed" and "broken.jpg: cannot decode" in broken[0].reason


class _Counting:
    """A thread pool that records how many of its tasks were sent and not yet taken back."""

    def __init__(self, executor):
        self.executor, self.out, self.most = executor, set(), 0

    @staticmethod
    def _slowly(fn, *args):
        time.sleep(0.05)                                    # as if it did some work
        return fn(*args)

    def submit(self, fn, *args):
        fut = self.executor.submit(self._slowly, fn, *args)
        self.out.add(fut)
        self.out = {f for f in self.out if not f.done()} | {fut}
        self.most = max(self.most, len(self.out))
        return fut


def test_a_bounded_number_of_jobs_in_flight(folder, tmp_path):
    # a manifest of thousands of rows neither reads its photos up front nor holds every result
    from concurrent.futures import ThreadPoolExecutor
    jobs = [Job(photo=str(folder / "broken.jpg"), name=f"p{i}", work_size=64) for i in range(12)]
    with ThreadPoolExecutor(4) as ex:
        counting = _Counting(ex)
        outcomes = run_on(counting, jobs, str(tmp_path), window=3)
    assert len(outcomes) == 12 and all(outs[0].status == "failed" for outs in outcomes)
    assert counting.most <= 3
    # a window that grows as the batch goes (workers joining a cluster)
    sizes = iter(range(1, 100))
    with ThreadPoolExecutor(4) as ex:
        counting = _Counting(ex)
        run_on(counting, jobs, str(tmp_path), window=lambda: next(sizes))
    assert 1 < counting.most <= 12


def test_scheduler_needs_the_extra_and_a_reachable_address(folder, tmp_path, capsys,
                                                          monkeypatch):
    out = tmp_path / "o"
    monkeypatch.setattr(cluster, "missing", lambda: ["distributed"])
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(out), "--scheduler", "local"])
    err = capsys.readouterr().err
    assert rc == 2 and err == ("dotpuzzle: --scheduler local: needs Dask: "
                               "pip install 'dotpuzzle[dask]'\n")
    assert not out.exists()
    monkeypatch.undo()
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "1s")
    rc = main(["batch", str(folder / "broken.jpg"), "-o", str(out), "--scheduler",
               "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "cannot reach the scheduler" in err
    assert not out.exists()
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(out), "--scheduler", "local",
               "--jobs", "2"])
    assert rc == 2 and "not allowed with" in capsys.readouterr().err


def _ctrl_c_heard():
    """In the child before it starts: SIGINT as a terminal delivers it. A suite started in the
    background (``cmd &`` in a shell without job control) ignores SIGINT, and a process that
    starts ignoring it keeps ignoring it (Python then installs no KeyboardInterrupt)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_the_cluster_cleanly(folder, tmp_path):
    # Ctrl-C (SIGINT to the whole group) while tasks run: the client closes its cluster,
    # exit 130, no partial file, and no worker prints a traceback of its own
    import subprocess
    import sys
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "dotpuzzle.cli.main", "batch",
                          str(folder / "cat.jpg"), str(folder / "astronaut.jpg"), "-o", str(out),
                          "--scheduler", "local", "--work-size", "256"],
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_ctrl_c_heard)
    first = p.stderr.readline()
    assert first.startswith("dask: 2 workers"), first
    time.sleep(1.5)                                         # the tasks are running
    os.killpg(p.pid, signal.SIGINT)
    rest = p.communicate(timeout=60)[1]
    assert p.returncode == 130 and rest.splitlines()[-1] == "dotpuzzle: interrupted", rest
    assert "Traceback" not in rest, rest
    assert not [f for f in out.iterdir() if f.name.endswith(".part")]
