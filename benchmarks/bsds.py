"""Score dotpuzzle's edge maps (or its level-n line) on BSDS500-style data.

    python benchmarks/bsds.py --images DIR --gt DIR --scorer boundary_f.py [--limit N]
                              [--what edges|line] [--set NAME=VALUE ...]

For ``edges`` each photo's classified segments are drawn at the photo's size with the levels
as strengths (level 1 = 255, level n = 255/n), and the scorer is run with one threshold per
level, so its line for threshold t is the map of levels <= n + 1 - t * n / 255. For ``line``
the level-n continuous line is drawn 1 px wide. Prints the scorer's output.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from PIL import Image, ImageDraw

import dotpuzzle as dp
from dotpuzzle.params import parse_set_options


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", required=True)
    ap.add_argument("--gt", required=True)
    ap.add_argument("--scorer", required=True, help="path of boundary_f.py")
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--what", choices=("edges", "line"), default="edges")
    ap.add_argument("--work-size", type=int, default=1024)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", help="keep the PNGs here")
    a = ap.parse_args(argv)
    params = dp.Params().replace_from_strings(parse_set_options(a.set))
    names = sorted(f for f in os.listdir(a.images) if f.lower().endswith((".jpg", ".png")))
    if a.limit:
        names = names[: a.limit]
    out = a.out or tempfile.mkdtemp(prefix="bsds-")
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    n = params.levels
    for name in names:
        photo = dp.load_photo(os.path.join(a.images, name), a.work_size)
        img = Image.new("L", (photo.width, photo.height), 0)
        draw = ImageDraw.Draw(img)
        if a.what == "edges":
            edges = dp.detect_edges(photo.image, params)
            order = np.argsort(-edges.levels, kind="stable")
            for k in order:
                pts = photo.to_source(edges.segments[k])
                value = int(round(255 * (n + 1 - edges.levels[k]) / n))
                draw.line([tuple(p) for p in pts], fill=value, width=1)
        else:
            line = dp.trace(photo, params).line(n)
            pts = photo.to_source(line.points)
            draw.line([tuple(p) for p in pts], fill=255, width=1)
        img.save(os.path.join(out, os.path.splitext(name)[0] + ".png"))
    elapsed = time.perf_counter() - t0
    th = ",".join(str(round(255 * (n + 1 - i) / n - 1)) for i in range(n, 0, -1)) \
        if a.what == "edges" else "128"
    print(f"# {len(names)} photos in {elapsed:.1f} s; thresholds {th}", flush=True)
    subprocess.run([sys.executable, a.scorer, "--pred", out, "--gt", a.gt, "--thresholds", th],
                   check=True)


if __name__ == "__main__":
    main()
