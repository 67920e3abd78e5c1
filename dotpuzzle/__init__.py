"""dotpuzzle: photos into continuous line illustrations and connect-the-dots puzzles.

The pipeline, one module per stage, in the paper's order::

    load -> edges -> graph -> path -> line -> puzzle -> page

>>> import dotpuzzle as dp
>>> drawing = dp.trace("samples/motorcycle.jpg")       # load, edges, graph, path
>>> line = drawing.line(level=2)                        # the continuous line
>>> puzzle = dp.make_puzzle(drawing, difficulty="medium")
>>> dp.save_pdf(puzzle, "motorcycle.pdf")
"""
__version__ = "0.2.0"

import os as _os

import lazy_loader

# onnxruntime's telemetry, on its import, writes a session id file (.ses) into TMPDIR and
# would report to Microsoft where there is a network: dotpuzzle keeps nothing and says
# nothing about its users (docs/web.md), so it is off unless the user set it
_os.environ.setdefault("ORT_DISABLE_TELEMETRY", "1")
del _os

# Names are imported on first use (PEP 562), as scikit-image does: the CLI then starts
# its work before scipy and reportlab are loaded, and loads them in the background.
_LAZY = {
    "api": ("Drawing", "check_make_options", "make", "make_puzzle", "params_from", "result_json",
            "save_json", "trace"),
    "image.edges": ("Edges", "detect_edges"),
    "errors": ("DotpuzzleError", "InputError", "UsageError"),
    "drawing.line": ("Line",),
    "image.load": ("Photo", "load_photo", "photo_from_array"),
    "puzzle.page": ("save_pdf", "save_png", "save_svg"),
    "params": ("Params",),
    "puzzle.layout": ("Puzzle",),
    "puzzle.template": ("Template", "load_template"),
    "subject.zoo": ("SubjectModel", "resolve_model"),
}
__getattr__, _lazy_dir, _ = lazy_loader.attach(__name__, submod_attrs=_LAZY)


def __dir__():
    return sorted(set(globals()) | set(_lazy_dir()))


__all__ = ["Params", "Photo", "load_photo", "photo_from_array", "Edges", "detect_edges",
           "Drawing", "trace", "Line", "Puzzle", "make", "check_make_options", "params_from",
           "make_puzzle", "Template", "load_template", "SubjectModel", "resolve_model",
           "save_pdf", "save_svg", "save_png", "result_json", "save_json",
           "DotpuzzleError", "InputError", "UsageError", "__version__"]
