"""The Python API: the whole pipeline in a few calls.

>>> import dotpuzzle as dp
>>> photo = dp.load_photo("samples/motorcycle.jpg")
>>> drawing = dp.trace(photo)                  # edges -> graph -> path, once per photo
>>> line = drawing.line(level=2)               # the continuous line at a detail level
>>> puzzle = dp.make_puzzle(drawing, level=2, difficulty="medium")
>>> dp.save_pdf(puzzle, "motorcycle.pdf")      # worksheet + answer key

Coordinates in the results of :class:`Drawing` are in working pixels; ``Drawing.to_source``
maps them to the photo's own pixels, which is what every output file uses.

A façade: the calls live here, the work in the modules they call. What a traced photo holds
is :mod:`dotpuzzle.drawing.traced`, the composition of a puzzle's drawing
:mod:`dotpuzzle.puzzle.compose`, the checks of the options :mod:`dotpuzzle.options`, the
``--json`` objects :mod:`dotpuzzle.results`; their public names are importable from here.
"""
from __future__ import annotations

import threading
import time
from dataclasses import replace
from importlib.util import find_spec

# Only what make needs before its subject thread starts is imported here (the options, the
# photo's loading, the model's session: numpy, Pillow, no scipy). The later stages (image's
# edges, walk/, drawing's line, puzzle/: scipy, skimage, rustworkx, reportlab, 0.6 s idle)
# are imported by the functions that use them, and by make on its main thread once it has
# started the subject's (:func:`import_later_stages`): onnxruntime's runs release the GIL, so the
# imports take the other core instead of delaying the model's first pass.
from .image import rows
from .errors import InputError, UsageError
from .drawing.traced import Drawing, check_level, puzzle_edges
from .image.load import Photo, load_photo
from .options import (JUMPS, ORIENTATIONS, PAGES, _check_pair, _check_point, _choice, _whole,
                      check_make_options, params_from, subject_spec)
from .params import Params
from .results import edges_json, result_json, save_json, subject_json
from .subject.zoo import check_model, resolve_model, shipped_model
from .timing import Timings

__all__ = ["Drawing", "JUMPS", "LINE_PER_DOT", "ORIENTATIONS", "PAGES", "beside",
           "check_level", "check_make_options", "check_subject", "default_title", "draw",
           "edges", "edges_json", "import_later_stages", "kernel_share", "make",
           "make_puzzle", "model_for", "params_from", "photo_subject", "puzzle_edges",
           "result_json", "save_json", "subject_drawing", "subject_json", "subject_spec",
           "trace", "traced_with_subject", "warm_subject_model"]


def __getattr__(name):
    """The names re-exported from puzzle.compose, imported on first use (PEP 562; see the
    imports above)."""
    if name in ("LINE_PER_DOT", "subject_drawing"):
        from .puzzle import compose
        return getattr(compose, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | {"LINE_PER_DOT", "subject_drawing"})


def trace(photo, params: Params = Params(), start=None, end=None, work_size: int = 1024,
          keep_filtered: bool = False) -> Drawing:
    """Edges, graph and Eulerian path of a photo (sections 4-5 of the paper).

    Parameters
    ----------
    photo : Photo or path
        A loaded photo, or a file to load at ``work_size``.
    params : Params
    start, end : (x, y), optional
        Custom endpoints of the line in the photo's own pixels; both or neither.
    keep_filtered : bool
        Keep the filtered images F_i (for debug pictures).

    Raises
    ------
    InputError
        The photo has no contours to draw.
    UsageError
        Only one of start/end, or one outside the photo.
    """
    from .image.edges import detect_edges
    from .walk.graph import graph_from_edges
    from .walk.path import find_path

    t = Timings()
    if not isinstance(photo, Photo):
        with t("load"):
            photo = load_photo(photo, work_size)
    _check_pair(start, end)
    if start is not None:
        _check_point("start", start, photo)
        _check_point("end", end, photo)
        start, end = photo.to_work(start), photo.to_work(end)
    edges = detect_edges(photo.image, params, t, keep_filtered)
    if not edges.segments:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    graph = graph_from_edges(edges, params, t)
    if graph.n_edges == 0:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    path = find_path(graph, params, start, end, t)
    return Drawing(photo=photo, params=params, edges=edges, contour_graph=graph, path=path,
                   timings=dict(t), ends=None if start is None else (start, end))


