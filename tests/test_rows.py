"""The image kernels' row bands over threads (dotpuzzle.image.rows)."""
import os

import numpy as np
import pytest

from dotpuzzle.image import bilateral, fdog, lab, rows


def _marks(out, start, stop):
    out[start:stop] += 1


@pytest.mark.parametrize("threads, n", [(1, 7), (2, 7), (3, 7), (4, 2), (2, 0)])
def test_every_index_once(monkeypatch, threads, n):
    monkeypatch.setattr(rows, "thread_count", lambda: threads)
    out = np.zeros(n, int)
    rows.over_rows(_marks, n, out)
    assert (out == 1).all()


def _fails(start, stop):
    if start > 0:
        raise ValueError("band failed")


def test_an_error_in_a_thread_reaches_the_caller(monkeypatch):
    monkeypatch.setattr(rows, "thread_count", lambda: 2)
    with pytest.raises(ValueError, match="band failed"):
        rows.over_rows(_fails, 10)


def test_same_bits_on_any_thread_count(monkeypatch):
    rng = np.random.default_rng(3)
    rgb = rng.random((61, 83, 3)).astype(np.float32)
    results = []
    for threads in (1, 2, 3, 4):
        monkeypatch.setattr(rows, "thread_count", lambda: threads)
        planes = lab.rgb_to_lab_planes(rgb, 2.55)
        f = bilateral.bilateral_planar(planes, 3.0, 20.0, 2)
        lightness = f[0] / 2.55
        tx, ty = fdog.edge_tangent_flow(lightness)
        h = [fdog.fdog_response(lightness, tx, ty, sampling=s, flow_sampling=fs)
             for s in ("bilinear", "nearest") for fs in ("nearest", "subpixel", "bilinear")]
        results.append([planes, f, tx, ty, *h])
    for other in results[1:]:
        for a, b in zip(results[0], other):
            assert a.tobytes() == b.tobytes()


def test_the_avx2_build_gives_the_bits_of_the_baseline_build(monkeypatch):
    # setup.py builds the filters twice on x86-64; rows.kernels picks one by the CPU: neither
    # may use FMA or fast-math, or a photo's puzzle would depend on the machine
    import importlib
    if not rows._has_avx2():                # importing is fine, running would be SIGILL
        pytest.skip("this CPU has no AVX2")
    try:
        builds = [[importlib.import_module(f"dotpuzzle.image._{m}{v}")
                   for m in ("lab", "bilateral", "fdog")] for v in ("", "_avx2")]
    except ImportError:
        pytest.skip("no AVX2 build here (not x86-64)")
    rng = np.random.default_rng(5)
    rgb = rng.random((37, 70, 3)).astype(np.float32)
    results = []
    for build in builds:
        for module, kernels in zip((lab, bilateral, fdog), build):
            monkeypatch.setattr(module, "_" + kernels.__name__.split("._")[1].split("_")[0],
                                kernels)
        planes = lab.rgb_to_lab_planes(rgb, 2.55)
        f = bilateral.bilateral_planar(planes, 3.0, 20.0, 2)
        tx, ty = fdog.edge_tangent_flow(f[0] / 2.55)
        h = [fdog.fdog_response(f[0] / 2.55, tx, ty, sampling=s, flow_sampling=fs)
             for s in ("bilinear", "nearest") for fs in ("nearest", "subpixel", "bilinear")]
        results.append([planes, f, tx, ty, *h])
    assert builds[0][1] is not builds[1][1]
    for a, b in zip(*results):
        assert a.tobytes() == b.tobytes()


def test_the_thread_count_is_dotpuzzle_threads_else_numba_num_threads(monkeypatch):
    monkeypatch.delenv("DOTPUZZLE_THREADS", raising=False)
    monkeypatch.setenv("NUMBA_NUM_THREADS", "3")
    assert rows.thread_count() == 3
    monkeypatch.setenv("DOTPUZZLE_THREADS", "5")        # ours wins
    assert rows.thread_count() == 5
    monkeypatch.setenv("DOTPUZZLE_THREADS", "many")     # not a number: the next one
    assert rows.thread_count() == 3
    monkeypatch.delenv("DOTPUZZLE_THREADS")
    monkeypatch.delenv("NUMBA_NUM_THREADS")
    assert rows.thread_count() == len(os.sched_getaffinity(0))


@pytest.mark.parametrize("cpu_has_avx2", [True, False])
def test_kernels_picks_the_avx2_build_exactly_when_the_cpu_has_it(monkeypatch, cpu_has_avx2):
    import importlib.util
    built = importlib.util.find_spec("dotpuzzle.image._fdog_avx2") is not None
    monkeypatch.setattr(rows, "_has_avx2", lambda: cpu_has_avx2)
    name = rows.kernels("_fdog").__name__
    assert name == ("dotpuzzle.image._fdog_avx2" if cpu_has_avx2 and built
                    else "dotpuzzle.image._fdog")


@pytest.mark.skipif(not os.path.exists("/proc/cpuinfo"), reason="no /proc/cpuinfo")
def test_the_avx2_check_agrees_with_the_cpus_flags():
    flags = [line.split(":", 1)[1].split() for line in open("/proc/cpuinfo")
             if line.startswith("flags")]
    assert rows._has_avx2() == ("avx2" in flags[0] if flags else False)


@pytest.mark.parametrize("env, want", [({}, {"DOTPUZZLE_THREADS": "1"}),
                                       ({"DOTPUZZLE_THREADS": "3"}, {}),
                                       ({"NUMBA_NUM_THREADS": "2"}, {}),
                                       ({"DOTPUZZLE_THREADS": "many"}, {"DOTPUZZLE_THREADS": "1"})])
def test_cluster_workers_get_one_thread_unless_a_count_is_set(monkeypatch, env, want):
    from dotpuzzle.batch.cluster import worker_env
    for name in rows.THREADS_ENV:
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert worker_env() == want
