"""``dotpuzzle edges``, ``draw`` and ``make``: check the output paths, call the library, write.

Each takes the parsed arguments; the heavy modules load inside, after the arguments parsed.
A command's outputs (``-o``, ``--json``, ``--svg``, ``--png``) land together or not at all
(:func:`~dotpuzzle.output.together`), each one's temporary made before any work. The
``--debug-dir`` pictures are diagnostics, not outputs: the folder is checked before the work,
and they are written (each atomically) once the outputs have landed.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..errors import UsageError
from ..output import check_folder_path, check_output_path, together


def _check_outputs(args, photo, outputs):
    """Check ``-o`` and the other files a command writes (``(param, suffixes)`` each), and
    the debug folder; the ``(param, path)`` of each file given, for :func:`together`."""
    given = []
    for param, exts in outputs:
        path = getattr(args, param)
        if path is not None:
            check_output_path(path, param, [photo], exts)
            given.append((param, path))
    if args.debug_dir is not None:
        check_folder_path(args.debug_dir, "debug_dir")
    return given


def _params(args):
    from .. import api
    return api.params_from(args.set, args.levels, paper=args.paper)


def cmd_edges(args):
    from .. import api, debug
    from ..drawing.render import edges_png
    from ..output import write_bytes

    outputs = _check_outputs(args, args.photo, (("output", (".png",)), ("json", None)))
    with together(outputs):
        params = _params(args)
        photo, edges, t = api.edges(args.photo, params=params, work_size=args.work_size,
                                    keep_filtered=bool(args.debug_dir))
        segs = [photo.to_source(s) for s in edges.segments]
        with t("render"):
            write_bytes(args.output, edges_png(segs, edges.levels, params.levels, photo.width,
                                               photo.height))
        if args.json:
            api.save_json(api.edges_json(photo, edges, t), args.json)
    if args.debug_dir:
        debug.edges_pictures(args.debug_dir, photo, edges, t)
    return 0


def _draw_level(text, levels):
    """``--level`` of draw: a number, ``all`` or nothing (the default)."""
    if text is None or str(text).lower() == "all":
        return None if text is None else "all"
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"expected a number 1..{levels} or all", param="level",
                         value=text) from None


def _draw_fallback(subject) -> str:
    """draw's line when its subject fell back to the whole photo: why, by mode."""
    return f"{subject.reason}, so the whole photo is drawn instead{_hint(subject.mode)}"


def _hint(mode) -> str:
    """What to do when a subject of ``mode`` fell back to the whole photo."""
    return {"auto": "; --subject X0,Y0,X1,Y1 says where it is",
            "rect": "; a rectangle round the whole subject may find it"}.get(mode, "")


def cmd_draw(args):
    from .. import api, debug
    from ..drawing.render import save_line

    outputs = _check_outputs(args, args.photo, (("output", (".svg", ".pdf", ".png")),
                                                ("json", None)))
    with together(outputs):
        params = _params(args)
        level = _draw_level(args.level, params.levels)
        drawing, lines = api.draw(args.photo, params=params, work_size=args.work_size,
                                  level=level, start=args.start, end=args.end, seed=args.seed,
                                  keep_filtered=bool(args.debug_dir), subject=args.subject,
                                  subject_model=args.subject_model)
        if drawing.subject is not None and drawing.subject.fallback:
            print(f"dotpuzzle: {args.photo}: {_draw_fallback(drawing.subject)}",
                  file=sys.stderr)
        ph = drawing.photo
        panels = [drawing.to_source(ln.beziers.reshape(-1, 2)).reshape(-1, 4, 2)
                  for ln in lines]
        t0 = time.perf_counter()
        save_line(args.output, panels, ph.width, ph.height, args.stroke_width,
                  title=Path(args.photo).stem, png_size=args.png_size)
        timings = dict(drawing.timings)
        timings["render"] = time.perf_counter() - t0
        if args.json:
            out = api.result_json(drawing, lines[-1], timings=timings)
            if level == "all":
                out["levels_drawn"] = [ln.level for ln in lines]
            api.save_json(out, args.json)
    if args.debug_dir:
        debug.edges_pictures(args.debug_dir, ph, drawing.edges, timings)
        debug.graph_pictures(args.debug_dir, drawing, lines[-1])
        debug.subject_picture(args.debug_dir, ph, drawing.subject)
    return 0