def edges(photo, *, params: Params = Params(), work_size: int = 1024,
          keep_filtered: bool = False):
    """The classified edge map of a photo (section 4): what ``dotpuzzle edges`` draws.

    Parameters
    ----------
    photo : Photo or path
        A loaded photo, or an image file to load at ``work_size``.
    params : Params
    work_size : int
        Long side of the working image in pixels; 0 keeps the photo's own size.
    keep_filtered : bool
        Keep the filtered images F_i (for debug pictures).

    Returns
    -------
    photo : Photo
    edges : Edges
    timings : Timings
        Seconds per stage (``load``, then the edge stages).

    Raises
    ------
    InputError
        The photo cannot be read, or has no contours.
    """
    from .image.edges import detect_edges

    t = Timings()
    if not isinstance(photo, Photo):
        with t("load"):
            photo = load_photo(photo, work_size)
    found = detect_edges(photo.image, params, t, keep_filtered)
    if not found.segments:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    return photo, found, t


def draw(photo, *, params: Params = Params(), work_size: int = 1024, level=None, start=None,
         end=None, seed: int = 0, keep_filtered: bool = False, subject="all",
         subject_model=None):
    """The continuous line of a photo at one detail level or all: what ``dotpuzzle draw`` does.

    Parameters
    ----------
    photo : Photo or path
    params : Params
    work_size : int
    level : int or 'all', optional
        Detail level 1..``params.levels`` (default 2, or n if fewer), or every level.
    start, end : (x, y), optional
        The line's endpoints in the photo's own pixels; both or neither.
    seed : int
    keep_filtered : bool
    subject : str, (x0, y0, x1, y1) or ndarray
        What the line is of (:func:`subject_spec`): ``all`` (the default, the paper's line of
        the whole photo), ``auto``, a rectangle round the subject (photo pixels), a mask file
        or array. A subject's line is its outline and the contours inside it
        (:func:`~dotpuzzle.subject.contours.drawn_contours`), walked as the paper walks.
    subject_model : str or SubjectModel, optional
        The model ``auto`` and a rectangle use (:func:`model_for`).

    Returns
    -------
    drawing : Drawing
        With ``subject`` set (the :class:`~dotpuzzle.subject.find.Subject` drawn) unless
        ``all``; a fallback of ``auto`` draws the whole photo.
    lines : list of Line
        One line, or one per level with ``level='all'`` (coarsest first).

    Raises
    ------
    UsageError
        A level outside 1..n, bad endpoints, a bad subject or model.
    InputError
        A photo that cannot be used.
    """
    if level is None:
        level = min(2, params.levels)
    if level != "all":
        _whole("level", level)
        check_level(level, params.levels)
    subject_spec(subject)
    model = model_for(subject_model, subject)
    t = Timings()
    if not isinstance(photo, Photo):
        with t("load"):
            photo = load_photo(photo, work_size)
    subject = check_subject(photo, subject)
    if subject_spec(subject)[0] == "all":
        drawing = trace(photo, params, start, end, work_size, keep_filtered=keep_filtered)
        drawing = replace(drawing, timings={**t, **drawing.timings})
    else:
        drawing = _subject_traced(traced_with_subject(photo, params, subject, model, start,
                                                      end, work_size, keep_filtered, t))
        if drawing.subject.fallback:
            # make's fallback: the whole photo (not a rectangle found empty drawn as a frame)
            drawing = replace(drawing, subject=_fallen_back(drawing.subject))
    levels = list(range(1, params.levels + 1)) if level == "all" else [level]
    return drawing, [drawing.line(lv, seed) for lv in levels]


