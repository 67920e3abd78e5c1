"""The ``dotpuzzle`` command: one table of commands over the Python API (see CONTRACT.md).

Exit status: 0 success; 2 bad usage or bad input (one line on stderr, no output left
behind); 1 an internal error, or for ``batch`` some puzzles that could not be made.
"""
from __future__ import annotations

import argparse
import os
import sys

from .. import __version__
from ..errors import DotpuzzleError, UsageError
from . import batch, commands
from .options import (COMMON, DIFFICULTY_DOTS_TEXT, DIFFICULTY_RANGES_TEXT, LINE, PUZZLE,
                      add_options)

# name: (function, help, the options it takes in their order, what this command makes of some)
COMMANDS = {
    "edges": (commands.cmd_edges, "the classified edge map (paper section 4)",
              ("photo", "output", *COMMON),
              {"output": dict(required=True, metavar="edges.png")}),
    "draw": (commands.cmd_draw, "the continuous line illustration (one single stroke)",
             ("photo", "output", "draw_level", "stroke_width", "png_size", "subject",
              "subject_model", *LINE, *COMMON),
             {"output": dict(required=True, metavar="line.svg|line.pdf|line.png"),
              "subject": dict(default="all", help="what the line draws: the whole photo (all, "
                                                  "the default, the paper's line), its main "
                                                  "subject (auto), the subject inside a "
                                                  "rectangle (photo px), or a mask image "
                                                  "(white = subject)")}),
    "make": (commands.cmd_make, "the connect-the-dots puzzle: worksheet and answer key",
             ("photo", "output", *PUZZLE, *LINE, "svg", "png", *COMMON, "quiet"),
             {"output": dict(metavar="puzzle.pdf",
                             help="default: the photo's name with .pdf, in the current folder")}),
    "batch": (batch.cmd_batch, "many photos into puzzles and a book",
              ("inputs", "output", "book", ("jobs", "scheduler"), "manifest", "all_levels", "force", "cover",
               "book_title", *PUZZLE, *LINE, *COMMON),
              {"output": dict(required=True, metavar="OUTDIR")}),
    "serve": (commands.cmd_serve, "the web page for teachers on http://HOST:PORT/",
              ("host", "port", "workers", "subject_model", "work_size", "set", "paper"),
              {"subject_model": dict(help="the model the page's puzzles find their subject "
                                          "with (default the shipped one; a known name is "
                                          "downloaded now, never by a request)")}),
    "warmup": (commands.cmd_warmup, "check the install: load the subject model and make "
               "puzzles of a made-up photo, timed", (), {}),
}

# Two or three examples at the foot of each command's --help (run from the repository: its samples)
EXAMPLES = {
    "edges": ["dotpuzzle edges samples/motorcycle.jpg -o edges.png",
              "dotpuzzle edges photo.jpg -o edges.png --levels 4 --json edges.json"],
    "draw": ["dotpuzzle draw samples/motorcycle.jpg -o line.svg",
             "dotpuzzle draw photo.jpg -o levels.png --level all --png-size 1200",
             "dotpuzzle draw photo.jpg -o line.pdf --level 1 --start 10,400 --end 900,400"],
    "make": ["dotpuzzle make samples/motorcycle.jpg --subject 110,80,960,640",
             "dotpuzzle make cat.jpg --difficulty hard --level 3 -o cat.pdf",
             "dotpuzzle make photo.jpg --dots 60 --subject all --template adult --json photo.json"],
    "batch": ["dotpuzzle batch photos/ -o puzzles --book book.pdf",
              "dotpuzzle batch --manifest class.csv -o puzzles --jobs 2",
              "dotpuzzle batch cat.jpg dog.jpg -o puzzles --all-levels --book set.pdf"],
    "serve": ["dotpuzzle serve",
              "dotpuzzle serve --host 0.0.0.0 --port 8080 --workers 2"],
    "warmup": ["dotpuzzle warmup"],
}


def _epilog(name):
    lines = ["examples:", *(f"  {e}" for e in EXAMPLES[name])]
    if name in ("make", "batch"):
        lines += ["", f"difficulties: {DIFFICULTY_DOTS_TEXT}", f"  {DIFFICULTY_RANGES_TEXT}"]
    return "\n".join(lines)


# The library's names for what the command line calls otherwise (the rest: --name).
FLAGS = {"output": "-o", "outdir": "-o", "inputs": "batch"}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2; main() says "dotpuzzle: " before it
        command = self.prog.removeprefix("dotpuzzle").strip()
        raise UsageError(f"{command}: {message}" if command else message)


def build_parser():
    """The parser of every command, from :data:`COMMANDS` and the option table."""
    top = _Parser(prog="dotpuzzle", description="Photos into continuous line illustrations "
                                                 "and connect-the-dots puzzles.",
                  epilog="example:\n  dotpuzzle make samples/motorcycle.jpg --subject "
                         "110,80,960,640\n\n'dotpuzzle COMMAND --help' says more of each.",
                  formatter_class=argparse.RawDescriptionHelpFormatter)
    top.add_argument("--version", action="version", version=f"dotpuzzle {__version__}")
    sub = top.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    for name, (_, help_, options, tailored) in COMMANDS.items():
        add_options(sub.add_parser(name, help=help_, description=help_[:1].upper() + help_[1:]
                                   + ".", epilog=_epilog(name),
                                   formatter_class=argparse.RawDescriptionHelpFormatter),
                    options, tailored)
    return top


def say(e: DotpuzzleError) -> str:
    """An error in the command line's words: ``--dots 5: ...``, ``--set alpha=x: ...``."""
    from ..params import Params
    if e.value is not None and e.param in Params.__dataclass_fields__:
        return f"--set {e.param}={e.value}: {e.message}"
    return e.say(FLAGS)


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command][0](args)
    except DotpuzzleError as e:
        print(f"dotpuzzle: {say(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dotpuzzle: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as e:  # an internal error: one line, the traceback only when asked for
        if os.environ.get("DOTPUZZLE_TRACEBACK"):
            raise
        print(f"dotpuzzle: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


def entry():
    code = main()
    # Every output is complete and renamed into place by now. Tearing the interpreter down
    # (onnxruntime's session, scipy's modules) would add time to each command for nothing.
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        code = code or 1
    mp = sys.modules.get("multiprocessing.util")
    if mp is not None:      # but multiprocessing's own tidying: a fork server's socket folder
        mp._run_finalizers()    # (pymp-* in TMPDIR, serve's workers) is removed only there
    os._exit(code)


if __name__ == "__main__":
    entry()
