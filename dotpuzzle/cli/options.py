"""The command line's options, each defined once, and what they parse their text into.

A command names the options it takes (see :data:`dotpuzzle.cli.main.COMMANDS`); a tuple of
names is a group of which at most one may be given.
"""
from __future__ import annotations

import argparse

from ..puzzle.template import DIFFICULTY_DOTS

DIFFICULTIES = ("easy", "medium", "hard", "expert")

#: What --help says of the difficulties: "easy 30, medium 75, ... dots", "(ranges 20-40, ...)"
DIFFICULTY_DOTS_TEXT = ", ".join(f"{d} {DIFFICULTY_DOTS[d][2]}" for d in DIFFICULTIES) + " dots"
DIFFICULTY_RANGES_TEXT = "(ranges " + ", ".join(
    f"{DIFFICULTY_DOTS[d][0]}-{DIFFICULTY_DOTS[d][1]}" for d in DIFFICULTIES) + ")"


def point(text):
    """``"X,Y"`` -> ``(x, y)`` in floats."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not X,Y") from None
    return x, y


def whole(lo):
    """A whole number of at least ``lo``."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{v} is below {lo}")
        return v
    return parse


def _opt(*flags, **kw):
    return flags, kw


OPTIONS = {
    # inputs and outputs (their metavar and help are the command's: see COMMANDS)
    "photo": _opt("photo"),
    "inputs": _opt("inputs", nargs="*", metavar="INPUT", help="photos or folders"),
    "output": _opt("-o", "--output"),
    # the line
    "start": _opt("--start", type=point, metavar="X,Y", help="start of the line (photo px)"),
    "end": _opt("--end", type=point, metavar="X,Y", help="end of the line (photo px)"),
    "seed": _opt("--seed", type=whole(0), default=0, help="random seed, 0 or more (default 0)"),
    # the puzzle
    "level": _opt("--level", type=int, default=None, metavar="D",
                  help="detail level 1..N, 1 the coarsest (the outline and the most significant "
                       "contours), N every detail the dots can draw (default 2, or the "
                       "template's)"),
    "dots": _opt("--dots", type=int, metavar="K", help="number of dots (10..2000)"),
    "difficulty": _opt("--difficulty", choices=DIFFICULTIES,
                       help=f"{DIFFICULTY_DOTS_TEXT} {DIFFICULTY_RANGES_TEXT}; default the "
                            "template's"),
    "page": _opt("--page", choices=("a4", "letter")),
    "orientation": _opt("--orientation", choices=("auto", "portrait", "landscape"),
                        help="page orientation (default: the template's, auto = the larger "
                             "picture)"),
    "template": _opt("--template", metavar="NAME|FILE", help="page template (default classroom)"),
    "title": _opt("--title", metavar="TEXT", help="title (default: from the file name)"),
    "subject": _opt("--subject", default="auto", metavar="auto|all|X0,Y0,X1,Y1|MASK.png",
                    help="what the puzzle draws: the photo's main subject (auto, the default), "
                         "the whole photo (all), the subject inside a rectangle (photo px), "
                         "or a mask image (white = subject)"),
    "subject_model": _opt("--subject-model", metavar="NAME|FILE.onnx",
                          help="the model auto and a rectangle find the subject with: the "
                               "shipped one (the default), a known name (u2netp, "
                               "isnet-general-use: downloaded once into your cache) or an "
                               "ONNX file"),
    "jumps": _opt("--jumps", choices=("draw", "lift"), default="draw",
                  help="between contours the solver draws on (draw, the default) or lifts the "
                       "pencil (lift: the dot after a jump is ringed)"),
    # every command
    "work_size": _opt("--work-size", type=whole(0), default=1024, metavar="PX",
                      help="long side the photo is processed at (0 = its own size; "
                           "default 1024)"),
    "set": _opt("--set", action="append", default=[], metavar="NAME=VALUE",
                help="override a parameter of docs/parameters.md (repeatable)"),
    "paper": _opt("--paper", action="store_true",
                  help="the paper's parameters and algorithms (docs/paper.md); --set still "
                       "wins"),
    "levels": _opt("--levels", type=whole(1), default=None, metavar="N",
                   help="number of detail levels (default 3)"),
    "json": _opt("--json", metavar="F", help="write the results as JSON to F"),
    "debug_dir": _opt("--debug-dir", metavar="D", help="write each stage's picture to D"),
    # draw
    "draw_level": _opt("--level", dest="level", default=None, metavar="D|all",
                       help="detail level 1..N, 1 the coarsest (fewest details), N every "
                            "detail; or all side by side (default 2)"),
    "stroke_width": _opt("--stroke-width", type=float, default=2.0, metavar="W",
                         help="line width in photo pixels (default 2)"),
    "png_size": _opt("--png-size", type=whole(16), default=None, metavar="PX",
                     help="long side of a PNG output (default: the photo's)"),
    # make
    "svg": _opt("--svg", metavar="F", help="also write the puzzle page as SVG"),
    "png": _opt("--png", metavar="F", help="also write the puzzle page as PNG"),
    "quiet": _opt("-q", "--quiet", action="store_true",
                  help="print nothing on success (else one line: what was written)"),
    # batch
    "book": _opt("--book", metavar="book.pdf", help="also one printable book of them all"),
    "jobs": _opt("--jobs", type=whole(1), default=None, metavar="J",
                 help="processes at a time (default: one per CPU)"),
    "scheduler": _opt("--scheduler", metavar="local|tcp://HOST:PORT",
                      help="run on Dask distributed: local starts a cluster here, an address "
                           "uses a running scheduler (needs pip install 'dotpuzzle[dask]')"),
    "manifest": _opt("--manifest", metavar="CSV", help="a CSV with one row per puzzle"),
    "all_levels": _opt("--all-levels", action="store_true",
                       help="each photo at every detail level with its matching difficulty"),
    "force": _opt("--force", action="store_true", help="redo puzzles already made"),
    "cover": _opt("--cover", action="store_true", help="give the book a cover and contents"),
    "book_title": _opt("--book-title", default="Connect the dots", metavar="TEXT",
                       help="the book's title (cover, metadata)"),
    # serve
    "host": _opt("--host", default="127.0.0.1",
                 help="address to listen on (default 127.0.0.1; another serves the network)"),
    "port": _opt("--port", type=whole(1), default=8000, help="port (default 8000)"),
    "workers": _opt("--workers", type=whole(1), default=None, metavar="N",
                    help="engine processes (default: the cores, at most 4)"),
}

LINE = ("start", "end", "seed")
PUZZLE = ("level", ("dots", "difficulty"), "page", "orientation", "template", "title",
          "subject", "subject_model", "jumps")
COMMON = ("work_size", "set", "paper", "levels", "json", "debug_dir")


def add_options(parser, names, tailored=None):
    """Add the options ``names`` (a tuple among them: mutually exclusive) to ``parser``.

    ``tailored`` maps a name to keyword arguments that this command gives it on top of the
    table's (the output's metavar and help).
    """
    for name in names:
        if isinstance(name, tuple):
            add_options(parser.add_mutually_exclusive_group(), name, tailored)
            continue
        flags, kw = OPTIONS[name]
        parser.add_argument(*flags, **{**kw, **(tailored or {}).get(name, {})})
