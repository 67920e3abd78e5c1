"""Stage timings, named after Table 1 of the paper where it has the stage."""
from __future__ import annotations

import contextlib
import time


class Timings(dict):
    """A dict of stage -> seconds with a context manager that adds to it."""

    @contextlib.contextmanager
    def __call__(self, stage):
        t = time.perf_counter()
        try:
            yield
        finally:
            self[stage] = self.get(stage, 0.0) + time.perf_counter() - t
