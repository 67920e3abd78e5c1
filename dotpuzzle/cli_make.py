"""``dotpuzzle make`` and ``dotpuzzle batch``: thin layers over :mod:`dotpuzzle.api`."""
from __future__ import annotations

import os
import time
from pathlib import Path

from .errors import UsageError


def default_title(path) -> str:
    stem = Path(path).stem.replace("_", " ").replace("-", " ").strip()
    return " ".join(w[:1].upper() + w[1:] for w in stem.split()) or "Connect the dots"


def _is_ours(path) -> bool:
    """Was the existing file at ``path`` written by dotpuzzle (so it may be replaced)?"""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, os.path.getsize(path) - 8192))
            return b"dotpuzzle" in f.read()
    except OSError:
        return False


def puzzle_json(drawing, puzzle, timings, check):
    from .cli import _common_json, _round_pts
    out = _common_json(drawing.photo, drawing.levels, puzzle.level, timings)
    st = drawing.stats()
    st.update(puzzle.stats)
    st.update({k: (round(v, 4) if isinstance(v, float) else v) for k, v in check.items()})
    out["stats"] = st
    lay = puzzle.layout
    out["page"] = {"size_mm": [round(v, 3) for v in lay.size_mm],
                   "margin_mm": round(min(lay.margins_mm), 3),
                   "margins_mm": [round(v, 3) for v in lay.margins_mm],
                   "template": puzzle.template.name}
    out["dot_radius_mm"] = puzzle.dot_radius_mm
    out["label_font_pt"] = puzzle.label_font_pt
    out["title"] = puzzle.title
    out["path"] = _round_pts(puzzle.path_mm, 3)
    out["start"] = _round_pts(puzzle.path_mm[:1], 3)[0]
    out["end"] = _round_pts(puzzle.path_mm[-1:], 3)[0]
    out["dots"] = [{"n": n, "x": round(float(x), 3), "y": round(float(y), 3),
                    "label": [round(float(v), 3) for v in box]}
                   for n, ((x, y), box) in enumerate(zip(puzzle.dots, puzzle.labels), start=1)]
    return out


def puzzle_edges(k: int) -> int:
    """Contour edges a puzzle of K dots can show: each needs about three dots of its own."""
    return max(3, k // 3)


def run(args):
    if args.command == "batch":
        from .batch import run_batch
        return run_batch(args)
    return cmd_make(args)


def cmd_make(args):
    from . import api, debug
    from .cli import _check_debug_dir, _params, _write_json, check_output
    from .page import save_pdf, save_png, save_svg
    from .puzzle import check_puzzle, dot_count, make_puzzle
    from .template import load_template
    from .timing import Timings

    out = args.output
    if out is None:
        out = Path.cwd() / (Path(args.photo).stem + ".pdf")
        if out.exists() and not _is_ours(out):
            raise UsageError(f"{out} exists and was not made by dotpuzzle; "
                             f"give -o to choose where the puzzle goes")
    check_output(out, [args.photo], (".pdf",))
    for name, ext in (("svg", (".svg",)), ("png", (".png",)), ("json", None)):
        if getattr(args, name):
            check_output(getattr(args, name), [args.photo], ext, f"--{name}")
    _check_debug_dir(args.debug_dir)
    template = load_template(args.template)
    params = _params(args)
    level = args.level if args.level is not None else (template.level or 2)
    level = min(level, params.levels) if args.level is None else level
    api.check_level(level, params.levels)
    k = dot_count(args.difficulty, args.dots, template)
    title = args.title if args.title is not None else default_title(args.photo)
    drawing = api.trace(args.photo, params, args.start, args.end, args.work_size,
                        keep_filtered=bool(args.debug_dir))
    line = drawing.line(level, args.seed, max_edges=puzzle_edges(k))
    t = Timings(drawing.timings)
    puzzle = make_puzzle(line, drawing.to_source, template, k, title, args.page, args.seed,
                         timings=t)
    t0 = time.perf_counter()
    save_pdf(puzzle, out)
    t["pdf"] = time.perf_counter() - t0
    if args.svg:
        save_svg(puzzle, args.svg)
    if args.png:
        save_png(puzzle, args.png)
    if args.debug_dir:
        debug.edges_pictures(args.debug_dir, drawing.photo, drawing.edges, t)
        debug.graph_pictures(args.debug_dir, drawing, line)
    if args.json:
        _write_json(args.json, puzzle_json(drawing, puzzle, t, check_puzzle(puzzle)))
    return 0
