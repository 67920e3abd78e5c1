"""The Python API: the whole pipeline in a few calls.

>>> import dotpuzzle as dp
>>> photo = dp.load_photo("samples/motorcycle.jpg")
>>> drawing = dp.trace(photo)                  # edges -> graph -> path, once per photo
>>> line = drawing.line(level=2)               # the continuous line at a detail level
>>> puzzle = dp.make_puzzle(drawing, level=2, difficulty="medium")
>>> dp.save_pdf(puzzle, "motorcycle.pdf")      # worksheet + answer key

Coordinates in the results of :class:`Drawing` are in working pixels; ``Drawing.to_source``
maps them to the photo's own pixels, which is what every output file uses.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .edges import Edges, detect_edges
from .errors import InputError, UsageError
from .graph import Graph, graph_from_edges
from .line import Line, draw_line, significant_edges
from .load import Photo, load_photo
from .params import Params
from .path import Path, find_path
from .timing import Timings


@dataclass(frozen=True)
class Drawing:
    """Everything the line of a photo is derived from; lines of any level come from it."""

    photo: Photo
    params: Params
    edges: Edges
    contour_graph: Graph
    path: Path
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def levels(self) -> int:
        return self.params.levels

    def line(self, level: int | None = None, seed: int = 0, max_edges: int | None = None) -> Line:
        """The continuous line at ``level`` (default: the finest, n).

        ``max_edges`` keeps only that many of the most significant contour edges (the rest
        become auxiliary connections): how a puzzle fits its line to its number of dots.
        """
        level = self.levels if level is None else int(level)
        check_level(level, self.levels)
        t = Timings()
        with t("drawing"):
            keep = None if max_edges is None else \
                significant_edges(self.path.graph, level, max_edges)
            ln = draw_line(self.path.graph, self.path.walk, level, self.params, seed, keep,
                           exact_ends=max_edges is None)
        self.timings["drawing"] = self.timings.get("drawing", 0.0) + t["drawing"]
        return ln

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
    if not 1 <= level <= levels:
        raise UsageError(f"--level {level}: must lie in 1..{levels} (the number of --levels)")


def _check_point(name, xy, photo: Photo):
    x, y = xy
    if not (0 <= x <= photo.width - 1 + 1e-9 and 0 <= y <= photo.height - 1 + 1e-9):
        raise UsageError(f"--{name} {x:g},{y:g}: outside the photo "
                         f"({photo.width}x{photo.height} pixels)")


def trace(photo, params: Params = Params(), start=None, end=None, work_size: int = 1024,
          keep_filtered: bool = False) -> Drawing:
    """Edges, graph and Eulerian path of a photo (sections 4-5 of the paper).

    Parameters
    ----------
    photo : Photo or path
        A loaded photo, or a file to load at ``work_size``.
    params : Params
    start, end : (x, y), optional
        Custom endpoints of the line in the photo's own pixels; both or neither.
    keep_filtered : bool
        Keep the filtered images F_i (for debug pictures).

    Raises
    ------
    InputError
        The photo has no contours to draw.
    UsageError
        Only one of start/end, or one outside the photo.
    """
    t = Timings()
    if not isinstance(photo, Photo):
        with t("load"):
            photo = load_photo(photo, work_size)
    if (start is None) != (end is None):
        raise UsageError("--start and --end go together: give both or neither")
    if start is not None:
        _check_point("start", start, photo)
        _check_point("end", end, photo)
        start, end = photo.to_work(start), photo.to_work(end)
    edges = detect_edges(photo.image, params, t, keep_filtered)
    if not edges.segments:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    with t("graph"):
        graph = graph_from_edges(edges, params)
    if graph.n_edges == 0:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    path = find_path(graph, params, start, end, t)
    return Drawing(photo=photo, params=params, edges=edges, contour_graph=graph, path=path,
                   timings=dict(t))
