"""The edge stage's kernels in one process, this version against another (issue 24).

    python benchmarks/edge_stage.py [--base DIR] [--rounds 5] [--threads N]

Times, on the 1 MP photo of processes.py (scikit-image's chelsea at 1155x866, working size
1024x768, default parameters), each step of the edge stage as ``detect_edges`` runs it: the
CIELAB conversion, the bilateral filter of the three levels, the edge tangent flow and the
iterated FDoG, and their sum. With ``--base DIR`` (the ``dotpuzzle`` folder of another
version, with its kernels built), that version's ``image/`` is copied under another package
name and timed in the same process, the two alternating round by round, so that the ratios
compare the code and not the machine's load. Prints a Markdown table of medians (wall and
CPU seconds of the process, threads included) and the ratios new / base.
"""
from __future__ import annotations

import argparse
import importlib
import os
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np


def load_version(folder, name):
    """The ``image`` subpackage of the package in ``folder``, imported as ``name``."""
    tmp = tempfile.mkdtemp()
    shutil.copytree(folder, os.path.join(tmp, name),
                    ignore=shutil.ignore_patterns("__pycache__", "*.c"))
    sys.path.insert(0, tmp)
    return importlib.import_module(f"{name}.image.edges")


def photo():
    from PIL import Image
    from skimage import data
    img = Image.fromarray(data.chelsea()).resize((1155, 866), Image.Resampling.LANCZOS)
    img = img.resize((1024, 768), Image.Resampling.LANCZOS)
    return (np.asarray(img, np.float32) / 255.0).copy()


def steps(edges_module, image, params):
    """[(step name, function of no argument)] of the edge stage, in detect_edges' order."""
    m = edges_module
    fdog = importlib.import_module(m.__name__.rsplit(".", 1)[0] + ".fdog")
    state = {}

    def lab():
        state["planes"] = m.rgb_to_lab_planes(image, m.LAB_SCALE)

    def bilateral():
        state["f"] = [m.edge_map(state["planes"], params, i) / m.LAB_SCALE
                      for i in range(1, params.levels + 1)]

    def etf():
        state["flow"] = [fdog.edge_tangent_flow(f[0], params.etf_radius, params.etf_iterations,
                                                params.etf_eta) for f in state["f"]]

    def fdog_step():
        state["maps"] = [fdog.fdog_edges(f[0], tx, ty, params.sigma_c, params.sigma_m,
                                         params.rho, params.tau, params.fdog_iterations,
                                         params.dog_truncate, params.tau_mode,
                                         params.dog_sampling, params.flow_sampling)[0]
                         for f, (tx, ty) in zip(state["f"], state["flow"])]
    return [("CIELAB", lab), ("bilateral (3 levels)", bilateral), ("ETF", etf),
            ("FDoG", fdog_step)], state


def timed(fn):
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", help="the dotpuzzle folder of the version to compare with")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, help="DOTPUZZLE_THREADS for both (default: unset)")
    a = ap.parse_args(argv)
    if a.threads:
        os.environ["DOTPUZZLE_THREADS"] = str(a.threads)
    import dotpuzzle
    from dotpuzzle.image import edges as new
    versions = {"new": new}
    if a.base:
        versions = {"base": load_version(a.base, "dotpuzzle_base"), "new": new}
    image = photo()
    times = {v: {} for v in versions}
    maps = {}
    for r in range(a.rounds + 1):                 # round 0 warms up (numba compiles there)
        for v, module in versions.items():
            params = sys.modules[module.__name__.rsplit(".", 2)[0] + ".params"].Params()
            fns, state = steps(module, image, params)
            for name, fn in fns:
                wall, cpu = timed(fn)
                if r:
                    times[v].setdefault(name, []).append((wall, cpu))
            maps[v] = state["maps"]
    names = [n for n, _ in steps(new, image, dotpuzzle.Params())[0]]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# {a.rounds} rounds, load average {load:.1f} at the end, threads "
          f"{os.environ.get('DOTPUZZLE_THREADS', 'one per core')}")
    head = "| step |" + "".join(f" {v} wall s | {v} CPU s |" for v in versions)
    if a.base:
        head += " wall new / base | CPU new / base |"
    print(head)
    print("|---|" + "---:|" * (head.count("|") - 2))
    for name in names + ["edge stage"]:
        row, med = f"| {name} |", {}
        for v in versions:
            xs = times[v][name] if name != "edge stage" else [
                tuple(map(sum, zip(*(times[v][n][k] for n in names))))
                for k in range(a.rounds)]
            med[v] = (statistics.median(x[0] for x in xs), statistics.median(x[1] for x in xs))
            row += f" {med[v][0]:.3f} | {med[v][1]:.3f} |"
        if a.base:
            row += (f" {med['new'][0] / med['base'][0]:.2f} |"
                    f" {med['new'][1] / med['base'][1]:.2f} |")
        print(row)
    if a.base:
        changed = [int((b != n).sum()) for b, n in zip(maps["base"], maps["new"])]
        print(f"\nedge pixels that differ, M_1..M_n: {changed} of "
              f"{[int(m.sum()) for m in maps['base']]}")


if __name__ == "__main__":
    main()
