"""make finds the subject on a thread of its own while the main thread traces (api.make,
api.traced_with_subject), the model's session made early: the same results as in turn, the
errors as in turn (the trace's first), nothing left running."""
import threading
import numpy as np
import pytest

from dotpuzzle import api
from dotpuzzle.cli.main import main
from dotpuzzle.errors import InputError, UsageError
from dotpuzzle.image.load import photo_from_array
from dotpuzzle.puzzle.page import pdf_bytes
from dotpuzzle.subject import model as stage

from conftest import SAMPLES


@pytest.fixture(scope="module")
def photo():
    return api.load_photo(SAMPLES / "chelsea.jpg", work_size=320)


def _blank():
    return photo_from_array(np.full((64, 64, 3), 0.5, np.float32), "blank.png")


def _threads_left():
    return [t for t in threading.enumerate() if t.name.startswith("dotpuzzle-")]


def _in_turn(drawing, subject="auto"):
    # the subject found after the trace, on this thread: what make did before the overlap
    from dataclasses import replace
    return replace(drawing, subject=api.photo_subject(drawing.photo, subject))


def test_the_same_puzzle_as_in_turn(photo):
    d, pz = api.make(photo, work_size=320, dots=40)
    traced = api.trace(photo, work_size=320)
    alone = _in_turn(traced)
    pz2 = api.make_puzzle(alone, dots=40, subject=alone.subject)
    assert np.array_equal(d.subject.mask, alone.subject.mask)
    assert pdf_bytes(pz) == pdf_bytes(pz2)
    assert list(d.timings)[:len(traced.timings)] == list(traced.timings)
    assert "subject" in d.timings and d.timings["subject"] > 0
    assert not _threads_left()


def test_the_subject_is_found_beside_the_trace(photo, monkeypatch):
    seen = {}
    real_find, real_trace = api.photo_subject, api.trace

    def find(*a, **k):
        seen["subject"] = threading.current_thread()
        assert seen["tracing"].wait(10)         # the trace began before the subject ended
        return real_find(*a, **k)

    def trace(*a, **k):
        seen["tracing"].set()
        seen["trace"] = threading.current_thread()
        return real_trace(*a, **k)
    seen["tracing"] = threading.Event()
    monkeypatch.setattr(api, "photo_subject", find)
    monkeypatch.setattr(api, "trace", trace)
    api.make(photo, work_size=320, dots=40)
    assert seen["trace"] is threading.main_thread()
    assert seen["subject"] is not threading.main_thread()
    assert not _threads_left()


def test_the_trace_error_comes_first_and_the_subject_thread_has_ended(monkeypatch):
    ended = threading.Event()

    def find(*a, **k):
        ended.set()
        raise RuntimeError("the subject's error, not the one the user should see")
    monkeypatch.setattr(api, "photo_subject", find)
    with pytest.raises(InputError, match="no contours found"):
        api.make(_blank(), subject="auto")
    assert ended.is_set() and not _threads_left()


@pytest.mark.parametrize("error", [UsageError("a bad subject", param="subject", value="x"),
                                   InputError("photo.jpg: the subject's own")])
def test_the_subject_error_reaches_the_caller(photo, monkeypatch, error):
    def find(*a, **k):
        raise error
    monkeypatch.setattr(api, "photo_subject", find)
    with pytest.raises(type(error)) as got:
        api.make(photo, work_size=320, dots=40)
    assert got.value is error
    assert not _threads_left()