def _subject_traced(drawing: Drawing) -> Drawing:
    """The drawing of its subject alone: the subject's outline and inner contours as the
    edges, their graph and walk (the paper's, as a whole photo's); a fallback's (the whole
    photo) is the drawing itself."""
    from .subject.contours import drawn_contours
    from .walk.graph import graph_from_edges
    from .walk.path import find_path
    if drawing.subject.mask.all() or drawing.subject.fallback:
        return drawing
    t = Timings()
    params = drawing.params
    chosen = drawn_contours(drawing.edges, drawing.subject.mask, params.outline_snap)
    graph = graph_from_edges(chosen, params, t)
    if graph.n_edges == 0:      # its outline too small to draw (as make, the whole photo)
        return replace(drawing, subject=replace(
            drawing.subject, fallback=True, method="all",
            reason="the subject is too small to draw its outline"))
    path = find_path(graph, params, *(drawing.ends or (None, None)), t)
    timings = {key: drawing.timings.get(key, 0.0) + t.get(key, 0.0)
               for key in {**drawing.timings, **t}}
    return replace(drawing, edges=chosen, contour_graph=graph, path=path, timings=timings)


def _fallen_back(subject):
    """A fallback ``subject`` (of its own mode, with its reason) as the whole photo."""
    from .puzzle.compose import _whole_photo
    h, w = subject.mask.shape
    whole = _whole_photo(h, w, subject.reason)
    return replace(whole, mode=subject.mode, method="all")


def make_puzzle(drawing: Drawing, level: int | None = None, dots: int | None = None,
                difficulty: str | None = None, template=None, title: str | None = None,
                page: str | None = None, seed: int = 0, gutters=(0.0, 0.0), span=None,
                orientation: str | None = None, subject=None, jumps: str = "draw"):
    """The connect-the-dots puzzle of a drawing.

    Parameters
    ----------
    drawing : Drawing
    level : int, optional
        Detail level; default the template's, else 2. With a subject, how much of its inner
        detail is drawn: at the top level as many inner contours as the dots can draw, at 1
        the outline and the most significant ones.
    dots, difficulty : optional
        The number of dots, or easy / medium / hard / expert; default the template's.
    template : Template or str, optional
        A :class:`~dotpuzzle.template.Template`, a built-in name or a TOML file.
    title : str, optional
        Default: from the photo's file name.
    page : {'a4', 'letter'}, optional
    seed : int
    orientation : {'auto', 'portrait', 'landscape'}, optional
        Default the template's (auto: whichever shows the picture larger).
    span : (i0, i1), optional
        The stretch of the walk to draw (see :meth:`Drawing.puzzle_span`); by default from
        the first to the last edge the puzzle keeps. Whole-photo lines only.
    subject : Subject, optional
        What the drawing is of (:func:`find_subject`): its outline and inner contours, as many
        as the dots can draw (:func:`~dotpuzzle.subject.contours.subject_contours`). None, or
        the whole photo: the paper's line of the whole photo, simplified to the dots.
    jumps : {'draw', 'lift'}
        ``lift``: the solver lifts the pencil for each connection between contours.

    Returns
    -------
    Puzzle
    """
    from .puzzle.compose import (LINE_PER_DOT, _carrying, _fits, _line_stats, _outgrown,
                                 _puzzle_line, printed_subject)
    from .puzzle.layout import dot_count, fewest_dots, layout_puzzle
    from .puzzle.template import Template, load_template

    tpl = template if isinstance(template, Template) else load_template(template)
    if level is None:
        level = min(tpl.level or 2, drawing.levels)
    check_level(level, drawing.levels)
    _choice("jumps", jumps, JUMPS)
    k = dot_count(difficulty, dots, tpl)
    if title is None:
        title = default_title(drawing.photo.path)
    t = Timings()
    fewest = fewest_dots(difficulty, dots, tpl)

    def of(subj, line_per_dot=LINE_PER_DOT):
        source, line = _puzzle_line(drawing, subj, k, level, tpl, page, orientation, seed,
                                    span, t, jumps, line_per_dot)
        ph = drawing.photo
        pz = layout_puzzle(line, drawing.to_source, tpl, k, title, page, seed, gutters, t,
                           frame=drawing.frame if span is not None else None,
                           orientation=orientation, placement=drawing.params.dot_placement,
                           jumps=jumps, source_size=(ph.width, ph.height),
                           details=source.details, fewest=fewest,
                           subject_box=printed_subject(subj, drawing) if span is None else None)
        return replace(pz, stats={**pz.stats, **_line_stats(source, line)},
                       subject=subject_json(subj, ph))

    grows = drawing.params.dot_placement == "shape" and span is None and jumps == "draw"
    pz = _carrying(of, subject, k, fewest, grows)
    wider = _outgrown(subject, pz, fewest, drawing.edges.shape)
    if wider is not None:
        # the subject cannot carry the difficulty's dots with room for their numbers: the
        # whole photo, if that does better
        try:
            alt = _carrying(of, wider, k, fewest, grows)
        except UsageError:          # the whole photo's jumps do not fit its dots either
            alt = None
        if alt is not None and _fits(alt, fewest) > _fits(pz, fewest):
            pz = alt
    drawing.timings.update({key: drawing.timings.get(key, 0.0) + v for key, v in t.items()})
    return pz


