"""The solved puzzle's chords against human boundaries (BSDS500 protocol).

  python benchmarks/chords_bsds.py run --images DIR --gt DIR --scorer boundary_f.py
                                   --out DIR [--dotpuzzle CMD] [--maxdist 0.02] [-- make options]
  python benchmarks/chords_bsds.py compare BEFORE/per_image.csv AFTER/per_image.csv

``run`` makes a puzzle of every photo in ``--images`` (one ``make --json`` at a time, with the
options after ``--``), and draws what a correct solver draws, the straight chords between
consecutive dots (none into a dot with ``"jump": true``), as a 1-px boundary map at the photo's
size (``OUT/pred/ID.png``). The dots are page millimetres; ``page.picture_mm`` maps them back to
photo pixels (the contract). A JSON without it (0.1.0 fitted the line's own extent to the page)
is mapped by a ``draw --json`` of the same photo: its line is make's, in photo pixels, so the
two extents' centres and ``stats.scale_mm_per_px`` give the map (within a pixel).
The maps are scored with the scorer (``boundary_f.py``: its own output, pooled over the
photos, printed and kept in ``OUT/score.txt``) and photo by photo with its functions
(``OUT/per_image.csv``; the mean of the photos is printed too). Existing JSONs are reused, so
an interrupted run resumes. ``--overlay N`` writes the first N maps over their photos
(``OUT/overlay/``) to check the mapping by eye.

``--dotpuzzle`` is the command that runs dotpuzzle (default ``python -m dotpuzzle.cli.main``);
set ``PYTHONPATH`` to run another tree, e.g. an old version in a ``git worktree``.

``compare`` prints, of the photos in both files, how many have a higher, equal or lower
precision (and recall, F) in the second.
"""
from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.io as sio
from PIL import Image
from scipy import ndimage as ndi
from skimage.draw import line as draw_line


def dots_px(puzzle: dict, draw_json: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The dots in photo pixels (x, y) and whether each is reached by a jump."""
    xy = np.array([[d["x"], d["y"]] for d in puzzle["dots"]], float)
    jump = np.array([bool(d.get("jump", False)) for d in puzzle["dots"]])
    w, h = puzzle["source"]["width"], puzzle["source"]["height"]
    box = puzzle["page"].get("picture_mm")
    if box is not None:
        x0, y0, x1, y1 = box
        return (xy - [x0, y0]) * [w / (x1 - x0), h / (y1 - y0)], jump
    if draw_json is None:
        raise ValueError("no page.picture_mm: a draw --json of the photo is needed")
    mm, px = np.array(puzzle["path"], float), np.array(draw_json["path"], float)
    s = puzzle["stats"]["scale_mm_per_px"]
    c_mm = (mm.min(0) + mm.max(0)) / 2
    c_px = (px.min(0) + px.max(0)) / 2
    return (xy - c_mm) / s + c_px, jump


def chord_map(xy: np.ndarray, jump: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A boolean map of the chords dot i-1 -> dot i, 1 px wide (pixel (r, c) covers [c, c+1))."""
    h, w = shape
    out = np.zeros(shape, bool)
    ij = np.floor(xy).astype(int)
    ij[:, 0] = np.clip(ij[:, 0], 0, w - 1)
    ij[:, 1] = np.clip(ij[:, 1], 0, h - 1)
    for k in range(1, len(ij)):
        if jump[k]:
            continue
        rr, cc = draw_line(ij[k - 1, 1], ij[k - 1, 0], ij[k, 1], ij[k, 0])
        out[rr, cc] = True
    return out


def _run(cmd: list[str], log) -> float:
    t = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log.write(" ".join(shlex.quote(c) for c in cmd) + f"\n{r.stdout}")
    if r.returncode != 0:
        raise RuntimeError(f"{cmd[-1]}: exit {r.returncode}: {r.stdout.strip()[-300:]}")
    return time.perf_counter() - t


def _puzzle(photo: Path, out: Path, dp: list[str], make_opts: list[str], log) -> tuple:
    """make's JSON of ``photo`` (and draw's, when make's has no picture_mm), made if missing."""
    js = out / "json" / f"{photo.stem}.json"
    if not js.exists():
        _run(dp + ["make", str(photo), "-o", str(out / "pdf" / f"{photo.stem}.pdf"),
                   "--json", str(js), *make_opts], log)
    puzzle = json.loads(js.read_text())
    drawn = None
    if "picture_mm" not in puzzle["page"]:
        dj = out / "json" / f"{photo.stem}.draw.json"
        if not dj.exists():
            _run(dp + ["draw", str(photo), "-o", str(out / "pdf" / f"{photo.stem}.svg"),
                       "--json", str(dj)], log)
        drawn = json.loads(dj.read_text())
    return puzzle, drawn


def _overlay(photo: Path, pred: np.ndarray, xy: np.ndarray, path: Path):
    im = np.asarray(Image.open(photo).convert("RGB")).copy()
    im = (im * 0.6).astype(np.uint8)
    im[ndi.binary_dilation(pred)] = (255, 40, 40)
    ij = np.floor(xy).astype(int)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < im.shape[1]) & (ij[:, 1] >= 0) & (ij[:, 1] < im.shape[0])
    for x, y in ij[ok]:
        im[max(y - 2, 0):y + 3, max(x - 2, 0):x + 3] = (60, 255, 60)
    Image.fromarray(im).save(path)