def test_the_cli_says_the_subject_error_in_one_line(photo, monkeypatch, tmp_path, capsys):
    def find(*a, **k):
        raise InputError(f"{a[0].path}: cannot find its subject")
    monkeypatch.setattr(api, "photo_subject", find)
    out = tmp_path / "p.pdf"
    rc = main(["make", str(SAMPLES / "chelsea.jpg"), "-o", str(out), "--work-size", "320"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "cannot find its subject" in err
    assert "Traceback" not in err and not out.exists()


def test_the_session_is_asked_for_before_the_photo_loads(photo, monkeypatch):
    order = []
    monkeypatch.setattr(stage, "made", lambda path: False)
    monkeypatch.setattr(stage, "session",
                        lambda path, n=None: order.append(("session", threading.current_thread().name)))
    real_load = api.load_photo

    def load(*a, **k):
        for t in _threads_left():       # the session's thread started before the load
            t.join()
        order.append(("load", threading.current_thread().name))
        return real_load(*a, **k)
    monkeypatch.setattr(api, "load_photo", load)
    monkeypatch.setattr(api, "traced_with_subject", lambda *a, **k: (_ for _ in ()).throw(
        InputError("stop here")))
    with pytest.raises(InputError, match="stop here"):
        api.make(SAMPLES / "chelsea.jpg", work_size=320)
    assert order == [("session", "dotpuzzle-session"), ("load", "MainThread")]
    order.clear()
    with pytest.raises(InputError, match="stop here"):        # no model, no session
        api.make(SAMPLES / "chelsea.jpg", work_size=320, subject="all")
    assert order == [("load", "MainThread")]


def test_a_session_that_fails_early_is_said_by_the_subject(photo, monkeypatch, capsys):
    # the early thread keeps quiet: the subject's own call raises, as it did in turn
    calls = []

    def fails(path, n=None):
        calls.append(threading.current_thread().name)
        raise ImportError("no onnxruntime here")
    monkeypatch.setattr(stage, "made", lambda path: False)
    monkeypatch.setattr(stage, "session", fails)
    with pytest.raises(ImportError):
        api.make(photo, work_size=320, dots=40)
    assert "dotpuzzle-session" in calls and len(calls) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_the_kernels_leave_the_model_its_cores_while_it_runs(photo, monkeypatch):
    from dotpuzzle.image import rows
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "4")
    monkeypatch.setattr(stage, "split", lambda path: (1, 3))
    seen, traced = {}, threading.Event()
    real_find, real_trace = api.photo_subject, api.trace

    def find(*a, **k):
        assert traced.wait(10)
        return real_find(*a, **k)

    def trace(*a, **k):
        seen["while the model runs"] = rows.thread_count()
        traced.set()
        return real_trace(*a, **k)
    monkeypatch.setattr(api, "photo_subject", find)
    monkeypatch.setattr(api, "trace", trace)
    api.make(photo, work_size=320, dots=40)
    assert seen == {"while the model runs": 3} and rows.thread_count() == 4
    seen.clear()
    traced.clear()
    api.make(photo, work_size=320, dots=40, subject="all")        # no model: no limit
    assert seen == {"while the model runs": 4}


@pytest.mark.parametrize("free, model_threads, kernels", [
    (2.0, 1, 1),        # two idle cores: one each
    (4.0, 2, 2),
    (8.0, 2, 6),        # the model's threads at most MAX_THREADS
    (1.2, 1, 1),        # a loaded machine: one each, not fewer
    (0.3, 1, 1),
])
def test_the_split_of_the_free_cores(monkeypatch, free, model_threads, kernels):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "8")
    monkeypatch.setattr(stage, "free_cores", lambda: free)
    monkeypatch.setattr(stage, "_SESSIONS", {})
    assert stage.split("m.onnx") == (model_threads, kernels)
    monkeypatch.setitem(stage._SESSIONS, "m.onnx", (None, 2))     # made already, on two
    assert stage.split("m.onnx") == (2, max(1, int(free + 0.5) - 2))


# the review's findings (issue 24): each of these failed before its fix

def _slow_session(monkeypatch, seconds=0.3):
    import time
    calls = []

    def slow(path, n=None):
        calls.append((threading.current_thread().name, n))
        time.sleep(seconds)
    monkeypatch.setattr(stage, "made", lambda path: False)
    monkeypatch.setattr(stage, "session", slow)
    return calls


def test_a_failed_make_leaves_no_session_thread(monkeypatch, tmp_path):
    _slow_session(monkeypatch)
    with pytest.raises(InputError):
        api.make(tmp_path / "missing.png")
    assert not _threads_left()


def test_a_forked_child_gets_the_session_lock_free():
    import os
    with stage._MAKING:                 # another thread makes a session as the fork comes
        pid = os.fork()
        if pid == 0:
            os._exit(0 if stage._MAKING.acquire(timeout=2) else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_endpoints_off_the_photo_are_refused_before_the_subject_runs(photo, monkeypatch):
    found = []
    monkeypatch.setattr(api, "photo_subject", lambda *a, **k: found.append(1))
    with pytest.raises(UsageError) as got:
        api.make(photo, work_size=320, start=(1e6, 0), end=(0, 0))
    assert got.value.param == "start" and found == [] and not _threads_left()


def test_without_onnxruntime_the_trace_error_alone(photo, monkeypatch, capsys):
    import sys
    from dotpuzzle.subject import find
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    monkeypatch.setattr(find, "_told", [])
    with pytest.raises(InputError, match="no contours found"):
        api.make(_blank(), subject="auto")
    with pytest.raises(InputError, match="no contours found"):
        api.draw(_blank(), subject="auto")
    assert capsys.readouterr().err == ""            # the subject's notice not said yet
    api.make(photo, work_size=320, dots=40)
    api.make(photo, work_size=320, dots=40)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "subject model cannot run here" in err


def test_the_split_is_decided_once_before_either_thread(photo, monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "8")
    monkeypatch.setattr(stage, "free_cores", lambda: 4.0)
    monkeypatch.setattr(stage, "_SESSIONS", {})
    made, seen = [], []
    real_session, real_trace = stage._session, api.trace
    monkeypatch.setattr(stage, "_session", lambda path, n: made.append(n) or real_session(
        path, n))
    from dotpuzzle.image import rows
    monkeypatch.setattr(api, "trace", lambda *a, **k: seen.append(rows.thread_count()) or
                        real_trace(*a, **k))
    api.make(photo, work_size=320, dots=40)
    api.make(photo, work_size=320, dots=40)
    assert made == [2] and seen == [2, 2]           # the model two, the kernels the rest


def test_the_model_threads_ignore_the_kernels_cap(monkeypatch):
    from dotpuzzle.image import rows
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "8")
    lift = rows.share(1)
    try:
        assert stage.threads(free=8.0) == 2 and rows.thread_count() == 1
    finally:
        lift()