def default_title(path) -> str:
    """A title from a file name: ``my_cat-2.jpg`` -> ``My Cat 2``; characters the pages'
    fonts cannot print (an emoji) are left out, not printed as empty boxes."""
    from pathlib import Path as _P
    from .drawing.fonts import unprintable
    stem = _P(str(path)).stem.replace("_", " ").replace("-", " ").strip()
    bad = set(unprintable(stem))
    stem = "".join(c for c in stem if c not in bad).strip()
    if stem.startswith("<") or not stem:
        return "Connect the dots"
    return " ".join(w[:1].upper() + w[1:] for w in stem.split())


def photo_subject(photo: Photo, subject="auto", model=None, method: str = "model"):
    """The subject of a photo (:func:`~dotpuzzle.subject.find.find_subject`) from a
    ``subject`` option (see :func:`subject_spec`), at the working size.

    ``model``: the :class:`~dotpuzzle.subject.zoo.SubjectModel` of ``auto`` and a rectangle
    (None: the shipped one); ``method``: ``model`` or ``saliency`` (the classical stage),
    as ``Params.subject_method``."""
    from .subject.find import find_subject
    from .subject.mask import load_mask

    mode, value = subject_spec(subject)
    how = dict(method=method, model=model)
    if mode == "rect":
        return find_subject(photo.image, "rect", rect=_subject_box(photo, value), **how)
    if mode == "mask" and isinstance(value, str):
        value = load_mask(value, photo.image.shape[:2])
    try:
        return find_subject(photo.image, mode, mask=value, **how)
    except UsageError as e:         # the API's mask is its subject option
        if e.param != "mask":
            raise
        raise UsageError(e.message, param="subject") from None


def _subject_box(photo: Photo, value):
    """A subject rectangle (photo pixels) as the working pixels it covers of the photo.

    Raises
    ------
    UsageError
        It covers less than 4 working pixels either way (``param="subject"``).
    """
    (x0, y0), (x1, y1) = photo.to_work(value[:2]), photo.to_work(value[2:])
    h, w = photo.image.shape[:2]
    box = (max(0.0, x0), max(0.0, y0), min(float(w), x1), min(float(h), y1))
    if box[2] - box[0] < 4 or box[3] - box[1] < 4:
        raise UsageError(f"outside the photo ({photo.width}x{photo.height} pixels)",
                         param="subject", value=",".join(f"{v:g}" for v in value))
    return box