def _load_scorer(path: str):
    spec = importlib.util.spec_from_file_location("boundary_f", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(a, make_opts: list[str]):
    out = Path(a.out)
    for sub in ("json", "pdf", "pred", "overlay"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    dp = shlex.split(a.dotpuzzle)
    scorer = _load_scorer(a.scorer)
    photos = sorted(p for p in Path(a.images).iterdir() if p.suffix.lower() in (".jpg", ".png"))
    rows, t0 = [], time.perf_counter()
    with open(out / "make.log", "a") as log:
        for n, photo in enumerate(photos):
            puzzle, drawn = _puzzle(photo, out, dp, make_opts, log)
            shape = (puzzle["source"]["height"], puzzle["source"]["width"])
            xy, jump = dots_px(puzzle, drawn)
            pred = chord_map(xy, jump, shape)
            Image.fromarray(pred.astype(np.uint8) * 255).save(out / "pred" / f"{photo.stem}.png")
            if n < a.overlay:
                _overlay(photo, pred, xy, out / "overlay" / f"{photo.stem}.png")
            mat = sio.loadmat(str(Path(a.gt) / f"{photo.stem}.mat"))["groundTruth"][0]
            gts = [g["Boundaries"][0, 0].astype(bool) for g in mat]
            c = scorer.counts(pred.astype(float), gts, np.array([0.5]), a.maxdist)[0]
            r, p, f = (float(v) for v in scorer.prf(c))
            rows.append(dict(id=photo.stem, dots=len(xy), jumps=int(jump.sum()),
                             fallback=int(bool(puzzle.get("subject", {}).get("fallback"))),
                             precision=round(p, 4), recall=round(r, 4), f=round(f, 4),
                             counts=" ".join(str(int(v)) for v in c)))
            print(f"{n + 1}/{len(photos)} {photo.stem} P={p:.3f} R={r:.3f} "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    with open(out / "per_image.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    score = subprocess.run([sys.executable, a.scorer, "--pred", str(out / "pred"), "--gt", a.gt,
                            "--thresholds", "128", "--maxdist", str(a.maxdist)],
                           stdout=subprocess.PIPE, text=True, check=True).stdout
    (out / "score.txt").write_text(score)
    print(score, end="")
    m = {k: np.mean([r[k] for r in rows]) for k in ("precision", "recall", "f")}
    print(f"mean of photos: P={m['precision']:.4f} R={m['recall']:.4f} F={m['f']:.4f} "
          f"photos={len(rows)} fallbacks={sum(r['fallback'] for r in rows)}")


def compare(a):
    def read(p):
        with open(p) as fh:
            return {r["id"]: r for r in csv.DictReader(fh)}
    before, after = read(a.before), read(a.after)
    ids = sorted(set(before) & set(after))
    for k in ("precision", "recall", "f"):
        d = np.array([float(after[i][k]) - float(before[i][k]) for i in ids])
        print(f"{k}: higher {int((d > 0).sum())}, equal {int((d == 0).sum())}, "
              f"lower {int((d < 0).sum())} of {len(ids)}; median change {np.median(d):+.4f}")


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    make_opts = []
    if "--" in argv:
        i = argv.index("--")
        argv, make_opts = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--images", required=True, help="the photos, ID.jpg")
    r.add_argument("--gt", required=True, help="BSDS500 groundTruth ID.mat files")
    r.add_argument("--scorer", required=True, help="path of boundary_f.py")
    r.add_argument("--out", required=True)
    r.add_argument("--dotpuzzle", default="python -m dotpuzzle.cli.main")
    r.add_argument("--maxdist", type=float, default=0.02)
    r.add_argument("--overlay", type=int, default=6, help="maps drawn over their photos")
    c = sub.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    a = ap.parse_args(argv)
    run(a, make_opts) if a.cmd == "run" else compare(a)


if __name__ == "__main__":
    main()
