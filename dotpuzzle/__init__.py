"""dotpuzzle: photos into continuous line illustrations and connect-the-dots puzzles.

The pipeline, one module per stage, in the paper's order::

    load -> edges -> graph -> path -> line -> puzzle -> page
"""
__version__ = "0.1.0"

from .edges import Edges, detect_edges
from .errors import DotpuzzleError, InputError, UsageError
from .load import Photo, load_photo, photo_from_array
from .params import Params

__all__ = ["Params", "Photo", "load_photo", "photo_from_array", "Edges", "detect_edges",
           "DotpuzzleError", "InputError", "UsageError", "__version__"]