def check_subject(photo: Photo, subject="auto"):
    """A ``subject`` option checked against the loaded photo, before any work: a rectangle
    off the photo is refused, and a mask file is read (a bad one refused) into its array.

    Returns
    -------
    The option to pass on: ``subject``, or the mask file's array at the working size.
    """
    from .subject.mask import load_mask
    mode, value = subject_spec(subject)
    if mode == "rect":
        _subject_box(photo, value)
    if mode == "mask" and isinstance(value, str):
        return load_mask(value, photo.image.shape[:2])
    return subject


def model_for(spec=None, subject="auto"):
    """The model a ``subject_model`` option names (:func:`~dotpuzzle.subject.zoo.resolve_model`),
    downloaded if need be, when ``subject`` needs one (``auto``, a rectangle); else None.

    Raises
    ------
    UsageError
        ``param="subject_model"``: an unknown name, a bad file, a download that failed or
        whose sha256 differs from the published one.
    """
    check_model(spec)           # refused even where unused, as make refuses it
    if subject_spec(subject)[0] not in ("auto", "rect"):
        return None
    return resolve_model(spec)


def warm_subject_model(model=None):
    """Load ``model``'s inference session now (None: the shipped model's), so that the first
    photo of a batch or server worker does not wait for it: what the workers call as they
    start. The session is the subject stage's (``dotpuzzle.subject.model.session``, one per
    model file and process); without onnxruntime this does nothing."""
    from .subject import model as stage
    if stage.available():
        stage.session(str((model or shipped_model()).path))


def make(photo, *, params: Params = Params(), work_size: int = 1024, level: int | None = None,
         dots: int | None = None, difficulty: str | None = None, template=None,
         title: str | None = None, page: str | None = None, orientation: str | None = None,
         start=None, end=None, seed: int = 0, subject="auto", jumps: str = "draw",
         subject_model=None, keep_filtered: bool = False):
    """A whole connect-the-dots puzzle from a photo: what ``dotpuzzle make`` does.

    Every option is checked (:func:`check_make_options`) before the photo is read, and the
    subject against the photo once it is loaded (:func:`check_subject`); then :func:`trace`
    beside :func:`photo_subject` (:func:`traced_with_subject`; the model's session begun as
    make starts) and :func:`make_puzzle` do the work.

    Parameters
    ----------
    photo : Photo or path
        A loaded photo, or an image file to load at ``work_size``.
    params : Params
        The pipeline's parameters (see :func:`params_from` for ``--set`` strings).
    work_size : int
        Long side of the working image in pixels; 0 keeps the photo's own size.
    level : int, optional
        Detail level 1..``params.levels``; default the template's, else 2.
    dots, difficulty : int (10..2000) or {'easy', 'medium', 'hard', 'expert'}, optional
        The number of dots, or a difficulty (not both); default the template's difficulty.
    template : Template or str, optional
        A template, a built-in name or a TOML file (default ``classroom``).
    title : str, optional
        Default: from the photo's file name (:func:`default_title`).
    page, orientation : {'a4', 'letter'}, {'auto', 'portrait', 'landscape'}, optional
        Default the template's.
    start, end : (x, y), optional
        The line's endpoints in the photo's own pixels; both or neither.
    seed : int
    subject : str, (x0, y0, x1, y1) or ndarray
        What the puzzle draws (:func:`subject_spec`): ``auto``, ``all``, a rectangle round
        the subject (photo pixels), a mask file or array.
    jumps : {'draw', 'lift'}
        Whether the solver draws the connections between contours or lifts the pencil.
    subject_model : str or SubjectModel, optional
        The model ``auto`` and a rectangle find the subject with (:func:`model_for`): a
        known name (``u2netp``, ``isnet-general-use``; downloaded once into the user's cache,
        before the photo is read), an ONNX file, or a
        :class:`~dotpuzzle.subject.zoo.SubjectModel`; default the shipped model.
    keep_filtered : bool
        Keep the filtered images F_i (for debug pictures).

    Returns
    -------
    drawing : Drawing
    puzzle : Puzzle
        ``puzzle.subject`` says how the subject was chosen, and whether ``auto`` fell back.

    Raises
    ------
    UsageError
        A bad option (``param`` and ``value`` name it).
    InputError
        A photo or template file that cannot be used, or a photo without contours.
    """
    tpl = check_make_options(params=params, work_size=work_size, level=level, dots=dots,
                             difficulty=difficulty, template=template, title=title, page=page,
                             orientation=orientation, start=start, end=end, seed=seed,
                             subject=subject, jumps=jumps, subject_model=subject_model)
    model = model_for(subject_model, subject)       # downloaded before any edge work
    drawing = _made_drawing(photo, params, subject, model, _floats(start), _floats(end),
                            work_size, keep_filtered)
    puzzle = make_puzzle(drawing, level, dots, difficulty, tpl, title, page, seed,
                         orientation=orientation, subject=drawing.subject, jumps=jumps)
    if puzzle.subject.get("fallback") and not drawing.subject.fallback:
        from .puzzle.compose import _whole_photo
        # fell back for the dots: the mask used is all
        drawing = replace(drawing, subject=_whole_photo(*drawing.edges.shape,
                                                        puzzle.subject["reason"]))
    return drawing, puzzle


