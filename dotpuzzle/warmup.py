"""``dotpuzzle warmup``: the engine run once on a made-up photo, a check of the installation.

Every kernel of the engine is compiled when the package is built (the ``.pyx`` files, Cython),
so a first run after an install compiles nothing and waits for nothing a later run does not
(docs/benchmarks.md, section 14): there is no cache to fill. What stays for ``warmup`` to do is
to show that the install works and how fast: it loads the shipped subject model's session,
then makes puzzles of a small made-up photo on the paths a default ``make`` takes (the subject
found, in a rectangle, the whole photo; medium and expert), and says how long each took. It
writes nothing.
"""
from __future__ import annotations

import time

import numpy as np


def _photo():
    """A 320x240 photo with a subject: an ellipse and a square on a shaded ground, a stripe."""
    y, x = np.mgrid[0:240, 0:320].astype(np.float32)
    rgb = np.empty((240, 320, 3), np.float32)
    rgb[...] = (0.75 - 0.25 * y / 240)[..., None] * np.array([0.9, 0.95, 1.0], np.float32)
    body = ((x - 150) / 70) ** 2 + ((y - 130) / 55) ** 2 < 1
    rgb[body] = (0.8, 0.3, 0.1)
    rgb[(abs(x - 185) < 22) & (abs(y - 120) < 22)] = (0.1, 0.2, 0.6)
    rgb[(abs(y - 200) < 4) & (x > 40) & (x < 280)] = (0.15, 0.15, 0.15)
    eye = ((x - 120) ** 2 + (y - 115) ** 2) < 64
    rgb[eye] = (1.0, 1.0, 1.0)
    return np.clip(rgb, 0, 1)


#: The made-up photo's runs: the subject found, in a rectangle (the model's two crops) and
#: the whole photo;
#: expert's labels' search
RUNS = (("auto", "medium"), ("auto", "expert"), ((60, 60, 260, 200), "medium"),
        ("all", "medium"))


def warm_up() -> tuple[float, float, int]:
    """Load the shipped subject model and run the engine on a made-up photo (:data:`RUNS`).

    Returns
    -------
    model_seconds : float
        Wall time the subject model's session took to load (0 without onnxruntime).
    engine_seconds : float
        Wall time of the runs.
    puzzles : int
        How many of the runs made a puzzle (a run with too little line for its dots is
        refused, as ``make`` would refuse it: it ran all the same).
    """
    from . import api
    from .errors import DotpuzzleError
    from .image.load import photo_from_array

    start = time.perf_counter()
    api.warm_subject_model()
    loaded = time.perf_counter()
    photo = photo_from_array(_photo(), path="warmup.png")
    made = 0
    for subject, difficulty in RUNS:
        try:
            api.make(photo, difficulty=difficulty, subject=subject, title="warmup")
            made += 1
        except (ValueError, DotpuzzleError):
            pass
    return loaded - start, time.perf_counter() - loaded, made