def test_the_kernels_cap_is_the_setting_threads_own(monkeypatch):
    from dotpuzzle.image import rows
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "4")
    seen, capped, checked = [], threading.Event(), threading.Event()

    def other():
        lift = rows.share(1)
        seen.append(rows.thread_count())
        capped.set()
        checked.wait(10)
        lift()
    t = threading.Thread(target=other)
    t.start()
    capped.wait(10)
    seen.append(rows.thread_count())            # this thread: not limited by the other's
    lift = rows.share(2)
    checked.set()
    t.join()
    seen.append(rows.thread_count())            # the other's lift does not lift this one
    lift()
    assert seen == [1, 4, 2] and rows.thread_count() == 4


def test_concurrent_makes_give_the_same_bytes(photo):
    alone = [pdf_bytes(api.make(photo, work_size=320, dots=40, subject=s)[1])
             for s in ("auto", "all")]
    out = [None, None]

    def run(i, s):
        out[i] = pdf_bytes(api.make(photo, work_size=320, dots=40, subject=s)[1])
    ts = [threading.Thread(target=run, args=(i, s)) for i, s in enumerate(("auto", "all"))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert out == alone


def test_an_interrupt_waits_for_the_subject_thread(photo, monkeypatch):
    import time

    def find(*a, **k):
        time.sleep(0.3)
    monkeypatch.setattr(api, "photo_subject", find)
    monkeypatch.setattr(api, "trace", lambda *a, **k: (_ for _ in ()).throw(
        KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        api.make(photo, work_size=320, dots=40)
    assert not _threads_left()


@pytest.mark.parametrize("how", [dict(params=api.Params(subject_method="saliency")),
                                 dict(subject="all")])
def test_no_session_where_no_model_runs(photo, monkeypatch, how):
    calls = _slow_session(monkeypatch, 0)
    api.make(photo, work_size=320, dots=40, **how)
    assert calls == []


def test_a_stub_onnxruntime_without_a_spec_is_unavailable(monkeypatch):
    import sys
    import types
    monkeypatch.setitem(sys.modules, "onnxruntime", types.ModuleType("onnxruntime"))
    from dotpuzzle.subject.zoo import shipped_model
    kernels, wait = api._session_early(shipped_model(), "auto", "model")
    wait()
    assert kernels >= 1 and not _threads_left()


def test_the_model_alone_gets_all_free_cores(monkeypatch):
    monkeypatch.setenv("DOTPUZZLE_THREADS", "2")
    assert stage.threads(free=2.0) == 2 and stage.threads(beside=True, free=2.0) == 1


def test_sessions_evicted_or_failed_are_not_made(monkeypatch):
    monkeypatch.setattr(stage, "_SESSIONS", {})
    monkeypatch.setattr(stage, "_session", lambda path, n: object())
    for i in range(stage.KEEP + 1):
        stage.session(f"{i}.onnx", 1)
    assert not stage.made("0.onnx") and stage.made(f"{stage.KEEP}.onnx")

    def fails(path, n):
        raise ImportError("no onnxruntime")
    monkeypatch.setattr(stage, "_session", fails)
    with pytest.raises(ImportError):
        stage.session("x.onnx", 1)
    assert not stage.made("x.onnx") and "x.onnx" not in stage._SESSIONS


def test_the_split_holds_whichever_thread_makes_the_session(monkeypatch):
    # the subject's thread may ask for the session before the early one: the same count
    from dotpuzzle.subject.zoo import shipped_model
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", "8")
    monkeypatch.setattr(stage, "free_cores", lambda: 4.0)
    monkeypatch.setattr(stage, "_SESSIONS", {})
    monkeypatch.setattr(stage, "_PLANNED", {})
    made = []
    monkeypatch.setattr(stage, "_session", lambda path, n: made.append(n) or object())
    assert api.kernel_share(shipped_model(), "auto", "model") == 2
    t = threading.Thread(target=stage.session, args=(str(shipped_model().path),))
    t.start()
    t.join()
    assert made == [2] and stage._PLANNED == {}
