"""Batches and books: a manifest with a corrupt photo among good ones, the book, reruns."""
import contextlib
import json
import shutil

import pytest

from dotpuzzle.cli.main import main

from conftest import SAMPLES


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    shutil.copy(SAMPLES / "chelsea.jpg", d / "cat.jpg")
    shutil.copy(SAMPLES / "astronaut.jpg", d / "astronaut.jpg")
    (d / "broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    (d / "manifest.csv").write_text(
        "photo,title,difficulty,seed,template\n"
        "cat.jpg,Kitty,easy,1,classroom\n"
        "broken.jpg,Broken,easy,1,\n"
        "astronaut.jpg,Space,medium,2,activity-book\n")
    return d


def test_manifest_batch_book_and_rerun(folder, tmp_path, capsys):
    from pypdf import PdfReader
    out = tmp_path / "out"
    book = tmp_path / "book.pdf"
    argv = ["batch", "--manifest", str(folder / "manifest.csv"), "-o", str(out), "--book",
            str(book), "--cover", "--jobs", "2", "--work-size", "512"]
    assert main(argv) == 1                                  # one photo failed
    err = capsys.readouterr().err
    assert "2 made" in err and "1 failed" in err and "broken.jpg" in err
    rep = json.loads((out / "report.json").read_text())
    status = {p["name"]: p["status"] for p in rep["puzzles"]}
    assert status == {"cat": "made", "broken": "failed", "astronaut": "made"}
    assert "not" in [p for p in rep["puzzles"] if p["name"] == "broken"][0]["reason"]
    assert (out / "cat.pdf").exists() and not (out / "broken.pdf").exists()
    # the book: cover, contents, 2 puzzles, then their 2 keys, each titled with its page
    rd = PdfReader(str(book))
    assert len(rd.pages) == 6 == rep["book_pages"]
    texts = [pg.extract_text() for pg in rd.pages]
    assert "Contents" in texts[1] and "Kitty" in texts[1] and "Space" in texts[1]
    assert "Kitty" in texts[2] and "Space" in texts[3]
    assert "Kitty (page 3)" in texts[4] and "Space (page 4)" in texts[5]
    first = (out / "cat.pdf").read_bytes()
    # a rerun skips what is made; --force redoes it, byte for byte the same
    assert main(argv) == 1
    assert "2 skipped" in capsys.readouterr().err
    assert main(argv + ["--force"]) == 1
    assert "2 made" in capsys.readouterr().err
    assert (out / "cat.pdf").read_bytes() == first


def test_all_levels_share_their_ends(folder, tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["batch", str(folder / "cat.jpg"), "-o", str(out), "--all-levels",
                 "--work-size", "512", "--jobs", "1"]) == 0
    capsys.readouterr()
    dots, starts, ends, frames = [], [], [], []
    for lv in (1, 2, 3):
        side = json.loads((out / f"cat-level{lv}.json").read_text())
        pz = side["puzzle"]
        dots.append(len(pz["dots"]))
        frames.append(pz["picture_mm"])
        starts.append(pz["dots"][0])
        ends.append(pz["dots"][-1])
        assert pz["level"] == lv
    assert dots[0] < dots[1] < dots[2]
    assert starts[0] == starts[1] == starts[2] and ends[0] == ends[1] == ends[2]
    assert frames[0] == frames[1] == frames[2]          # one scale and place for the set


