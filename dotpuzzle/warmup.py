"""The engine's numba kernels compiled ahead: ``dotpuzzle warmup``, and the first run's notice.

numba compiles a kernel the first time it runs and keeps it in its cache (beside the package's
files, or in the user's cache folder where those are read-only); the cache is keyed to the
CPU and to the source files' times, so it cannot ship built with the package, and pip runs
nothing after an install. :func:`warm_up` runs the whole engine once on a small made-up photo
(the subject found, in a rectangle, the whole photo; medium and expert), which compiles every kernel a
default ``make`` calls; a parameter that takes another code path (``--set``) compiles its
kernels on its first use. The kernels that only ran for milliseconds are compiled with the
package instead (the ``.pyx`` files, docs/benchmarks.md section 14).
"""
from __future__ import annotations

import sys
import time

import numpy as np

#: What a command line says, once, when the first kernel starts compiling.
NOTICE = ("dotpuzzle: compiling the engine's kernels, once after an install "
          "(about 20 s; `dotpuzzle warmup` does it ahead)")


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


class _Compiles:
    """numba's compile events of dotpuzzle's kernels: counted, and ``on_first`` called at each
    (it says its notice once)."""

    def __init__(self, on_first=None):
        self.count = 0
        self.on_first = on_first

    def on_start(self, ev):
        if ev.data["dispatcher"].py_func.__module__.startswith("dotpuzzle."):
            if self.on_first is not None:
                self.on_first()
            self.count += 1

    def on_end(self, ev):
        pass


def _listen(on_first=None) -> _Compiles:
    from numba.core import event

    seen = _Compiles(on_first)
    listener = type("Listener", (event.Listener,), {"on_start": seen.on_start,
                                                    "on_end": seen.on_end})()
    event.register("numba:compile", listener)
    return seen


#: The notice's listener, registered once a process, and where it says the notice
_NOTICE = {"listening": False, "stream": None, "said": False}


def _say_notice():
    if not _NOTICE["said"]:
        _NOTICE["said"] = True
        # the stream looked up now: a test's (or a caller's) sys.stderr may since be closed
        print(NOTICE, file=_NOTICE["stream"] or sys.stderr, flush=True)


def announce_compiles(stream=None):
    """Say :data:`NOTICE` on ``stream`` (default: the stderr of the moment) when the next of
    dotpuzzle's kernels starts compiling in this process: a first run after an install is
    slow, and says why. One listener a process, however often this is called."""
    _NOTICE.update(stream=stream, said=False)
    if not _NOTICE["listening"]:
        _NOTICE["listening"] = True
        _listen(_say_notice)


def warm_up() -> tuple[int, float]:
    """Run the engine on a made-up photo so that numba compiles and caches its kernels.

    Returns
    -------
    compiled : int
        Kernels compiled now (0: the cache had them all).
    seconds : float
        Wall time taken.
    """
    from . import api
    from .errors import DotpuzzleError
    from .image.load import photo_from_array

    seen = _listen()
    start = time.perf_counter()
    photo = photo_from_array(_photo(), path="warmup.png")
    # the subject found, boxed (the graph cut) and the whole photo; expert's labels' search
    for subject, difficulty in (("auto", "medium"), ("auto", "expert"),
                                ((60, 60, 260, 200), "medium"), ("all", "medium")):
        try:
            api.make(photo, difficulty=difficulty, subject=subject, title="warmup")
        except (ValueError, DotpuzzleError):   # too little line for so many dots: it ran
            pass
    return seen.count, time.perf_counter() - start
