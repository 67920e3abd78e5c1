"""make's trace and subject, in turn (as before issue 24) or beside each other, in one process.

    python benchmarks/overlap.py [--photo FILE] [--runs 4] [VARIANT ...]

A variant is ``turn`` or ``beside``, the subject model's intra-op threads and the image kernels'
threads while the model runs: ``beside11`` (make's split on two cores), ``turn12`` (before:
the model on one thread, the kernels on every core), ``beside22`` ... (default: all eight).
Each variant runs once to warm up, then ``--runs`` times, the variants in turn in each round so
that a change in the machine's load falls on all; prints the median wall and CPU seconds
(this process's, every thread's) and the load average. The bytes do not depend on the
variant (the tests hold make's to those in turn).
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

from dotpuzzle import api
from dotpuzzle.image import rows
from dotpuzzle.params import Params
from dotpuzzle.subject import model as stage
from dotpuzzle.subject.zoo import shipped_model

VARIANTS = [f"{o}{m}{k}" for o in ("turn", "beside") for m in (1, 2) for k in (1, 2)]


def sessions():
    """The shipped model's session on 1 and 2 intra-op threads."""
    path, made = str(shipped_model().path), {}
    for m in (1, 2):
        made[m] = stage._session(path, m)
    return made


def photo_of(path):
    if path:
        return api.load_photo(path)
    from PIL import Image
    from skimage import data
    from dotpuzzle.image.load import photo_from_array
    import numpy as np
    img = Image.fromarray(data.chelsea()).resize((1155, 866), Image.Resampling.LANCZOS)
    return photo_from_array(np.asarray(img, np.float32) / 255, "chelsea-1mp")


def one(variant, photo, made):
    order, m, k = variant[:-2], int(variant[-2]), int(variant[-1])
    stage.session = lambda path, n=None: made[m]
    if order == "beside":
        return api.traced_with_subject(photo, Params(), "auto", shipped_model(), kernels=k)
    lift = rows.share(k)
    try:
        drawing = api.trace(photo, Params())
    finally:
        lift()
    found = api.photo_subject(drawing.photo, "auto", shipped_model())
    return replace(drawing, subject=found)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--photo")
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("variants", nargs="*", metavar="VARIANT")
    a = ap.parse_args(argv)
    a.variants = a.variants or VARIANTS
    if set(a.variants) - set(VARIANTS):
        ap.error(f"a variant is one of {', '.join(VARIANTS)}")
    photo, made = photo_of(a.photo), sessions()
    got = {v: [] for v in a.variants}
    load0 = os.getloadavg()[0]
    for r in range(a.runs + 1):
        for v in a.variants:
            t0, c0 = time.perf_counter(), sum(os.times()[:2])
            one(v, photo, made)
            if r:
                got[v].append((time.perf_counter() - t0, sum(os.times()[:2]) - c0))
    print(f"load average {load0:.1f}-{os.getloadavg()[0]:.1f}, {os.cpu_count()} CPUs, "
          f"{a.runs} runs")
    base = statistics.median(x[0] for x in got[a.variants[0]])
    for v in a.variants:
        w = statistics.median(x[0] for x in got[v])
        c = statistics.median(x[1] for x in got[v])
        print(f"{v:9s} wall {w:.2f} s ({w / base:.2f}x {a.variants[0]})  CPU {c:.2f} s")


if __name__ == "__main__":
    main()