def _made_drawing(photo, params, subject, model, start, end, work_size, keep_filtered):
    """make's drawing, its subject found: the model's session begun on a thread of its own
    before the photo loads (:func:`_session_early`) and waited for before this returns,
    whatever is raised (a child forked later would inherit its lock held); the subject
    checked against the photo before the trace."""
    kernels, session_done = _session_early(model, subject, params.subject_method)
    try:
        t = Timings()
        if not isinstance(photo, Photo):
            with t("load"):
                photo = load_photo(photo, work_size)
        subject = check_subject(photo, subject)       # refused now, not after the trace
        return traced_with_subject(photo, params, subject, model, start, end, work_size,
                                   keep_filtered, timings=t, kernels=kernels, puzzle=True)
    finally:
        session_done(wait_only=True)


def _floats(xy):
    return None if xy is None else tuple(float(v) for v in xy)


def traced_with_subject(photo: Photo, params: Params, subject, model=None, start=None,
                        end=None, work_size: int = 1024, keep_filtered: bool = False,
                        timings=None, kernels=None, puzzle: bool = False) -> Drawing:
    """:func:`trace` and the photo's subject (:func:`photo_subject`, timed as ``subject``),
    the subject found on a thread of its own (:func:`beside`) while this one traces: neither
    needs the other's result, onnxruntime's runs and the image kernels release the GIL, and
    the model runs take longer than the trace on one core (docs/benchmarks.md, section 14).

    The endpoints are checked before the subject's thread starts; then errors are raised as
    the two in turn would raise them: the trace's first (once the subject's thread has
    ended, so that none is left running, a KeyboardInterrupt too), then the subject's. The
    subject stage's notices (no onnxruntime) are said only once the trace has succeeded.
    The bytes are those of the two in turn. The two stages' timings overlap: each is its
    own wall seconds, and the ``--json`` ``total``, their sum, is more than make took.

    Parameters
    ----------
    photo : Photo
    params : Params
    subject : str, (x0, y0, x1, y1) or ndarray
        Checked already (:func:`check_subject`).
    model : SubjectModel, optional
        The model ``auto`` and a rectangle use (:func:`model_for`).
    start, end : (x, y), optional
        The line's endpoints in the photo's own pixels; both or neither.
    work_size : int
    keep_filtered : bool
    timings : dict, optional
        The seconds so far (the load's), first in the drawing's.
    kernels : int, optional
        The kernels' threads while the model runs (default: the split of
        :func:`~dotpuzzle.subject.model.split`, where a model runs).
    puzzle : bool
        A puzzle is made of the drawing next (``make``): the puzzle stage's modules are
        imported beside the model too (:func:`import_later_stages`).

    Returns
    -------
    Drawing
        With ``subject`` set; a rectangle with nothing found in it falls back to the whole
        photo.

    Raises
    ------
    UsageError, InputError
        As :func:`trace`, then as :func:`photo_subject`.
    """
    _check_pair(start, end)             # a usage error at once, not after the model's run
    if start is not None:
        _check_point("start", start, photo)
        _check_point("end", end, photo)
    if kernels is None:
        kernels = kernel_share(model, subject, params.subject_method)
    model_runs = _runs_model(model, subject, params.subject_method) and _onnxruntime_found()
    from .subject import find       # noqa: F401 - the subject's thread imports none of ours
    imported = threading.Event()    # set once this thread has imported the later stages
    if not model_runs:
        # the classical stage imports scipy on the subject's thread: the later stages' imports
        # go first, so that no two threads import the same modules at once
        _imported_later(imported, puzzle)
    notices = []
    subject_done = beside(_found_subject, photo, subject, model, params.subject_method,
                          notices, imported, kernels=kernels)
    try:
        if model_runs:
            _imported_later(imported, puzzle)       # while the model's first pass runs
        drawing = trace(photo, params, start, end, work_size, keep_filtered)
    except BaseException:               # KeyboardInterrupt too: the thread is awaited
        subject_done(wait_only=True)
        raise
    from .subject.find import say
    try:
        found, seconds = subject_done()
    finally:
        say(notices)                    # as in turn: after the trace, before its error
    timings = {**(timings or {}), **drawing.timings, "subject": seconds}
    return replace(drawing, timings=timings, subject=found)


