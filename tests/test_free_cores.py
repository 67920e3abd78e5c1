"""The machine's free cores (dotpuzzle.image.rows.free_cores): /proc/stat's busy share of this
process's CPUs over a window, less this process's own CPU time; the load average elsewhere."""
import io

import pytest

from dotpuzzle.image import rows

# two CPUs and a third this process may not run on; fields: user nice system idle iowait irq
# softirq steal guest guest_nice (guest is already counted in user)
STAT = """cpu  {a} 0 0 {b} 0 0 0 0 0 0
cpu0 {u0} 5 10 {i0} 7 1 2 3 50 0
cpu1 {u1} 0 0 {i1} 0 0 0 0 0 0
cpu2 900 0 0 0 0 0 0 0 0 0
intr 12345
ctxt 999
"""


def _stat(monkeypatch, **v):
    text = STAT.format(a=1, b=1, **v)
    monkeypatch.setattr(rows, "open", lambda *a, **k: io.BytesIO(text.encode()), raising=False)
    monkeypatch.setattr(rows.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)


def test_the_ticks_of_this_process_cpus(monkeypatch):
    _stat(monkeypatch, u0=100, i0=40, u1=20, i1=80)
    busy, total = rows._cpu_ticks()
    # cpu0: 100+5+10+1+2+3 busy, 40+7 idle; cpu1: 20 busy, 80 idle; cpu2 is not ours
    assert busy == 121 + 20
    assert total == 121 + 47 + 100


def test_no_proc_stat(monkeypatch):
    def missing(*a, **k):
        raise FileNotFoundError("/proc/stat")
    monkeypatch.setattr(rows, "open", missing, raising=False)
    assert rows._cpu_ticks() is None


@pytest.mark.parametrize("busy, own, want", [
    (0, 0.0, 0.0),          # idle
    (100, 1.0, 0.0),        # one core busy, all of it ours
    (100, 0.0, 1.0),        # one core busy, none of it ours
    (200, 0.5, 1.5),        # both busy, half a core ours
    (200, 2.0, 0.0),
])
def test_the_cores_used_elsewhere(monkeypatch, busy, own, want):
    monkeypatch.setattr(rows, "usable_cores", lambda: 2)
    since = (10.0, 3.0, (1000, 5000))
    now = (11.0, 3.0 + own, (1000 + busy, 5000 + 200))       # 1 s: 100 ticks a CPU
    assert rows.used_elsewhere(since, now) == pytest.approx(want)


def test_too_short_a_window_is_not_trusted():
    since = (10.0, 3.0, (1000, 5000))
    assert rows.used_elsewhere(since, (10.0 + rows.MIN_WINDOW / 2, 3.0, (1010, 5010))) is None
    assert rows.used_elsewhere(since, (11.0, 3.0, None)) is None
    assert rows.used_elsewhere(since, (11.0, 3.0, (1000, 5200))) == 0.0


def _machine(monkeypatch, samples, load=1.0, cores=2):
    monkeypatch.setattr(rows, "usable_cores", lambda: cores)
    monkeypatch.setattr(rows.os, "getloadavg", lambda: (load, load, load))
    it = iter(samples)
    monkeypatch.setattr(rows, "cpu_sample", lambda: next(it))


def test_an_idle_machine_with_a_load_average_of_one_has_two_free_cores(monkeypatch):
    # this machine, idle: top 100% idle, the load average ~0.9 (a kernel thread counted)
    _machine(monkeypatch, [(0.0, 0.0, (0, 0)), (0.5, 0.2, (20, 100))])
    rows.mark()
    assert rows.free_cores() == pytest.approx(2.0)


def test_the_model_threads_follow_the_measure_not_the_load_average(monkeypatch):
    # four idle cores whose load average says two are busy: the model takes half of four
    from dotpuzzle.subject import model
    monkeypatch.setenv("DOTPUZZLE_THREADS", "4")
    _machine(monkeypatch, [(0.0, 0.0, (0, 0)), (0.5, 0.2, (40, 200))], load=2.0, cores=4)
    rows.mark()
    assert model.threads() == 2


def test_a_busy_machine_leaves_one(monkeypatch):
    # another process keeps one core busy: 60 of 100 ticks busy, 10 of them ours
    _machine(monkeypatch, [(0.0, 0.0, (0, 0)), (0.5, 0.1, (60, 100))], load=0.0)
    rows.mark()
    assert rows.free_cores() == pytest.approx(2 - (1.2 - 0.2))
    from dotpuzzle.subject import model
    monkeypatch.setenv("DOTPUZZLE_THREADS", "4")
    # four cores, three of them busy elsewhere: one thread, not the two of an idle machine
    _machine(monkeypatch, [(0.0, 0.0, (0, 0)), (0.5, 0.1, (170, 200))], load=0.0, cores=4)
    rows.mark()
    assert model.threads() == 1


def test_a_young_mark_falls_back_on_the_import(monkeypatch):
    # make began a moment ago: the window since the import, not an empty one
    monkeypatch.setattr(rows, "_IMPORTED", (0.0, 0.0, (0, 0)))
    _machine(monkeypatch, [(0.99, 0.5, (99, 198)), (1.0, 0.5, (100, 200))], load=0.0)
    rows.mark()
    assert rows.free_cores() == pytest.approx(2 - (1.0 - 0.5))


@pytest.mark.parametrize("how", ["missing", "fails"])
def test_no_proc_stat_the_load_average_then_nothing(monkeypatch, how):
    monkeypatch.setattr(rows, "usable_cores", lambda: 2)
    monkeypatch.setattr(rows, "_cpu_ticks", lambda: None)
    monkeypatch.setattr(rows.os, "getloadavg", lambda: (0.7, 0.0, 0.0))
    assert rows.free_cores() == pytest.approx(1.3)
    if how == "missing":             # Windows has no os.getloadavg
        monkeypatch.delattr(rows.os, "getloadavg")
    else:
        def fails():
            raise OSError("no load average")
        monkeypatch.setattr(rows.os, "getloadavg", fails)
    assert rows.free_cores() == 2