def test_bad_manifest_is_refused_with_rows(folder, tmp_path, capsys):
    bad = folder / "bad.csv"
    bad.write_text("photo,difficulty,colour\ncat.jpg,impossible,red\n,easy,\n")
    rc = main(["batch", "--manifest", str(bad), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "'colour'" in err and "row 2, difficulty" in err and "row 3, photo" in err
    assert not (tmp_path / "o").exists()


def _ctrl_c_heard():
    """In the child before it starts: SIGINT as a terminal delivers it. A suite started in the
    background (``cmd &`` in a shell without job control) ignores SIGINT, and a process that
    starts ignoring it keeps ignoring it (Python then installs no KeyboardInterrupt)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: The batch command, its workers' jobs on photos named slow*.jpg made to run for minutes as
#: the engine's kernels do: inside ctypes callbacks, which swallow a KeyboardInterrupt. Each
#: slow job says it has started in a file of the folder DOTPUZZLE_TEST_STARTED.
_SLOW_BATCH = """
import ctypes, os, sys, time
from pathlib import Path
import dotpuzzle.batch.pool as pool
real = pool.make_files
step = ctypes.CFUNCTYPE(None)(lambda: time.sleep(0.05))

def make_files(job, *args, **kw):
    if not Path(job.photo).name.startswith("slow"):
        return real(job, *args, **kw)
    (Path(os.environ["DOTPUZZLE_TEST_STARTED"]) / str(os.getpid())).touch()
    for _ in range(6000):                  # five minutes of kernels, unless stopped
        step()
    return real(job, *args, **kw)

pool.make_files = make_files
from dotpuzzle.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_stops_the_batch_at_once_and_leaves_no_partial_file(folder, tmp_path):
    """Ctrl-C while every worker is deep in a job that swallows KeyboardInterrupt: the batch
    ends within seconds (it waited for the jobs: minutes), the workers are gone, the puzzles
    written before are whole, and the slow ones are not made. Nothing here depends on the machine's speed: the
    wait for the jobs to start is as long as it takes."""
    import os
    import signal
    import subprocess
    import sys
    import time
    out, started = tmp_path / "out", tmp_path / "started"
    started.mkdir()
    for i in (1, 2, 3):
        shutil.copy(folder / "cat.jpg", tmp_path / f"slow{i}.jpg")
    photos = [folder / "cat.jpg", folder / "astronaut.jpg",
              *(tmp_path / f"slow{i}.jpg" for i in (1, 2, 3))]
    p = subprocess.Popen([sys.executable, "-c", _SLOW_BATCH, "batch", *map(str, photos), "-o",
                          str(out), "--jobs", "2", "--work-size", "256"],
                         env=dict(os.environ, DOTPUZZLE_TEST_STARTED=str(started)),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                         preexec_fn=_ctrl_c_heard)
    try:
        while len(list(started.iterdir())) < 2:          # both workers in a slow job
            assert p.poll() is None, p.communicate()
            time.sleep(0.05)
        time.sleep(0.3)
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)                  # as Ctrl-C does: the whole group
        _, err = p.communicate(timeout=60)
        seconds = time.monotonic() - t0
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert seconds < 15, seconds                         # the jobs had minutes to go
    for pid in (int(f.name) for f in started.iterdir()):
        with pytest.raises(ProcessLookupError):          # the workers are gone
            os.kill(pid, 0)
    assert b"Traceback" not in err and b"ignored" not in err and b"interrupted" in err, err
    assert [f.name for f in out.iterdir() if f.name.endswith(".part")] == []
    assert {f.name for f in out.glob("*.pdf")} <= {"astronaut.pdf", "cat.pdf"}
    for pdf in out.glob("*.pdf"):                        # whatever was written is complete
        assert pdf.read_bytes().rstrip().endswith(b"%%EOF")


def test_job_key_is_unchanged(monkeypatch):
    # reruns of outdirs made before skip their puzzles only if the fingerprint stays the same
    # (pinned at 0.2.0, whose jobs have a subject and jumps; 0.1.0's puzzles are made anew)
    import dotpuzzle
    from dotpuzzle.batch import Job
    monkeypatch.setattr(dotpuzzle, "__version__", "0.2.0")
    assert Job(photo="a.jpg", name="a").key() == "9aa25786b091e39a"
    job = Job(photo="x/cat.jpg", name="cat", title="Kitty", difficulty="easy", seed=1,
              template="classroom", start=(1.0, 2.0), end=(3.0, 4.0), sets=("alpha=5",),
              levels=4, work_size=512, all_levels=True, row="m.csv:2")
    assert job.key() == "a2bade2708141955"
    assert Job(photo="a.jpg", name="a", row="elsewhere").key() == "9aa25786b091e39a"
    assert Job(photo="a.jpg", name="a", seed=2).key() != "9aa25786b091e39a"
    assert Job(photo="a.jpg", name="a", subject="all").key() != "9aa25786b091e39a"


def test_batch_as_a_library_after_the_engine_ran_here(folder, tmp_path):
    # plain values in, a Report out; workers forked from this process start cleanly although
    # it has run the engine (its kernels' threads, the subject model's session)
    import dotpuzzle as dp
    from dotpuzzle.batch import Job, collect_jobs, make_batch
    dp.make(folder / "cat.jpg", work_size=200, dots=20)
    seen = []
    jobs = collect_jobs([folder / "cat.jpg", folder / "astronaut.jpg", folder / "cat.jpg"],
                        defaults=Job(photo="", work_size=256, difficulty="easy"))
    assert [j.name for j in jobs] == ["cat", "astronaut", "cat-2"]
    report = make_batch(jobs, tmp_path / "out", jobs_n=2,
                        progress=lambda o, done, total: seen.append((o.name, done, total)))
    assert report.count("made") == 3 and not report.failed, report.failed
    assert sorted(n for n, _, _ in seen) == ["astronaut", "cat", "cat-2"]
    assert sorted(d for _, d, _ in seen) == [1, 2, 3] and {t for _, _, t in seen} == {3}
    assert json.loads((tmp_path / "out" / "report.json").read_text()) == report.as_json()
    again = make_batch(jobs, tmp_path / "out", jobs_n=1)
    assert again.count("skipped") == 3


def test_jobs_run_on_any_executor(folder, tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    from dotpuzzle.batch import Job, run_on
    jobs = [Job(photo=str(folder / "cat.jpg"), name="cat", work_size=200),
            Job(photo=str(folder / "broken.jpg"), name="broken", work_size=200)]
    finished = []
    with ThreadPoolExecutor(2) as ex:
        outcomes = run_on(ex, jobs, str(tmp_path), done=finished.append)
    assert [[o.status for o in outs] for outs in outcomes] == [["made"], ["failed"]]
    assert sorted(len(f) for f in finished) == [1, 1]
    assert (tmp_path / "cat.pdf").exists() and "broken.jpg" in outcomes[1][0].reason


def test_bad_options_are_refused_before_any_work(folder, tmp_path, capsys):
    # both ends or neither, for every photo at once: exit 2, nothing made
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(tmp_path / "o"), "--start", "1,1"])
    err = capsys.readouterr().err
    assert rc == 2 and err == "dotpuzzle: --start 1,1: needs an end too (give both or neither)\n"
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(tmp_path / "o"), "--set", "levels=2",
               "--level", "3"])
    assert rc == 2 and "--level 3: must lie in 1..2" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_book_beside_the_puzzles_in_a_new_outdir(folder, tmp_path, capsys):
    # batch makes OUT, so OUT/book.pdf is a fine place for the book although OUT is new
    out = tmp_path / "new"
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(out), "--book", str(out / "book.pdf"),
               "--work-size", "256", "--jobs", "1"])
    assert rc == 0, capsys.readouterr().err
    assert (out / "book.pdf").read_bytes().startswith(b"%PDF") and (out / "cat.pdf").exists()
    capsys.readouterr()
    # a folder inside the new OUT is not made, so a book there is still refused, up front
    other = tmp_path / "other"
    rc = main(["batch", str(folder / "cat.jpg"), "-o", str(other), "--book",
               str(other / "sub" / "book.pdf")])
    err = capsys.readouterr().err
    assert rc == 2 and "does not exist" in err and not other.exists()