def _is_ours(path) -> bool:
    """Was the existing file at ``path`` written by dotpuzzle (so it may be replaced)?"""
    try:
        if os.path.getsize(path) > 50_000_000:
            return False
        with open(path, "rb") as f:
            return b"/Creator (dotpuzzle)" in f.read()
    except OSError:
        return False


def _make_output(args):
    """``-o``, or the photo's name with .pdf in the current folder unless that is not ours."""
    if args.output is not None:
        return args.output
    out = Path.cwd() / (Path(args.photo).stem + ".pdf")
    if out.exists() and not _is_ours(out):
        raise UsageError(f"{out} exists and was not made by dotpuzzle; "
                         f"give -o to choose where the puzzle goes")
    return out


def cmd_make(args):
    from .. import api

    out = _make_output(args)
    check_output_path(out, "output", [args.photo], (".pdf",))
    outputs = _check_outputs(args, args.photo, (("svg", (".svg",)), ("png", (".png",)),
                                                ("json", None)))
    with together([("output", out), *outputs]):
        drawing, puzzle = api.make(
            args.photo, params=_params(args), work_size=args.work_size, level=args.level,
            dots=args.dots, difficulty=args.difficulty, template=args.template,
            title=args.title, page=args.page, orientation=args.orientation, start=args.start,
            end=args.end, seed=args.seed, subject=args.subject, jumps=args.jumps,
            subject_model=args.subject_model, keep_filtered=bool(args.debug_dir))
        if puzzle.subject.get("fallback"):
            why = puzzle.subject["reason"]
            why = why if why.startswith("no clear subject") else f"no clear subject ({why})"
            print(f"dotpuzzle: {args.photo}: {why}, so the whole photo's most significant "
                  f"contours are drawn instead{_hint(puzzle.subject.get('mode', 'auto'))}",
                  file=sys.stderr)
        # imported once make has begun its model (page.py loads the puzzle stage, scipy's
        # spatial among it): api.make imported it beside the model's first pass
        from ..puzzle.page import save_pdf, save_png, save_svg
        t0 = time.perf_counter()
        save_pdf(puzzle, out)
        drawing.timings["pdf"] = time.perf_counter() - t0
        if args.svg:
            save_svg(puzzle, args.svg)
        if args.png:
            save_png(puzzle, args.png)
        if args.json:
            api.save_json(api.result_json(drawing, puzzle=puzzle), args.json)
    if args.debug_dir:
        from .. import debug          # only here: its PIL.ImageDraw costs every make 10 ms
        debug.edges_pictures(args.debug_dir, drawing.photo, drawing.edges, drawing.timings)
        debug.graph_pictures(args.debug_dir, drawing, drawing.line(puzzle.level, args.seed))
        debug.subject_picture(args.debug_dir, drawing.photo, drawing.subject)
    if not args.quiet:
        _say_made(args, out, puzzle)
    return 0


def _say_made(args, out, puzzle):
    """``make``'s one line on success: the files it wrote. On standard output, unless one of
    them went there (``-``): then on standard error, so that standard output holds only it."""
    files = [str(args.output if args.output is not None else Path(out).name)]   # as given
    files += [str(f) for f in (args.svg, args.png, args.json) if f is not None]
    named = ["standard output" if f == "-" else f for f in files]
    line = (f"wrote {named[0]} (worksheet and answer key: {puzzle.n_dots} dots, detail level "
            f"{puzzle.level})" + "".join(f", {f}" for f in named[1:])
            + (f" and the stages' pictures in {args.debug_dir}" if args.debug_dir else ""))
    print(line, file=sys.stderr if "-" in files else sys.stdout)


def cmd_serve(args):
    """``dotpuzzle serve``: the web page, until Ctrl+C (needs the optional web extra)."""
    from .. import web
    if web.missing():
        raise UsageError(web.INSTALL_HINT)
    return web.serve(args.host, args.port, args.workers, work_size=args.work_size,
                     sets=tuple(args.set), paper=args.paper, subject_model=args.subject_model)


def cmd_warmup(args):
    """``dotpuzzle warmup``: the engine run once on a made-up photo, timed (nothing to compile:
    the kernels are built with the package)."""
    from ..warmup import RUNS, warm_up
    model, engine, made = warm_up()
    print("nothing to compile: the engine's kernels are built with the package; the subject "
          f"model loaded in {model:.1f} s and {made} of {len(RUNS)} puzzles of a made-up photo "
          f"took {engine:.1f} s")
    return 0
