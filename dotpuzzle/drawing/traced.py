"""A photo traced: its edges, contour graph and walk, from which lines of any level come.

:class:`Drawing` is what :func:`dotpuzzle.api.trace` returns; puzzles and every detail level's
line are derived from one of them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import UsageError
from ..params import Params
from ..timing import Timings

if TYPE_CHECKING:
    from ..image.edges import Edges
    from ..image.load import Photo
    from ..walk.graph import Graph
    from ..walk.path import EulerPath
    from .line import Line

# The line's modules (scipy, rustworkx) are imported by the methods that draw: api.py and
# options.py import this module (Drawing, check_level) before make starts its model, so it
# must not load the later stages.


@dataclass(frozen=True)
class Drawing:
    """Everything the line of a photo is derived from; lines of any level come from it."""

    photo: Photo
    params: Params
    edges: Edges
    contour_graph: Graph
    path: EulerPath
    timings: dict = field(default_factory=dict, compare=False)
    ends: tuple | None = None       # the custom endpoints given, in working pixels
    subject: object = None          # the Subject a puzzle of it draws (make), if any
    details: tuple = ()             # given details printed as thin lines (working pixels)

    @property
    def levels(self) -> int:
        return self.params.levels

    def line(self, level: int | None = None, seed: int = 0, max_edges: int | None = None,
             span=None) -> Line:
        """The continuous line at ``level`` (default: the finest, n).

        ``max_edges`` keeps only that many of the most significant contour edges (the rest
        become auxiliary connections): how a puzzle fits its line to its number of dots. The
        line then runs from its first to its last kept edge, or over the walk's ``span``.
        """
        from .line import draw_line, kept_span, significant_edges
        level = self.levels if level is None else int(level)
        check_level(level, self.levels)
        t = Timings()
        with t("drawing"):
            keep = None if max_edges is None else \
                significant_edges(self.path.graph, level, max_edges)
            if span is None and keep is not None:
                span = kept_span(self.path.walk, keep)
            ln = draw_line(self.path.graph, self.path.walk, level, self.params, seed, keep, span)
        self.timings["drawing"] = self.timings.get("drawing", 0.0) + t["drawing"]
        return ln

    @property
    def frame(self):
        """The contours' extent in photo pixels (x0, y0, x1, y1)."""
        pts = self.to_source(np.vstack(self.path.graph.polylines))
        return (*pts.min(axis=0), *pts.max(axis=0))

    def puzzle_span(self, level: int, dots: int):
        """The walk stretch a puzzle of ``dots`` dots at ``level`` draws: give it to the puzzles
        of a differentiated set so that they all share their start and end."""
        from .line import kept_span, significant_edges
        keep = significant_edges(self.path.graph, level, puzzle_edges(dots))
        return kept_span(self.path.walk, keep)

    def to_source(self, xy):
        return self.photo.to_source(xy)

    def stats(self, line: Line | None = None) -> dict:
        """The contract's stats; with a line, its path and retraced lengths in photo pixels."""
        scale = float(np.mean(self.photo.scale))
        st = {"detected_edges": len(self.edges.segments)}
        st.update(self.path.stats)
        for key in ("auxiliary_length", "walk_length", "walk_retraced_length"):
            st[key] = round(st[key] * scale, 2)
        if line is not None:
            st["path_length"] = round(line.stats["line_length"] * scale, 2)
            st["retraced_length"] = round(line.stats["retraced_length"] * scale, 2)
            st["curls"] = line.stats["curls"]
            st["cusps"] = line.stats["cusps"]
        else:
            st["path_length"] = st["walk_length"]
            st["retraced_length"] = st["walk_retraced_length"]
        return st


def check_level(level, levels):
    """Refuse a detail level outside 1..``levels``.

    Raises
    ------
    UsageError
        ``level=4: must lie in 1..3 (the number of levels)``.
    """
    if not 1 <= level <= levels:
        raise UsageError(f"must lie in 1..{levels} (the number of levels)", param="level",
                         value=level)


def puzzle_edges(k: int) -> int:
    """Contour edges a puzzle of K dots can show: each needs about three dots of its own."""
    return max(3, k // 3)
