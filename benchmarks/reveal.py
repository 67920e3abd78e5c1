"""Puzzles that reveal their picture: what each difficulty's puzzle is, photo by photo.

    python benchmarks/reveal.py [--photos DIR] [--difficulties easy,medium,hard,expert]
                                [--subject auto|all] > out.md

For the three samples (and every photo in ``--photos``, e.g. a study's photos), ``make`` at
each difficulty with the defaults, in one process: dots asked and placed, the line-to-chord
deviation p95 (``stats.fidelity_p95_mm``), the auxiliary share of the line
(``auxiliary_length / path_length``, as the contract's check computes it), the numbers'
size, how many numbers are unplaced or on the line, given details, whether the subject fell
back, and the seconds of ``make`` (in-process, warm: a first run of each photo is thrown
away). Prints a Markdown table per difficulty and a summary line each. ``--subject all``
makes every puzzle of the whole photo (what ``auto`` falls back to).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import dotpuzzle as dp
from dotpuzzle.api import result_json

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def one(path, difficulty, subject="auto"):
    t = time.perf_counter()
    d, pz = dp.make(str(path), difficulty=difficulty, subject=subject)
    secs = time.perf_counter() - t
    st = result_json(d, puzzle=pz)["stats"]
    on_line = round((1 - st["labels_clear_of_line"]) * pz.n_dots)
    return {"photo": Path(path).stem, "dots": pz.n_dots, "asked": st["dots_asked"],
            "fid": st["fidelity_p95_mm"],
            "aux": st["auxiliary_length"] / max(st["path_length"], 1e-9),
            "pt": pz.label_font_pt, "bad": st["labels_unplaced"] + on_line,
            "details": len(pz.details_mm), "fallback": bool(pz.subject.get("fallback")),
            "s": secs}


def table(rows, difficulty):
    print(f"\n### {difficulty}\n")
    print("| photo | dots (asked) | fidelity p95 mm | auxiliary | numbers pt | numbers unplaced"
          " or on the line | given details | fell back | s |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---:|")
    for r in rows:
        print(f"| {r['photo']} | {r['dots']} ({r['asked']}) | {r['fid']:.2f} | {r['aux']:.1%} | "
              f"{r['pt']:g} | {r['bad']} | {r['details']} | {'yes' if r['fallback'] else ''} | "
              f"{r['s']:.2f} |")
    fid = [r["fid"] for r in rows]
    aux = [r["aux"] for r in rows]
    limit = 4.0 if difficulty == "easy" else 2.0
    print(f"\n{difficulty}: fidelity p95 median {statistics.median(fid):.2f} / max {max(fid):.2f}"
          f" mm ({sum(f > limit for f in fid)} over {limit:g}); auxiliary median "
          f"{statistics.median(aux):.1%} / max {max(aux):.1%} ({sum(a > 0.10 for a in aux)} over"
          f" 10%); numbers clear on {sum(r['bad'] <= 0.02 * r['dots'] for r in rows)} of "
          f"{len(rows)}; exactly K on {sum(r['dots'] == r['asked'] for r in rows)}; seconds "
          f"median {statistics.median(r['s'] for r in rows):.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", help="a folder of more photos (.jpg, .png)")
    ap.add_argument("--difficulties", default="easy,medium,hard,expert")
    ap.add_argument("--subject", default="auto", choices=("auto", "all"),
                    help="all: every puzzle of the whole photo")
    a = ap.parse_args(argv)
    paths = sorted(SAMPLES.glob("*.jpg"))
    if a.photos:
        paths += sorted(p for p in Path(a.photos).iterdir()
                        if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    for p in paths[:1]:
        dp.make(str(p))                          # imports and numba's cache, not timed
    for diff in a.difficulties.split(","):
        table([one(p, diff, a.subject) for p in paths], diff)
    return 0


if __name__ == "__main__":
    sys.exit(main())
