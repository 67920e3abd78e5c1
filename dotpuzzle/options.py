"""The options of :func:`dotpuzzle.api.make` and its siblings, checked before any work:
each bad one a :class:`~dotpuzzle.errors.UsageError` naming it; ``--set`` strings into
:class:`~dotpuzzle.params.Params`.
"""
from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from .drawing.traced import check_level
from .errors import UsageError
from .params import Params
from .subject.zoo import check_model


PAGES = ("a4", "letter")


ORIENTATIONS = ("auto", "portrait", "landscape")


JUMPS = ("draw", "lift")


def _check_point(name, xy, photo: Photo):
    x, y = xy
    if not (0 <= x <= photo.width - 1 + 1e-9 and 0 <= y <= photo.height - 1 + 1e-9):
        raise UsageError(f"outside the photo ({photo.width}x{photo.height} pixels)",
                         param=name, value=(x, y))


def _check_pair(start, end):
    """Both custom endpoints or neither, each a pair of finite numbers."""
    if (start is None) != (end is None):
        name, other = ("start", "an end") if start is not None else ("end", "a start")
        raise UsageError(f"needs {other} too (give both or neither)", param=name,
                         value=start if start is not None else end)
    for name, xy in (("start", start), ("end", end)):
        if xy is None:
            continue
        try:
            x, y = (float(v) for v in xy)
        except (TypeError, ValueError):
            raise UsageError("expected a point (x, y) in the photo's pixels", param=name,
                             value=xy) from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise UsageError("expected a point (x, y) in the photo's pixels", param=name,
                             value=xy)


def params_from(sets=(), levels: int | None = None, paper: bool = False) -> Params:
    """Parameters from ``NAME=VALUE`` overrides, as ``--set`` gives them.

    Parameters
    ----------
    sets : list of str or dict
        ``["alpha=5", "lambda=30"]`` or ``{"alpha": 5, "lambda": 30}``; names and ranges as in
        docs/parameters.md (``lambda`` may be spelled ``lam``).
    levels : int, optional
        The number of detail levels n, unless ``sets`` gives ``levels`` itself.
    paper : bool
        Start from the paper's values (:func:`dotpuzzle.params.paper_params`, the rows of
        docs/paper.md) rather than the defaults; ``sets`` still win (``--paper``).

    Returns
    -------
    Params

    Raises
    ------
    UsageError
        An item without ``=`` (``param="set"``), an unknown name (``param="set"``), or a value
        that does not parse or lies outside its range (``param`` is the parameter's name:
        ``alpha=x: expected a number``).
    """
    from .params import ParameterError, paper_params, parse_set_options
    try:
        if isinstance(sets, dict):
            overrides = {str(k): str(v) for k, v in sets.items()}
        else:
            overrides = parse_set_options(sets)
        if levels is not None:
            overrides.setdefault("levels", str(levels))
        base = paper_params() if paper else Params()
        out = base.replace_from_strings(overrides)
        if paper and "aux_trim" not in overrides and out.lam != base.lam:
            # the paper trims an auxiliary edge by lambda itself (6.2): it follows --set lam
            out = replace(out, aux_trim=out.lam)
        return out
    except ParameterError as e:
        raise UsageError(e.message, param=e.param, value=e.value) from None


def _whole(name, value, lo=None):
    import numbers
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise UsageError("must be a whole number", param=name, value=value)
    if lo is not None and value < lo:
        raise UsageError(f"must be {lo} or more", param=name, value=value)


def _choice(name, value, choices):
    if value is not None and value not in choices:
        raise UsageError(f"choose {', '.join(choices[:-1])} or {choices[-1]}", param=name,
                         value=value)


def check_make_options(*, params: Params = Params(), work_size: int = 1024, level=None,
                       dots=None, difficulty=None, template=None, title=None, page=None,
                       orientation=None, start=None, end=None, seed=0, subject="auto",
                       jumps="draw", subject_model=None):
    """Check every option of :func:`make` before any work (cheap: no photo is read, no model
    downloaded; a model file is loaded once to check it).

    Parameters
    ----------
    See :func:`make`.

    Returns
    -------
    Template
        The template the puzzle will use (loaded once here).

    Raises
    ------
    UsageError
        A bad option; ``param`` names it and ``value`` holds what was given, e.g.
        ``UsageError("must lie in 10..2000", param="dots", value=5)``.
    InputError
        A template file that cannot be read or parsed.
    """
    from .puzzle.template import Template, dot_count, load_template

    if not isinstance(params, Params):
        raise UsageError("expected a dotpuzzle.Params", param="params",
                         value=type(params).__name__)
    _whole("work_size", work_size, 0)
    tpl = template if isinstance(template, Template) else load_template(template)
    if level is not None:
        _whole("level", level)
        check_level(level, params.levels)
    if dots is not None and difficulty is not None:
        raise UsageError("give dots or difficulty, not both", param="dots", value=dots)
    if dots is not None:
        _whole("dots", dots)
    _choice("difficulty", difficulty, ("easy", "medium", "hard", "expert"))
    dot_count(difficulty, dots, tpl)
    if title is not None and not isinstance(title, str):
        raise UsageError("expected text", param="title", value=title)
    if title is not None:
        from .drawing.fonts import check_printable
        check_printable(title, "title")       # else an empty box prints for each such char
    _choice("page", page, PAGES)
    _choice("orientation", orientation, ORIENTATIONS)
    _check_pair(start, end)
    _whole("seed", seed, 0)
    subject_spec(subject)
    _choice("jumps", jumps, JUMPS)
    check_model(subject_model)
    return tpl


def subject_spec(subject):
    """``(mode, value)`` of a ``subject`` option: ``auto``, ``all``, a rectangle
    ``X0,Y0,X1,Y1`` (text or four numbers, photo pixels), a mask image file, or a mask array.

    Raises
    ------
    UsageError
        Anything else (``param="subject"``).
    """
    if isinstance(subject, np.ndarray):
        return "mask", subject
    if isinstance(subject, (tuple, list)) and len(subject) == 4:
        return "rect", _rect(subject)
    text = str(subject).strip() if subject is not None else "auto"
    if text.lower() in ("auto", "all"):
        return text.lower(), None
    if text.count(",") == 3 and not os.path.exists(text):
        return "rect", _rect(text.split(","))
    if os.path.isfile(text):
        return "mask", text
    raise UsageError("expected auto, all, X0,Y0,X1,Y1 or a mask image file", param="subject",
                     value=subject)


def _rect(values):
    try:
        x0, y0, x1, y1 = (float(v) for v in values)
    except (TypeError, ValueError):
        raise UsageError("expected X0,Y0,X1,Y1 (four numbers, photo pixels)", param="subject",
                         value=",".join(map(str, values))) from None
    if not (x1 > x0 and y1 > y0):
        raise UsageError("the rectangle's X1,Y1 must lie right of and below X0,Y0",
                         param="subject", value=f"{x0:g},{y0:g},{x1:g},{y1:g}")
    return x0, y0, x1, y1