def _found_subject(photo, subject, model, method, notices, imported):
    """The subject of ``photo`` as make uses it, and the seconds it took: a rectangle with
    nothing found in it falls back to the whole photo. The stage's notices go to
    ``notices`` (said by the caller).

    Two threads importing the same modules at once can meet a half-made one (scipy's,
    on Python 3.11), so this thread imports nothing the caller's is importing: the model's
    runs need only what was imported before this thread began (and onnxruntime's own
    modules, which nothing else imports, where no session was begun early: draw), and the
    scipy.ndimage its masks need next the caller imports first
    (:func:`import_later_stages`; asked for while that runs, it is waited for holding no
    import lock of this thread's). Anything else (the classical stage, where onnxruntime is found but cannot be imported; the whole photo of
    a rectangle's fallback) waits for ``imported``, set once the caller's imports are done."""
    from .subject import model as learned
    from .subject.find import notices_kept
    t0 = time.perf_counter()
    if not (_runs_model(model, subject, method) and learned.available()):
        imported.wait()
    with notices_kept(notices):
        found = photo_subject(photo, subject, model, method=method)
    if found.fallback and found.method == "rect":
        # nothing found in the rectangle: the whole photo, not the rectangle's frame drawn
        imported.wait()
        found = _fallen_back(found)
    return found, time.perf_counter() - t0


def _runs_model(model, subject, method) -> bool:
    return (model is not None and method == "model"
            and subject_spec(subject)[0] in ("auto", "rect"))


def kernel_share(model, subject, method):
    """The kernels' threads while the model runs beside them (the free cores its session's
    threads leave: :func:`~dotpuzzle.subject.model.split`), the model's planned for its
    session; None (no limit) where the subject needs no model run. What ``make`` and the
    web page's work decide once, before the trace and the subject's thread start.

    Parameters
    ----------
    model : SubjectModel or None
    subject : str, (x0, y0, x1, y1) or ndarray
    method : {'model', 'saliency'}

    Returns
    -------
    int or None
    """
    if not _runs_model(model, subject, method):
        return None
    from .subject import model as stage
    n_model, kernels = stage.split(str(model.path))
    stage.plan(str(model.path), n_model)        # whichever thread makes the session
    return kernels


