"""dotpuzzle: photos into continuous line illustrations and connect-the-dots puzzles.

The pipeline, one module per stage, in the paper's order::

    load -> edges -> graph -> path -> line -> puzzle -> page

>>> import dotpuzzle as dp
>>> drawing = dp.trace("samples/motorcycle.jpg")       # load, edges, graph, path
>>> line = drawing.line(level=2)                        # the continuous line
>>> puzzle = dp.make_puzzle(drawing, difficulty="medium")
>>> dp.save_pdf(puzzle, "motorcycle.pdf")
"""
__version__ = "0.1.0"

from .api import Drawing, make_puzzle, result_json, save_json, trace
from .edges import Edges, detect_edges
from .errors import DotpuzzleError, InputError, UsageError
from .line import Line
from .load import Photo, load_photo, photo_from_array
from .page import save_pdf, save_png, save_svg
from .params import Params
from .puzzle import Puzzle
from .template import Template, load_template

__all__ = ["Params", "Photo", "load_photo", "photo_from_array", "Edges", "detect_edges",
           "Drawing", "trace", "Line", "Puzzle", "make_puzzle", "Template", "load_template",
           "save_pdf", "save_svg", "save_png", "result_json", "save_json",
           "DotpuzzleError", "InputError", "UsageError", "__version__"]
