"""The contract's ``--json`` objects of ``edges``, ``draw`` and ``make``, and their writing.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .drawing.line import Line
    from .drawing.traced import Drawing
    from .image.edges import Edges
    from .image.load import Photo


def _pts(a, nd):
    return [[round(float(x), nd), round(float(y), nd)] for x, y in a]


def _timings_json(timings):
    tm = {k: round(v, 4) for k, v in timings.items()}
    tm["total"] = round(sum(timings.values()), 4)
    return tm


def edges_json(photo: Photo, edges: Edges, timings) -> dict:
    """The contract's ``--json`` object of ``dotpuzzle edges``."""
    n = edges.n_levels
    stats = {"detected_edges": len(edges.segments), "odd_vertices": 0, "graph_edges": 0,
             "duplicate_edges": 0, "auxiliary_edges": 0, "path_length": 0.0,
             "retraced_length": 0.0,
             "per_level": {str(i): int((edges.levels == i).sum()) for i in range(1, n + 1)}}
    return {"version": 1,
            "source": {"path": photo.path, "width": photo.width, "height": photo.height},
            "levels": n, "level": n, "timings": _timings_json(timings), "stats": stats,
            "segments": [{"level": int(lv), "points": _pts(photo.to_source(s), 2)}
                         for s, lv in zip(edges.segments, edges.levels)]}


def result_json(drawing: Drawing, line: Line | None = None, puzzle=None, timings=None) -> dict:
    """The contract's ``--json`` object for a drawing (``draw``) or a puzzle (``make``)."""
    from .puzzle.layout import check_puzzle
    ph = drawing.photo
    tm = _timings_json(drawing.timings if timings is None else timings)
    level = puzzle.level if puzzle is not None else (line.level if line is not None else None)
    out = {"version": 1, "source": {"path": ph.path, "width": ph.width, "height": ph.height},
           "levels": drawing.levels, "level": level, "timings": tm,
           "stats": drawing.stats(line if puzzle is None else None)}
    if puzzle is None:
        out["segments"] = [{"level": int(lv), "points": _pts(ph.to_source(s), 2)}
                           for s, lv in zip(drawing.edges.segments, drawing.edges.levels)]
        if line is not None:
            pts = ph.to_source(line.points)
            out["path"] = _pts(pts, 2)
            out["start"], out["end"] = _pts(pts[:1], 2)[0], _pts(pts[-1:], 2)[0]
        return out
    out["stats"].update(puzzle.stats)
    out["stats"].update({k: (round(v, 4) if isinstance(v, float) else v)
                         for k, v in check_puzzle(puzzle).items()})
    lay = puzzle.layout
    out["title"] = puzzle.title
    out["page"] = {"size_mm": [round(v, 3) for v in lay.size_mm],
                   "margin_mm": round(min(lay.margins_mm), 3),
                   "margins_mm": [round(v, 3) for v in lay.margins_mm],
                   "template": puzzle.template.name,
                   "picture_mm": list(puzzle.picture_mm)}
    out["subject"] = puzzle.subject or subject_json(None, ph)
    out["dot_radius_mm"] = puzzle.dot_radius_mm
    out["label_font_pt"] = puzzle.label_font_pt
    out["path"] = _pts(puzzle.path_mm, 3)
    out["start"], out["end"] = _pts(puzzle.path_mm[:1], 3)[0], _pts(puzzle.path_mm[-1:], 3)[0]
    out["dots"] = [{"n": n, "x": round(float(x), 3), "y": round(float(y), 3),
                    "label": [round(float(v), 3) for v in box]}
                   for n, ((x, y), box) in enumerate(zip(puzzle.dots, puzzle.labels), start=1)]
    for d, lifted in zip(out["dots"], puzzle.lifted):
        if lifted:
            d["jump"] = True
    # given details: thin lines printed on the worksheet, no dots of their own (page mm)
    out["details"] = [_pts(d, 3) for d in puzzle.details_mm]
    return out


def subject_json(subject, photo: Photo) -> dict:
    """The contract's ``subject`` object: how the drawing's subject was chosen (photo px)."""
    if subject is None:
        return {"mode": "all", "method": "all", "bbox": [0, 0, photo.width, photo.height],
                "area_share": 1.0, "fallback": False}
    x0, y0, x1, y1 = subject.bbox
    (a, b), (c, d) = photo.to_source(np.array([[x0, y0], [x1, y1]], float))
    out = {"mode": subject.mode, "method": subject.method,
           "bbox": [int(round(a)), int(round(b)), int(round(c)), int(round(d))],
           "area_share": round(float(subject.area_share), 4), "fallback": bool(subject.fallback)}
    if subject.fallback:
        out["reason"] = subject.reason
    return out


def save_json(obj: dict, path):
    """Write a :func:`result_json` object (atomically)."""
    import json
    from .output import write_text
    write_text(path, json.dumps(obj, ensure_ascii=False, separators=(",", ":")) + "\n")