def beside(fn, *args, kernels=None):
    """``fn(*args)`` started on a thread of its own: how make (and the web's kept drawings)
    find the subject while the photo is traced.

    Parameters
    ----------
    fn : callable
    *args
        Its arguments.
    kernels : int, optional
        At most this many threads for the kernels the calling thread runs until ``fn``
        has returned (:func:`~dotpuzzle.image.rows.share`): the model's threads keep
        their cores. Other threads' kernels are not limited.

    Returns
    -------
    result : callable
        Waits for the thread, then returns ``fn``'s result or raises its error in the
        caller's thread (``result(wait_only=True)``: only waits). The thread is no daemon,
        and the callers here always wait for it, even when the trace beside it raises
        (a KeyboardInterrupt too), so none is left running once they return; the CLI ends
        with ``os._exit``, which would not wait for it.
    """
    out = {}
    lift = rows.share(kernels) if kernels is not None else _no_wait

    def run():
        try:
            out["value"] = fn(*args)
        except BaseException as e:      # raised in the caller's thread below
            out["error"] = e
        finally:
            lift()                      # the model is done: the kernels' cores back

    worker = threading.Thread(target=run, name=f"dotpuzzle-{fn.__name__.lstrip('_')}")
    worker.start()

    def result(wait_only=False):
        try:
            worker.join()
        finally:
            lift()
        if wait_only:
            return None
        if "error" in out:
            raise out["error"]
        return out["value"]
    return result


def _session_early(model, subject, method):
    """The model's inference session begun now on a thread of its own, while the photo loads
    and the trace begins, before the subject's thread asks for it: onnxruntime's import
    (0.3 s) and the session (0.1-0.3 s) off the main thread, which holds the GIL for neither
    (the kernels release it). The window over which the free cores are measured starts
    here, unless too short (:func:`~dotpuzzle.image.rows.free_cores`); the split of them
    between the model and the kernels is decided here, once, on the calling thread.

    Returns
    -------
    kernels : int or None
        The kernels' threads while the model runs (None: no model runs).
    wait : callable
        Waits for the session's thread (nothing where none was started): make waits for
        it before it returns, so that no thread holds the session's lock at a later fork.
    """
    rows.mark()
    kernels = kernel_share(model, subject, method)
    if kernels is None:
        return None, _no_wait
    from .subject import model as stage
    path = str(model.path)
    if not _onnxruntime_found() or stage.made(path):
        return kernels, _no_wait
    return kernels, beside(_session, stage, path)


def _onnxruntime_found() -> bool:
    """Whether onnxruntime is installed, without importing it (make's session thread does)."""
    try:
        return find_spec("onnxruntime") is not None
    except (ValueError, ImportError):       # a stub module without a spec: not usable
        return False


def _imported_later(imported: threading.Event, puzzle: bool) -> None:
    """:func:`import_later_stages`, then ``imported`` set, whatever is raised (the subject's thread
    may be waiting for it)."""
    try:
        import_later_stages(puzzle)
    finally:
        imported.set()


def import_later_stages(puzzle: bool = False) -> None:
    """The trace's modules, and with ``puzzle`` the puzzle stage's, imported now on this
    thread: what :func:`trace` and :func:`make_puzzle` would import on first use (scipy,
    skimage, rustworkx, reportlab: 0.6 s idle). make's main thread calls it once it has
    started the subject's thread, whose model runs release the GIL, so that the imports
    take the other core rather than delay the model. The image stage's come first: its
    scipy.ndimage is what the subject's thread needs next (to clean the first mask), and
    it is imported first of all (:func:`_found_subject`)."""
    from scipy import ndimage       # noqa: F401 - each imported for the time it takes
    from .image import edges        # noqa: F401
    from .walk import path          # noqa: F401
    from .drawing import line       # noqa: F401
    if puzzle:
        from .subject import contours               # noqa: F401
        from .puzzle import compose, layout, page   # noqa: F401


def _no_wait(wait_only=False):
    return None


def _session(stage, path):
    try:
        if stage.available():
            stage.session(path)         # on the threads planned
    except Exception:       # noqa: BLE001 - the subject's thread asks again, and says it
        pass
