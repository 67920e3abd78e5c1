"""The form's fields into :func:`dotpuzzle.api.make`'s options, checked as the CLI checks them.

Values are strings as the command line takes them (``dots=75``, ``start=120,80``,
``subject=10,20,300,400``). A bad one raises :class:`~dotpuzzle.errors.UsageError` whose
``param`` is the form field's name, so the page can show the message next to that field.
Templates are taken by built-in name only and a mask only as an uploaded file: nothing the
client sends names a path on the server. A ``subject_model`` names a model already on the
server (the shipped one, the server's ``--subject-model``, a known one in its cache): a
request never starts a download.
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field

from ..errors import UsageError

#: The fields of ``POST /api/puzzle`` besides the photo (CONTRACT.md, the web page).
FIELDS = ("difficulty", "dots", "level", "levels", "page", "orientation", "template", "title",
          "subject", "subject_model", "start", "end", "seed", "jumps")
#: Extra fields of ``POST /api/book``.
BOOK_FIELDS = ("book_title", "cover")
SUBJECTS = ("auto", "all")
JUMPS = ("draw", "lift")
MAX_TITLE = 200
MAX_LEVELS = 8


@dataclass(frozen=True)
class Options:
    """What one puzzle is made with: ``make`` the keyword arguments of :func:`api.make`."""

    make: dict = field(default_factory=dict)
    levels: int | None = None
    sets: tuple = ()                # the server's --set overrides, NAME=VALUE
    subject: str | None = None      # auto, all, "x0,y0,x1,y1" or "mask"
    jumps: str | None = None
    subject_model: object = None    # a SubjectModel (the server's), a name on the server


def _text(fields, name):
    v = fields.get(name)
    if v is None:
        return None
    v = str(v).strip()
    return v or None


def _int(fields, name, lo=None, hi=None):
    text = _text(fields, name)
    if text is None:
        return None
    try:
        v = int(text)
    except ValueError:
        raise UsageError("must be a whole number", param=name, value=text) from None
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        words = f"must lie in {lo}..{hi}" if hi is not None else f"must be {lo} or more"
        raise UsageError(words, param=name, value=text)
    return v


def _numbers(text, name, n, what):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"expected {what}", param=name, value=text)
    return tuple(vals)


def _choice(fields, name, choices):
    text = _text(fields, name)
    if text is not None and text.lower() not in choices:
        raise UsageError(f"choose {', '.join(choices[:-1])} or {choices[-1]}", param=name,
                         value=text)
    return None if text is None else text.lower()


def _subject(fields, has_mask):
    text = _text(fields, "subject")
    if text is None:
        return "mask" if has_mask else None
    low = text.lower()
    if low in SUBJECTS:
        return low
    if low == "mask":
        if not has_mask:
            raise UsageError("upload the mask picture as the file field 'mask'",
                             param="subject", value=text)
        return "mask"
    x0, y0, x1, y1 = _numbers(text, "subject", 4,
                              "auto, all, mask or a rectangle X0,Y0,X1,Y1 in photo pixels")
    if not (x0 < x1 and y0 < y1):
        raise UsageError("the rectangle's X0,Y0 must lie above and left of X1,Y1",
                         param="subject", value=text)
    return text


def _template(fields):
    from ..puzzle.template import builtin_names
    name = _text(fields, "template")
    if name is None:
        return None
    names = builtin_names()
    if name not in names:
        raise UsageError(f"no such template (choose {', '.join(names)})", param="template",
                         value=name)
    return name


def models_here(model=None) -> list:
    """The names a form's ``subject_model`` may give: the known models on this server
    (:func:`~dotpuzzle.subject.zoo.available`) and the server's own ``model``."""
    from ..subject.zoo import available
    names = available()
    return names + [model.name] if model is not None and model.name not in names else names


def _model(fields, model):
    """The form's ``subject_model``: a name of :func:`models_here`, or the server's."""
    text = _text(fields, "subject_model")
    if text is None or (model is not None and text == model.name):
        return model
    here = models_here(model)
    if text not in here:
        raise UsageError(f"not a model on this server (choose {', '.join(here)})",
                         param="subject_model", value=text)
    return text


def parse(fields: dict, has_mask: bool = False, known=FIELDS, sets=(), model=None) -> Options:
    """Check the form's fields and turn them into :class:`Options`.

    ``sets`` are the server's parameter overrides (``dotpuzzle serve --set NAME=VALUE``),
    ``model`` its :class:`~dotpuzzle.subject.zoo.SubjectModel` (``--subject-model``; None:
    the shipped one).

    Raises
    ------
    UsageError
        An unknown field, or a value the command line would refuse; ``param`` names the field.
    """
    from .. import api
    from ..puzzle.template import DIFFICULTY_DOTS

    for name in fields:
        if name not in known:
            raise UsageError(f"unknown field (known: photo, {', '.join(known)})", param=name)
    title = fields.get("title")
    if title is not None and len(title) > MAX_TITLE:
        raise UsageError(f"longer than {MAX_TITLE} characters", param="title")
    start = _text(fields, "start")
    end = _text(fields, "end")
    make = {
        "level": _int(fields, "level"),
        "dots": _int(fields, "dots"),
        "difficulty": _choice(fields, "difficulty", tuple(DIFFICULTY_DOTS)),
        "template": _template(fields),
        "title": title.strip() if title and title.strip() else None,
        "page": _choice(fields, "page", ("a4", "letter")),
        "orientation": _choice(fields, "orientation", ("auto", "portrait", "landscape")),
        "start": None if start is None else _numbers(start, "start", 2, "X,Y in photo pixels"),
        "end": None if end is None else _numbers(end, "end", 2, "X,Y in photo pixels"),
        "seed": _int(fields, "seed", 0) or 0,       # the engine's generators take 0 and up
    }
    opts = Options(make=make, levels=_int(fields, "levels", 1, MAX_LEVELS), sets=tuple(sets),
                   subject=_subject(fields, has_mask), jumps=_choice(fields, "jumps", JUMPS),
                   subject_model=_model(fields, model))
    api.check_make_options(params=params(opts), **make)
    return opts


def say(e) -> str:
    """An error as the web page says it: ``dots 5: must lie in 10..2000`` (the field's name
    as the form names it, not as a flag)."""
    if e.param is None:
        return e.message
    return e.say({e.param: e.param})


def params(opts: Options):
    from .. import api
    return api.params_from(opts.sets, opts.levels)


def engine_takes(name: str) -> bool:
    """Does :func:`dotpuzzle.api.make` take the option ``name`` (subject, jumps) yet?"""
    from .. import api
    return name in inspect.signature(api.make).parameters


def make_kwargs(opts: Options, mask_path=None) -> dict:
    """The keyword arguments of :func:`api.make` for these options (in the worker)."""
    kw = dict(opts.make, params=params(opts))
    if opts.subject is not None and engine_takes("subject"):
        kw["subject"] = str(mask_path) if opts.subject == "mask" else opts.subject
    if opts.jumps is not None and engine_takes("jumps"):
        kw["jumps"] = opts.jumps
    if opts.subject_model is not None:
        kw["subject_model"] = model_of(opts)
    return kw


def model_of(opts: Options):
    """The :class:`~dotpuzzle.subject.zoo.SubjectModel` of these options (None: the shipped
    one), never downloaded: a name is one already in the server's cache."""
    from ..subject.zoo import resolve_model
    m = opts.subject_model
    return None if m is None else resolve_model(m, download=False)
