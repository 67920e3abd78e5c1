"""Per-stage timings and figures of the pipeline, like Table 1 of the paper.

    python benchmarks/pipeline.py [--runs 5] [--quick] > results.md

Prints Markdown tables (medians of --runs runs in one process; the first run, which pays for
imports and loading numba's cached machine code, is shown apart):

1. stages per photo (three photos at about 0.7 MP working size), with OpenCV's
   bilateralFilter doing the same 15 passes in the same process as a reference, if installed;
2. semi-Eulerization: greedy (the paper's) against the optimal matching;
3. the path: splice (ours), classic (the paper's Fleury with bridge tests) and Hierholzer,
   time and mean turning angle, and a scaling series of the splice on 2,000..20,000 edges;
4. the drawing: coverage, retraced share, line length, curls, cusps per level;
5. a scaling series over working sizes 512..4096;
6. puzzles: stage times and fidelity by difficulty, and ``dotpuzzle make`` as a process;
7. the speed of ``make`` (``--only speed``): 1 MP JPEGs (1155x866) as a warm process, in
   process, and the first run after an install (numba's cache empty), each in CPU seconds
   (user + sys) and wall seconds, with the CPU time of a fixed numpy job run in this process
   alongside as the machine's yardstick (the ratio compares runs on a shared machine).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import dotpuzzle as dp
from dotpuzzle.walk.eulerize import semi_eulerize
from dotpuzzle.walk.fleury import eulerian_path, mean_turning_angle
from dotpuzzle.walk.graph import build_graph

STAGES = ["load", "bilateral", "fdog", "thinning", "classification", "graph", "delaunay",
          "merging", "eulerization", "fleury", "drawing"]


def photos():
    """Three photos from scikit-image's data at about 1 MP (the Motorcycle at the paper's
    1024x681)."""
    from PIL import Image
    from skimage import data
    out = {}
    m = Image.fromarray(data.stereo_motorcycle()[0]).resize((1024, 681), Image.Resampling.LANCZOS)
    out["motorcycle"] = np.asarray(m)
    out["coffee"] = np.asarray(Image.fromarray(data.coffee()).resize((1024, 683),
                                                                     Image.Resampling.LANCZOS))
    out["astronaut"] = np.asarray(Image.fromarray(data.astronaut()).resize(
        (1024, 1024), Image.Resampling.LANCZOS))
    return out


def save_photos(tmp):
    from PIL import Image
    paths = {}
    for name, arr in photos().items():
        p = os.path.join(tmp, f"{name}.png")
        Image.fromarray(arr).save(p)
        paths[name] = p
    return paths


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, " \
           f"numpy {np.__version__}, {time.strftime('%Y-%m-%d')}"


def med(xs):
    return statistics.median(xs) if xs else float("nan")


def stage_table(paths, runs):
    print("## Stages (seconds, median of %d runs; first run apart)\n" % runs)
    rows = {}
    first = {}
    stats = {}
    for name, path in paths.items():
        per = {s: [] for s in STAGES + ["total"]}
        for r in range(runs + 1):
            d = dp.trace(path)
            d.line(2)
            t = dict(d.timings)
            t["total"] = sum(t.values())
            if r == 0:
                first[name] = t["total"]
                continue
            for s in per:
                per[s].append(t.get(s, 0.0))
        rows[name] = {s: med(v) for s, v in per.items()}
        stats[name] = d.stats()
        stats[name]["size"] = f"{d.photo.image.shape[1]}x{d.photo.image.shape[0]}"
    names = list(paths)
    print("| stage | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    print("| working size | " + " | ".join(stats[n]["size"] for n in names) + " |")
    for s in STAGES + ["total"]:
        print(f"| {s} | " + " | ".join(f"{rows[n][s]:.3f}" for n in names) + " |")
    edge_stages = ["bilateral", "fdog", "thinning", "classification"]
    print("| edges (bilateral..classification) | "
          + " | ".join(f"{sum(rows[n][s] for s in edge_stages):.3f}" for n in names) + " |")
    path_stages = ["graph", "delaunay", "merging", "eulerization", "fleury"]
    print("| graph..fleury | "
          + " | ".join(f"{sum(rows[n][s] for s in path_stages):.3f}" for n in names) + " |")
    print("| first run, total | " + " | ".join(f"{first[n]:.3f}" for n in names) + " |")
    for key in ("detected_edges", "odd_vertices", "graph_edges", "duplicate_edges",
                "auxiliary_edges"):
        print(f"| {key} | " + " | ".join(str(stats[n][key]) for n in names) + " |")
    print()
    return rows


def opencv_reference(paths, runs, rows):
    try:
        import cv2
    except ImportError:
        print("(OpenCV not installed: `pip install '.[bench]'` for the bilateral reference)\n")
        return
    from skimage.color import rgb2lab
    print("## Bilateral filter against OpenCV (same 15 passes, same process)\n")
    print("| photo | dotpuzzle bilateral (s) | OpenCV bilateralFilter x15 (s) | ratio |")
    print("|---|---:|---:|---:|")
    p = dp.Params()
    for name, path in paths.items():
        ph = dp.load_photo(path)
        lab = (rgb2lab(ph.image) * 2.55).astype(np.float32)
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            for i in range(1, p.levels + 1):
                sf = p.r_o + (p.levels - i) * p.r_dec
                sg = p.s_o + (p.levels - i) * p.s_dec
                x = lab
                for _ in range(p.bilateral_iterations):
                    x = cv2.bilateralFilter(x, -1, sg, sf)
            times.append(time.perf_counter() - t0)
        ours = rows[name]["bilateral"]
        ref = med(times)
        print(f"| {name} | {ours:.3f} | {ref:.3f} | {ref / ours:.1f}x faster |")
    print()


def eulerize_table(paths, runs):
    print("## Semi-Eulerization: greedy (paper) against matching (optimal T-join)\n")
    print("| photo | method | odd vertices | retraced length (px) | retraced share | "
          "auxiliary length (px) | time (s) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    summary = {}
    for name, path in paths.items():
        ph = dp.load_photo(path)
        d = dp.trace(ph)
        g = d.contour_graph
        for m in ("greedy", "matching"):
            p = dataclasses.replace(dp.Params(), eulerize=m)
            ts = []
            for _ in range(runs):
                t0 = time.perf_counter()
                eu = semi_eulerize(g, p)
                ts.append(time.perf_counter() - t0)
            L = eu.graph.lengths
            ret = L[eu.graph.dup_of >= 0].sum()
            aux = L[eu.graph.aux].sum()
            summary.setdefault(m, []).append((ret, aux, L.sum()))
            print(f"| {name} | {m} | {eu.odd_vertices} | {ret:.0f} | {ret / L.sum():.3f} | "
                  f"{aux:.0f} | {med(ts):.3f} |")
    g_ret = sum(r for r, _, _ in summary["greedy"])
    m_ret = sum(r for r, _, _ in summary["matching"])
    g_all = sum(r + a for r, a, _ in summary["greedy"])
    m_all = sum(r + a for r, a, _ in summary["matching"])
    print(f"\nOver the three photos the matching retraces {m_ret / g_ret:.2f}x the greedy's "
          f"length, and adds {m_all / g_all:.2f}x its retraced plus auxiliary length.\n")


def path_table(paths, runs):
    print("## The path: splice (ours) against classic Fleury (paper) and Hierholzer\n")
    print("| photo | method | edges | time (s) | mean turn at all vertices (deg) | "
          "at junctions (degree >= 3) |")
    print("|---|---|---:|---:|---:|---:|")
    for name, path in paths.items():
        d = dp.trace(path)
        g, w = d.path.graph, d.path.walk
        for m in ("splice", "classic", "hierholzer"):
            ts = []
            for _ in range(max(1, runs if m != "classic" else 1)):
                t0 = time.perf_counter()
                walk = eulerian_path(g, w.start, w.end, m)
                ts.append(time.perf_counter() - t0)
            print(f"| {name} | {m} | {g.n_edges} | {med(ts):.3f} | "
                  f"{mean_turning_angle(g, walk):.1f} | {mean_turning_angle(g, walk, 3):.1f} |")
    print("\nScaling of the splice on random contour graphs:\n")
    print("| edges | splice (s) | classic (s) |")
    print("|---:|---:|---:|")
    rng = np.random.default_rng(0)
    for n in (2000, 5000, 10000, 20000):
        k = n // 2
        pts = rng.uniform(0, 40 * np.sqrt(k), (k, 2))
        from scipy.spatial import cKDTree
        _, nn = cKDTree(pts).query(pts, 4)
        segs = [np.linspace(pts[i], pts[nn[i, j]], 6) for i in range(k) for j in (1, 2)]
        g = build_graph(segs, [1] * len(segs), params=dataclasses.replace(dp.Params(),
                                                                         merge_distance=0.5))
        eu = semi_eulerize(g)
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            eulerian_path(eu.graph, eu.start, eu.end, "splice")
            ts.append(time.perf_counter() - t0)
        tc = float("nan")
        if n <= 5000:
            t0 = time.perf_counter()
            eulerian_path(eu.graph, eu.start, eu.end, "classic")
            tc = time.perf_counter() - t0
        print(f"| {eu.graph.n_edges} | {med(ts):.3f} | {tc:.3f} |")
    print()


def drawing_table(paths):
    from scipy.spatial import cKDTree
    print("## The drawing, per level\n")
    print("| photo | level | coverage (<= 3 px) | retraced share | line length (px) | curls | "
          "cusps | drawing time (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, path in paths.items():
        d = dp.trace(path)
        for lv in range(1, d.levels + 1):
            t0 = time.perf_counter()
            ln = d.line(lv)
            t = time.perf_counter() - t0
            sel = [s for s, l in zip(d.edges.segments, d.edges.levels) if l <= lv]
            pts = np.vstack(sel)
            cov = float(np.mean(cKDTree(ln.points).query(pts)[0] <= 3.0))
            st = ln.stats
            print(f"| {name} | {lv} | {cov:.3f} | {st['retraced_length'] / st['line_length']:.3f} "
                  f"| {st['line_length']:.0f} | {st['curls']} | {st['cusps']} | {t:.3f} |")
    print()


def scaling_table(paths, sizes):
    print("## Scaling over working sizes (motorcycle; one run each, seconds)\n")
    cols = ["bilateral", "fdog", "thinning", "classification", "graph", "delaunay", "merging",
            "eulerization", "fleury", "drawing"]
    print("| work size | edges | odd vertices | graph edges | " + " | ".join(cols) + " | total |")
    print("|---:|---:|---:|---:|" + "---:|" * (len(cols) + 1))
    for size in sizes:
        ph = dp.load_photo(paths["motorcycle"], size)
        d = dp.trace(ph)
        d.line(2)
        t = d.timings
        st = d.stats()
        print(f"| {size} | {st['detected_edges']} | {st['odd_vertices']} | {st['graph_edges']} | "
              + " | ".join(f"{t.get(c, 0):.3f}" for c in cols) + f" | {sum(t.values()):.3f} |")
    print()


def puzzle_table(paths, runs):
    from dotpuzzle.puzzle.page import pdf_bytes
    print("## Puzzles by difficulty (A4, orientation auto, classroom template; adult for expert)\n")
    print("| photo | difficulty | dots | fidelity p95 (mm) | labels clear of the line | "
          "overlaps | dots (s) | labels (s) | pdf (s) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    from dotpuzzle.puzzle.layout import check_puzzle
    for name, path in paths.items():
        d = dp.trace(path)
        for diff in ("easy", "medium", "hard", "expert"):
            tpl = "adult" if diff == "expert" else "classroom"
            d.timings.pop("dots", None)
            d.timings.pop("labels", None)
            pz = dp.make_puzzle(d, difficulty=diff, template=tpl)
            t0 = time.perf_counter()
            pdf_bytes(pz)
            tp = time.perf_counter() - t0
            c = check_puzzle(pz)
            print(f"| {name} | {diff} | {pz.n_dots} | {pz.stats['fidelity_p95_mm']:.2f} | "
                  f"{c['labels_clear_of_line']:.3f} | "
                  f"{c['label_label_overlaps'] + c['label_dot_overlaps']} | "
                  f"{d.timings.get('dots', 0):.3f} | {d.timings.get('labels', 0):.3f} | {tp:.3f} |")
    print()
    print("`dotpuzzle make PHOTO` as a whole process (median of %d, wall clock):\n" % runs)
    print("| photo | seconds |")
    print("|---|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in paths.items():
            ts = []
            for _ in range(runs):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "make", path, "-o",
                                os.path.join(tmp, "p.pdf")], check=True)
                ts.append(time.perf_counter() - t0)
            print(f"| {name} | {med(ts):.2f} |")
    print()


def reference_cpu():
    """CPU seconds of a fixed single-threaded job (a Python loop and a numpy sort), the
    yardstick that the make timings are divided by: on a shared machine both stretch
    together. (No BLAS: its threads spin on a busy machine and their CPU time with them.)"""
    a = np.random.default_rng(0).random(1_000_000, dtype=np.float32)
    c0 = time.process_time()
    total = 0
    for i in range(2_000_000):
        total += i * i
    for _ in range(4):
        np.sort(a)
    return time.process_time() - c0


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _make_process(path, out, env=None):
    """(CPU s, wall s) of one ``dotpuzzle make PATH -o OUT`` process."""
    c0, t0 = _child_cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "make", path, "-o", out],
                   check=True, env=env, stderr=subprocess.DEVNULL)
    return _child_cpu() - c0, time.perf_counter() - t0


def one_mp_photos(tmp):
    """benchmarks/batch.py's photos: scikit-image's chelsea and coffee at 1155x866, JPEG."""
    from PIL import Image
    from skimage import data
    paths = {}
    for name in ("chelsea", "coffee"):
        p = os.path.join(tmp, f"{name}-1mp.jpg")
        Image.fromarray(getattr(data, name)()).resize((1155, 866), Image.Resampling.LANCZOS) \
            .save(p, quality=90)
        paths[name] = p
    return paths


def speed_table(tmp, runs, first_runs=1):
    """Section 7: ``make`` as a warm process, in process, and its first run after install."""
    import dotpuzzle.api as api
    paths = one_mp_photos(tmp)
    out = os.path.join(tmp, "speed.pdf")
    print("## Speed of make on 1 MP photos (1155x866, work size 1024x768)\n")
    print(f"Load average at the start: {os.getloadavg()[0]:.1f}; "
          f"DOTPUZZLE_THREADS={os.environ.get('DOTPUZZLE_THREADS', 'unset')}\n")
    print("| photo | run | CPU s (median) | wall s (median) | yardstick CPU s | CPU / yardstick |")
    print("|---|---|---:|---:|---:|---:|")
    for name, path in paths.items():
        rows = {"warm process": [], "in process": [], "first run (empty cache)": []}
        _make_process(path, out)                        # the cache is written, if need be
        api.make(path)
        for _ in range(runs):
            ref = reference_cpu()
            rows["warm process"].append((*_make_process(path, out), ref))
            ref = reference_cpu()
            c0, t0 = time.process_time(), time.perf_counter()
            api.make(path)
            rows["in process"].append((time.process_time() - c0, time.perf_counter() - t0, ref))
        for _ in range(first_runs if name == "chelsea" else 0):
            cache = tempfile.mkdtemp(dir=tmp)
            ref = reference_cpu()
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            rows["first run (empty cache)"].append((*_make_process(path, out, env), ref))
            shutil.rmtree(cache)
        for run, xs in rows.items():
            if not xs:
                continue
            cpu, wall, ref = (med([x[i] for x in xs]) for i in range(3))
            ratio = med([x[0] / x[2] for x in xs])
            print(f"| {name} | {run} | {cpu:.2f} | {wall:.2f} | {ref:.3f} | {ratio:.1f} |")
    print(f"\nLoad average at the end: {os.getloadavg()[0]:.1f}\n")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 4096 scaling run")
    ap.add_argument("--only", help="comma-separated sections: stages,opencv,euler,path,"
                                   "drawing,scaling,puzzle,speed")
    ap.add_argument("--first-runs", type=int, default=1,
                    help="first runs (empty numba cache) per photo in the speed section")
    a = ap.parse_args(argv)
    only = set(a.only.split(",")) if a.only else None
    print(f"Machine: {machine()}\n")
    with tempfile.TemporaryDirectory() as tmp:
        paths = save_photos(tmp)
        rows = None
        if not only or "stages" in only or "opencv" in only:
            rows = stage_table(paths, a.runs)
        if not only or "opencv" in only:
            opencv_reference(paths, a.runs, rows)
        if not only or "euler" in only:
            eulerize_table(paths, a.runs)
        if not only or "path" in only:
            path_table(paths, a.runs)
        if not only or "drawing" in only:
            drawing_table(paths)
        if not only or "scaling" in only:
            scaling_table(paths, [512, 1024, 2048] + ([] if a.quick else [4096]))
        if not only or "puzzle" in only:
            puzzle_table(paths, a.runs)
        if not only or "speed" in only:
            speed_table(tmp, a.runs, a.first_runs)


if __name__ == "__main__":
    main()
