"""Whether every number reads as its own: misattached and merged numbers, and what keeping
them apart costs (dots, numbers on the line, type size), puzzle by puzzle.

    python benchmarks/labels.py PHOTO_OR_FOLDER ... [--difficulty easy,medium,hard,expert]
        [--subject STEM=X0,Y0,X1,Y1] [--template NAME] [--out DIR] [--cache DIR] [--pdf]
        [--repeat N]

Each photo is traced once (its drawing and subject kept in ``--cache`` as a pickle, so that
a second run, of other code for the puzzle stage, starts from the same drawings), then made
into a puzzle at each difficulty. ``--out`` keeps each puzzle's ``--json`` (and with
``--pdf`` its PDF), as ``dotpuzzle make`` writes them. Prints one row per puzzle and the
totals: dots (asked), numbers misattached and pairs merged by the project's own check
(:func:`dotpuzzle.puzzle.layout.check_puzzle`), numbers on the line, the type size, the
labels stage's time. With ``--repeat N``, each puzzle is made N times more and the median
CPU seconds of the whole puzzle stage (``api.make_puzzle``) printed too: comparable under
load, and, with ``PYTHONPATH`` set to another checkout (the line ``code:`` says which was
imported) and the same ``--cache``, between two versions of the code.
"""
from __future__ import annotations

import argparse
import pickle
import statistics
import time
from dataclasses import replace
from pathlib import Path

from dotpuzzle import api
from dotpuzzle.puzzle.layout import check_puzzle

PHOTOS = (".jpg", ".jpeg", ".png")


def photos_of(paths):
    out = []
    for p in map(Path, paths):
        out += sorted(f for f in p.iterdir() if f.suffix.lower() in PHOTOS) if p.is_dir() \
            else [p]
    return out


def drawing_of(photo: Path, subject, cache: Path | None):
    """The photo traced, its subject found: from ``cache`` if there."""
    key = cache / f"{photo.stem}.pkl" if cache else None
    if key is not None and key.exists():
        return pickle.loads(key.read_bytes())
    drawing = api.traced_with_subject(api.load_photo(str(photo), 1024), api.Params(), subject,
                                      api.model_for(None, subject))
    if key is not None:
        cache.mkdir(parents=True, exist_ok=True)
        key.write_bytes(pickle.dumps(drawing))
    return drawing


def one(drawing, difficulty, out: Path | None, name, pdf, template=None, repeat=0):
    """A puzzle of ``drawing`` at ``difficulty`` as ``api.make`` makes it: its row; with
    ``repeat``, the median CPU seconds of so many more makes."""
    tpl = api.check_make_options(difficulty=difficulty, template=template)

    def make():
        d = replace(drawing, timings=dict(drawing.timings))
        return d, api.make_puzzle(d, None, None, difficulty, tpl, None, None, 0,
                                  subject=d.subject, jumps="draw")
    d, pz = make()
    cpu = []
    for _ in range(repeat):
        t0 = time.process_time()
        make()
        cpu.append(time.process_time() - t0)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if pdf:
            from dotpuzzle.puzzle.page import save_pdf
            t0 = time.perf_counter()
            save_pdf(pz, out / f"{name}.pdf")
            d.timings["pdf"] = time.perf_counter() - t0
        api.save_json(api.result_json(d, puzzle=pz), out / f"{name}.json")
    c = check_puzzle(pz)
    return {"name": name, "dots": pz.n_dots, "asked": pz.stats.get("dots_asked"),
            "misattached": c.get("labels_misattached", -1), "merged": c.get("labels_merged", -1),
            "on_line": round((1 - c["labels_clear_of_line"]) * pz.n_dots),
            "pt": pz.label_font_pt, "r": pz.dot_radius_mm,
            "labels_s": d.timings.get("labels", 0.0) - drawing.timings.get("labels", 0.0),
            "cpu_s": statistics.median(cpu) if cpu else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("photos", nargs="+")
    ap.add_argument("--difficulty", default="medium")
    ap.add_argument("--subject", action="append", default=[], help="STEM=X0,Y0,X1,Y1")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--cache", type=Path)
    ap.add_argument("--pdf", action="store_true")
    ap.add_argument("--template", help="default: classroom")
    ap.add_argument("--repeat", type=int, default=0,
                    help="make each puzzle N times more: the median CPU s of the stage")
    a = ap.parse_args(argv)
    print(f"code: {Path(api.__file__).parent}")
    rects = {s.split("=")[0]: tuple(float(v) for v in s.split("=")[1].split(","))
             for s in a.subject}
    rows = []
    extra = (" puzzle CPU s |", "---|") if a.repeat else ("", "")
    print("| puzzle | dots (asked) | misattached | merged | on line | pt | r mm | labels s |"
          + extra[0])
    print("|---|---|---|---|---|---|---|---|" + extra[1])
    for photo in photos_of(a.photos):
        drawing = drawing_of(photo, rects.get(photo.stem, "auto"), a.cache)
        for diff in a.difficulty.split(","):
            r = one(drawing, diff, a.out, f"{photo.stem}-{diff}", a.pdf, a.template, a.repeat)
            rows.append(r)
            cpu = f" {r['cpu_s']:.3f} |" if a.repeat else ""
            print(f"| {r['name']} | {r['dots']} ({r['asked']}) | {r['misattached']} | "
                  f"{r['merged']} | {r['on_line']} | {r['pt']} | {r['r']} | "
                  f"{r['labels_s']:.2f} |{cpu}", flush=True)
    n = max(len(rows), 1)
    print(f"\n{len(rows)} puzzles: dots {sum(r['dots'] for r in rows)} of "
          f"{sum(r['asked'] or 0 for r in rows)} asked; misattached "
          f"{sum(r['misattached'] for r in rows)} (in {sum(r['misattached'] > 0 for r in rows)}"
          f"), merged {sum(r['merged'] for r in rows)} (in "
          f"{sum(r['merged'] > 0 for r in rows)}); on the line "
          f"{sum(r['on_line'] for r in rows)}; labels {sum(r['labels_s'] for r in rows) / n:.2f}"
          f" s a puzzle")
    if a.repeat:
        print(f"puzzle stage: {sum(r['cpu_s'] for r in rows):.3f} CPU s in all (medians of "
              f"{a.repeat})")


if __name__ == "__main__":
    main()