def test_manifest_subject_and_jumps_columns(folder, tmp_path):
    from dotpuzzle.batch import Job, read_manifest
    from dotpuzzle.errors import UsageError
    (tmp_path / "m.png").write_bytes((folder / "cat.jpg").read_bytes())   # a mask beside it
    good = tmp_path / "good.csv"
    good.write_text(f"photo,subject,jumps\n{folder / 'cat.jpg'},all,lift\n"
                    f"{folder / 'cat.jpg'},\"10,10,200,150\",draw\n{folder / 'cat.jpg'},m.png,\n")
    jobs = read_manifest(good, Job(photo=""))
    assert [(j.subject, j.jumps) for j in jobs] == [
        ("all", "lift"), ("10,10,200,150", "draw"), (str(tmp_path / "m.png"), "draw")]
    bad = tmp_path / "bad.csv"
    bad.write_text(f"photo,subject,jumps\n{folder / 'cat.jpg'},a cat,hop\n")
    with pytest.raises(UsageError) as e:
        read_manifest(bad, Job(photo=""))
    assert "row 2, subject" in str(e.value) and "row 2, jumps" in str(e.value)


def test_a_manifest_of_many_bad_rows_is_said_in_a_short_line(folder, tmp_path, capsys):
    bad = tmp_path / "empty-rows.csv"
    cols = ",".join(f"c{i}" for i in range(500))
    bad.write_text(f"photo,difficulty,{cols}\ncat.jpg,{'x' * 5000}\n" + ",\n" * 10_000)
    rc = main(["batch", "--manifest", str(bad), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and len(err) < 1000, len(err)
    assert "'c0', 'c1', 'c2', 'c3', 'c4' and 495 more" in err
    assert f"row 2, difficulty: '{'x' * 37}...' must be easy" in err
    assert "row 3, photo: empty; row 4, photo: empty; row 5, photo: empty; and 9997 more\n" \
        in err
    assert not (tmp_path / "o").exists()


def test_an_outdir_where_nothing_can_be_written_is_refused_before_the_work(folder, capsys):
    # /sys takes no new file from anyone, root included (whom os.access lets by)
    rc = main(["batch", str(folder / "cat.jpg"), "-o", "/sys/puzzles"])
    err = capsys.readouterr().err
    assert rc == 2 and err == "dotpuzzle: -o /sys/puzzles: cannot write in /sys (Permission " \
                              "denied)\n", err
