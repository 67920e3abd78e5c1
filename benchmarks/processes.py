"""Issue 24's targets as whole processes, one or more installed versions side by side.

    python benchmarks/processes.py [--venv NAME=DIR ...] [--runs 3] [--first-runs 2]

Each ``--venv`` is a virtual environment with dotpuzzle installed as a user installs it
(``pip install .``; default: this interpreter's). For each, in turn (version A, B, A, B, ...,
so that a change in the machine's load falls on both), the wall and CPU seconds (user + sys
of the process and its children) of:

- ``import dotpuzzle``, ``import dotpuzzle.api`` and ``dotpuzzle --help``;
- the first ``dotpuzzle make`` after an install of a 1 MP photo (1155x866: numba's cache beside
  the installed package emptied first, so every numba kernel compiles; Cython kernels were
  built at install);
- ``dotpuzzle warmup`` on an empty cache, where the version has it;
- a warm ``make`` of the 1 MP photo at the default difficulty (the classroom template's: easy,
  30 dots; rows before 2026-12-24's late night called it "medium") and at expert;
- a warm ``make`` of a 12 MP photo (4000x3000, the same picture), at the default work size.

Prints a Markdown table of medians with the load average before and after each row's runs,
and with two or more versions the median of each run's wall ratio to the first version's
(the runs paired as they alternate, so that a change of load falls on both). ``--only
WORDS`` keeps the measures whose name holds one of them (``--only import,help,warm make
(default``).
"""
from __future__ import annotations

import argparse
import glob
import os
import resource
import subprocess
import sys
import tempfile
import time


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


# every process runs in a folder of its own: ``python -c`` puts the current folder first on
# sys.path, and in a checkout that would import the checkout's package, not the installed one
HOME = tempfile.mkdtemp()


def run(argv):
    """(wall s, CPU s) of one process; raises on a non-zero exit."""
    c0, t0 = _child_cpu(), time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=HOME)
    return time.perf_counter() - t0, _child_cpu() - c0


def package_dir(python):
    code = "import dotpuzzle, os; print(os.path.dirname(dotpuzzle.__file__))"
    return subprocess.run([python, "-c", code], check=True, capture_output=True, text=True,
                          cwd=HOME).stdout.strip()


def clear_numba_cache(pkg):
    """numba's cache of an installed package: __pycache__/*.nbi, *.nbc beside its modules."""
    for pattern in ("*.nbi", "*.nbc"):
        for f in glob.glob(os.path.join(pkg, "**", "__pycache__", pattern), recursive=True):
            os.remove(f)


def photos(tmp):
    from PIL import Image
    from skimage import data
    img = Image.fromarray(data.chelsea())
    one, twelve = os.path.join(tmp, "chelsea-1mp.jpg"), os.path.join(tmp, "chelsea-12mp.jpg")
    img.resize((1155, 866), Image.Resampling.LANCZOS).save(one, quality=90)
    img.resize((4000, 3000), Image.Resampling.LANCZOS).save(twelve, quality=90)
    return one, twelve


def has_warmup(dp):
    return subprocess.run([dp, "warmup", "--help"], capture_output=True, cwd=HOME).returncode == 0


def measures(python, dp, pkg, one, twelve, out):
    """name -> a function running that measure once, (wall, cpu)."""
    make = [dp, "make", one, "-o", out]

    def first():
        clear_numba_cache(pkg)
        return run(make)

    def warmup():
        clear_numba_cache(pkg)
        return run([dp, "warmup"])

    m = {"import dotpuzzle": lambda: run([python, "-c", "import dotpuzzle"]),
         "import dotpuzzle.api": lambda: run([python, "-c", "import dotpuzzle.api"]),
         "dotpuzzle --help": lambda: run([dp, "--help"]),
         "first make after install": first}
    if has_warmup(dp):
        m["warmup, empty cache"] = warmup
    m.update({"warm make (default: easy)": lambda: run(make),
              "warm make (expert)": lambda: run(make + ["--difficulty", "expert"]),
              "warm make, 12 MP photo": lambda: run([dp, "make", twelve, "-o", out])})
    return m


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--venv", action="append", default=[], metavar="NAME=DIR")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--first-runs", type=int, default=2)
    ap.add_argument("--only", default="", help="comma-separated parts of the measures' names")
    a = ap.parse_args(argv)
    venvs = [v.split("=", 1) for v in a.venv] or [("this", os.path.dirname(
        os.path.dirname(sys.executable)))]
    tmp = HOME
    one, twelve = photos(tmp)
    out = os.path.join(tmp, "p.pdf")
    table = {}
    for name, d in venvs:
        python, dp = os.path.join(d, "bin", "python"), os.path.join(d, "bin", "dotpuzzle")
        pkg = package_dir(python)
        table[name] = measures(python, dp, pkg, one, twelve, out)
        run([dp, "make", one, "-o", out])                   # the cache written, if need be
    rows = list(dict.fromkeys(k for m in table.values() for k in m))
    if a.only:
        rows = [r for r in rows if any(w.strip() in r for w in a.only.split(","))]
    names = [n for n, _ in venvs]
    print("| measure | load | " + " | ".join(f"{n} wall s | {n} CPU s" for n in names)
          + "".join(f" | {n}/{names[0]} wall" for n in names[1:]) + " |")
    print("|---|---|" + "---:|---:|" * len(names) + "---:|" * (len(names) - 1))
    for row in rows:
        n_runs = a.first_runs if row.startswith(("first", "warmup")) else a.runs
        got = {n: [] for n in names}
        load0 = os.getloadavg()[0]
        for _ in range(n_runs):
            for n in names:
                if row in table[n]:
                    got[n].append(table[n][row]())
        if row.startswith(("first", "warmup")):        # leave every cache warm again
            for n, d in venvs:
                run([os.path.join(d, "bin", "dotpuzzle"), "warmup"] if row in table[n]
                    and "warmup, empty cache" in table[n] else
                    [os.path.join(d, "bin", "dotpuzzle"), "make", one, "-o", out])
        cells = []
        for n in names:
            xs = got[n]
            if not xs:
                cells.append("| ")
                continue
            w = sorted(x[0] for x in xs)[len(xs) // 2]
            c = sorted(x[1] for x in xs)[len(xs) // 2]
            cells.append(f"{w:.2f} | {c:.2f}")
        for n in names[1:]:
            pairs = [b[0] / a0[0] for a0, b in zip(got[names[0]], got[n])]
            cells.append(f"{sorted(pairs)[len(pairs) // 2]:.2f}" if pairs else "")
        print(f"| {row} | {load0:.1f}-{os.getloadavg()[0]:.1f} | " + " | ".join(cells) + " |",
              flush=True)


if __name__ == "__main__":
    main()
