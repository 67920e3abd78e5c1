"""The puzzle stage alone, from the same traced drawings: its outputs compared byte for byte
with another version's, and its time.

    python benchmarks/puzzle.py PHOTO_OR_FOLDER ... --cache DIR --out DIR
        [--difficulty easy,medium,hard,expert] [--template classroom,adult]
        [--compare OTHER_OUT] [--repeat N]

Each photo is traced once and its subject found (kept in ``--cache`` as a pickle, as
``benchmarks/labels.py`` keeps them, so that another version's run starts from the same
drawings), then made into a puzzle (``api.make_puzzle``, as ``make`` calls it) at each
difficulty and template. ``--out`` gets each puzzle's PDF, SVG and ``--json`` less its
timings (``STEM-DIFFICULTY-TEMPLATE.pdf|svg|json``). ``--compare`` compares every file
written with the one of the same name in another version's ``--out`` (``cmp``) and prints how
many differ. ``--repeat N`` makes each puzzle N times more and prints the median CPU seconds
of ``make_puzzle``. Run it once with ``PYTHONPATH`` at another checkout (the line ``code:``
says which package was imported) and once without, the same ``--cache``: the two versions'
bytes and times.
"""
from __future__ import annotations

import argparse
import filecmp
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

from labels import drawing_of, photos_of

from dotpuzzle import api
from dotpuzzle.puzzle.page import save_pdf, save_svg


def made(drawing, difficulty, template):
    """The drawing (its timings its own) and its puzzle, as ``api.make`` makes it."""
    tpl = api.check_make_options(difficulty=difficulty, template=template)
    d = replace(drawing, timings=dict(drawing.timings))
    return d, api.make_puzzle(d, None, None, difficulty, tpl, None, None, 0,
                              subject=d.subject, jumps="draw")


def write(d, pz, stem: Path):
    """The puzzle's PDF, SVG and JSON (less its timings, which differ run to run)."""
    save_pdf(pz, f"{stem}.pdf")
    save_svg(pz, f"{stem}.svg")
    out = api.result_json(d, puzzle=pz)
    out.pop("timings", None)
    Path(f"{stem}.json").write_text(json.dumps(out, sort_keys=True, default=str))
    return [Path(f"{stem}.{ext}") for ext in ("pdf", "svg", "json")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("photos", nargs="+")
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--difficulty", default="medium,expert")
    ap.add_argument("--template", default="classroom")
    ap.add_argument("--compare", type=Path, help="another version's --out")
    ap.add_argument("--repeat", type=int, default=0)
    a = ap.parse_args(argv)
    print(f"code: {Path(api.__file__).parent}")
    a.out.mkdir(parents=True, exist_ok=True)
    files, differ, rows = 0, [], []
    for photo in photos_of(a.photos):
        drawing = drawing_of(photo, "auto", a.cache)
        for diff in a.difficulty.split(","):
            for tname in a.template.split(","):
                d, pz = made(drawing, diff, tname)
                for f in write(d, pz, a.out / f"{photo.stem}-{diff}-{tname}"):
                    files += 1
                    if a.compare is not None and not (
                            (a.compare / f.name).exists()
                            and filecmp.cmp(f, a.compare / f.name, shallow=False)):
                        differ.append(f.name)
                cpu = []
                for _ in range(a.repeat):
                    t0 = time.process_time()
                    made(drawing, diff, tname)
                    cpu.append(time.process_time() - t0)
                if cpu:
                    rows.append(statistics.median(cpu))
                    print(f"| {photo.stem}-{diff}-{tname} | {pz.n_dots} | {rows[-1]:.3f} |",
                          flush=True)
    print(f"{files} files written to {a.out}")
    if a.compare is not None:
        print(f"compared with {a.compare}: {len(differ)} of {files} differ"
              + "".join(f"\n  {n}" for n in differ))
    if rows:
        print(f"puzzle stage: {sum(rows):.3f} CPU s in all (medians of {a.repeat})")


if __name__ == "__main__":
    main()
