"""The Python API: the whole pipeline in a few calls.

>>> import dotpuzzle as dp
>>> photo = dp.load_photo("samples/motorcycle.jpg")
>>> drawing = dp.trace(photo)                  # edges -> graph -> path, once per photo
>>> line = drawing.line(level=2)               # the continuous line at a detail level
>>> puzzle = dp.make_puzzle(drawing, level=2, difficulty="medium")
>>> dp.save_pdf(puzzle, "motorcycle.pdf")      # worksheet + answer key

Coordinates in the results of :class:`Drawing` are in working pixels; ``Drawing.to_source``
maps them to the photo's own pixels, which is what every output file uses.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

import numpy as np

from .image.edges import Edges, detect_edges
from .errors import InputError, UsageError
from .walk.graph import Graph, graph_from_edges
from .drawing.line import Line, draw_line, kept_span, significant_edges
from .image.load import Photo, load_photo
from .params import Params
from .walk.path import EulerPath, find_path
from .timing import Timings


@dataclass(frozen=True)
class Drawing:
    """Everything the line of a photo is derived from; lines of any level come from it."""

    photo: Photo
    params: Params
    edges: Edges
    contour_graph: Graph
    path: EulerPath
    timings: dict = field(default_factory=dict, compare=False)
    ends: tuple | None = None       # the custom endpoints given, in working pixels
    subject: object = None          # the Subject a puzzle of it draws (make), if any
    details: tuple = ()             # given details printed as thin lines (working pixels)

    @property
    def levels(self) -> int:
        return self.params.levels

    def line(self, level: int | None = None, seed: int = 0, max_edges: int | None = None,
             span=None) -> Line:
        """The continuous line at ``level`` (default: the finest, n).

        ``max_edges`` keeps only that many of the most significant contour edges (the rest
        become auxiliary connections): how a puzzle fits its line to its number of dots. The
        line then runs from its first to its last kept edge, or over the walk's ``span``.
        """
        level = self.levels if level is None else int(level)
        check_level(level, self.levels)
        t = Timings()
        with t("drawing"):
            keep = None if max_edges is None else \
                significant_edges(self.path.graph, level, max_edges)
            if span is None and keep is not None:
                span = kept_span(self.path.walk, keep)
            ln = draw_line(self.path.graph, self.path.walk, level, self.params, seed, keep, span)
        self.timings["drawing"] = self.timings.get("drawing", 0.0) + t["drawing"]
        return ln

    @property
    def frame(self):
        """The contours' extent in photo pixels (x0, y0, x1, y1)."""
        pts = self.to_source(np.vstack(self.path.graph.polylines))
        return (*pts.min(axis=0), *pts.max(axis=0))

    def puzzle_span(self, level: int, dots: int):
        """The walk stretch a puzzle of ``dots`` dots at ``level`` draws: give it to the puzzles
        of a differentiated set so that they all share their start and end."""
        keep = significant_edges(self.path.graph, level, puzzle_edges(dots))
        return kept_span(self.path.walk, keep)

    def to_source(self, xy):
        return self.photo.to_source(xy)

    def stats(self, line: Line | None = None) -> dict:
        """The contract's stats; with a line, its path and retraced lengths in photo pixels."""
        scale = float(np.mean(self.photo.scale))
        st = {"detected_edges": len(self.edges.segments)}
        st.update(self.path.stats)
        for key in ("auxiliary_length", "walk_length", "walk_retraced_length"):
            st[key] = round(st[key] * scale, 2)
        if line is not None:
            st["path_length"] = round(line.stats["line_length"] * scale, 2)
            st["retraced_length"] = round(line.stats["retraced_length"] * scale, 2)
            st["curls"] = line.stats["curls"]
            st["cusps"] = line.stats["cusps"]
        else:
            st["path_length"] = st["walk_length"]
            st["retraced_length"] = st["walk_retraced_length"]
        return st


def check_level(level, levels):
    """Refuse a detail level outside 1..``levels``.

    Raises
    ------
    UsageError
        ``level=4: must lie in 1..3 (the number of levels)``.
    """
    if not 1 <= level <= levels:
        raise UsageError(f"must lie in 1..{levels} (the number of levels)", param="level",
                         value=level)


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
    t = Timings()
    if not isinstance(photo, Photo):
        with t("load"):
            photo = load_photo(photo, work_size)
    found = detect_edges(photo.image, params, t, keep_filtered)
    if not found.segments:
        raise InputError(f"{photo.path}: no contours found in the photo (is it blank?)")
    return photo, found, t


def draw(photo, *, params: Params = Params(), work_size: int = 1024, level=None, start=None,
         end=None, seed: int = 0, keep_filtered: bool = False):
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

    Returns
    -------
    drawing : Drawing
    lines : list of Line
        One line, or one per level with ``level='all'`` (coarsest first).

    Raises
    ------
    UsageError
        A level outside 1..n, or bad endpoints.
    InputError
        A photo that cannot be used.
    """
    if level is None:
        level = min(2, params.levels)
    if level != "all":
        _whole("level", level)
        check_level(level, params.levels)
    drawing = trace(photo, params, start, end, work_size, keep_filtered=keep_filtered)
    levels = list(range(1, params.levels + 1)) if level == "all" else [level]
    return drawing, [drawing.line(lv, seed) for lv in levels]


def puzzle_edges(k: int) -> int:
    """Contour edges a puzzle of K dots can show: each needs about three dots of its own."""
    return max(3, k // 3)


def make_puzzle(drawing: Drawing, level: int | None = None, dots: int | None = None,
                difficulty: str | None = None, template=None, title: str | None = None,
                page: str | None = None, seed: int = 0, gutters=(0.0, 0.0), span=None,
                orientation: str | None = None, subject=None, jumps: str = "draw"):
    """The connect-the-dots puzzle of a drawing.

    Parameters
    ----------
    drawing : Drawing
    level : int, optional
        Detail level; default the template's, else 2.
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
                           subject_box=_printed_subject(subj, drawing) if span is None else None)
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


#: A whole photo's group whose puzzle leaves dots out is grown again this much longer, at
#: most twice: at 1.5 spacings a dot the samples, coffee and rocket got exactly K on 12 of
#: their 15 easy to hard puzzles, and the motorcycle's expert 292 dots (under its range's
#: 300); grown again, 15 of 15 (docs/benchmarks.md section 12)
GROW_AGAIN = 1.5


#: More dots than this (expert's), and no group of the whole photo's contours kept its
#: numbers clear on the samples, coffee and rocket: all five took the contours by rank after
#: three groups were laid out (up to 10 s; docs/benchmarks.md section 12)
GROUP_MOST_DOTS = 300


def _carrying(of, subject, k, fewest, grows=True):
    """``of(subject)``, the puzzle of a subject; for the whole photo, whose group of contours
    is grown to :data:`LINE_PER_DOT` spacings a dot, grown :data:`GROW_AGAIN` times longer
    while it carries fewer than ``k`` dots, its numbers are not clear or its order is
    ambiguous (a jump's chord over a dot): a longer line has more room beside it and more
    jumps, so it is only as long as the dots need. Where no group keeps the difficulty
    (:func:`_keeps`), the contours by rank alone are tried too: spread over the photo, they
    leave the numbers more room (the motorcycle's expert: 405 dots, 5 numbers unclear, where
    its group's 300 had 16). The puzzle that keeps the difficulty best, the first of those.
    Over :data:`GROUP_MOST_DOTS` dots the contours by rank come first, a group only where
    their jumps are more than their dots can end."""
    whole = grows and (subject is None or subject.mask.all())
    if whole and k > GROUP_MOST_DOTS:
        try:
            return of(subject, 0.0)
        except UsageError:
            pass
    if not whole:
        return of(subject)
    best = of(subject)
    kept = _keeps(best, fewest)
    for times in (GROW_AGAIN, GROW_AGAIN ** 2):
        unambiguous, _, clear, _ = kept
        if best.n_dots >= k and unambiguous and clear:
            return best
        try:
            pz = of(subject, LINE_PER_DOT * times)
        except UsageError:          # longer, more jumps than its dots can end: no better
            break
        key = _keeps(pz, fewest)
        if key > kept:
            best, kept = pz, key
    if not all(kept[:2]):
        try:
            by_rank = of(subject, 0.0)
        except UsageError:          # by rank, more jumps than dots can end: not an option
            return best
        if _keeps(by_rank, fewest) > kept:
            best = by_rank
    return best


def _keeps(pz, fewest):
    """How well a whole photo's puzzle keeps its difficulty: its order unambiguous (no dot
    on the chord of two others), then :func:`_fits`."""
    from .puzzle.layout import ambiguous_pairs
    return (not ambiguous_pairs(pz.dots, pz.dot_radius_mm), *_fits(pz, fewest))


def _fits(pz, fewest):
    """How well a puzzle keeps its difficulty: (in range and clear, clear, dots)."""
    clear = pz.stats.get("labels_unclear", 0) <= 0.02 * pz.n_dots
    return (clear and pz.n_dots >= fewest, clear, pz.n_dots)


#: An ``auto`` subject whose puzzle carries at least this share of the difficulty's least
#: dots, its numbers clear, is kept: a subject drawn with fewer dots reads better than the
#: whole photo's contours with all of them (at hard and expert the whole photo took over 15 of
#: the 38 study puzzles, at 25-44% auxiliary, once numbers without room dropped their dots)
OUTGROWN = 0.5


def _outgrown(subject, pz, fewest, shape):
    """The whole photo as an ``auto`` subject's fallback, when its puzzle has numbers without
    room or fewer than ``OUTGROWN`` of the ``fewest`` dots; else None."""
    if subject is None or subject.mode != "auto" or subject.fallback:
        return None
    fits, clear, n = _fits(pz, fewest)
    if fits or (clear and n >= OUTGROWN * fewest):
        return None
    why = (f"no clear subject for {pz.stats['dots_asked']} dots: its contours carry "
           f"{pz.n_dots}" + ("" if _fits(pz, fewest)[1] else " and their numbers find no room"))
    return _whole_photo(*shape, why)


def _puzzle_line(drawing: Drawing, subject, k, level, tpl, page, orientation, seed, span, t,
                 jumps="draw", line_per_dot=None):
    """The drawing a puzzle's line comes from, and the line: the contours chosen to fit its
    ``k`` dots (``dot_placement="shape"``), or the paper's line simplified to them."""
    if drawing.params.dot_placement == "shape" and span is None:
        with t("subject"):
            source = subject_drawing(drawing, subject, k, level, tpl, page, orientation,
                                     jumps, line_per_dot)
        return source, source.line(source.levels, seed)
    return drawing, drawing.line(level, seed, max_edges=puzzle_edges(k), span=span)


JUMPS = ("draw", "lift")


def _line_stats(source: Drawing, line) -> dict:
    """The puzzle's own line: its graph's figures and lengths, in photo pixels."""
    st = source.stats(line)
    scale = float(np.mean(source.photo.scale))
    keys = ("odd_vertices", "graph_edges", "duplicate_edges", "auxiliary_edges", "path_length",
            "retraced_length")
    out = {key: st[key] for key in keys if key in st}
    out["auxiliary_length"] = round(line.stats.get("auxiliary_length", 0.0) * scale, 2)
    out["contours"] = len(source.edges.segments)
    return out


def subject_json(subject, photo: Photo) -> dict:
    """The contract's ``subject`` object: how the drawing's subject was chosen (photo px)."""
    if subject is None:
        return {"mode": "all", "bbox": [0, 0, photo.width, photo.height], "area_share": 1.0,
                "fallback": False}
    x0, y0, x1, y1 = subject.bbox
    (a, b), (c, d) = photo.to_source(np.array([[x0, y0], [x1, y1]], float))
    out = {"mode": subject.mode, "bbox": [int(round(a)), int(round(b)), int(round(c)),
                                          int(round(d))],
           "area_share": round(float(subject.area_share), 4), "fallback": bool(subject.fallback)}
    if subject.fallback:
        out["reason"] = subject.reason
    return out


def _printed_subject(subject, drawing: Drawing):
    """The box (photo px) of the photo a subject's puzzle prints, to fill the page; None for
    the whole photo (``all``, and ``auto``'s fallback, as the contract has it: its group of
    contours is printed with the photo's whole frame on the page, as ``all``'s)."""
    if subject is None or subject.mask.all():
        return None
    # the box's edges, x1 and y1 exclusive, as coordinates of pixel centres (the line's)
    x0, y0, x1, y1 = np.asarray(subject.bbox, float) - 0.5
    (a, b), (c, d) = drawing.to_source(np.array([[x0, y0], [x1, y1]], float))
    return (float(a), float(b), float(c), float(d))


def _whole_photo(h, w, reason=""):
    """The whole photo as the subject: ``all``, or ``auto``'s fallback for ``reason``."""
    from .subject.find import Subject
    return Subject(np.ones((h, w), bool), (0, 0, w, h), 1.0, bool(reason), reason,
                   "auto" if reason else "all")


#: The whole photo's group of contours (:func:`~dotpuzzle.subject.group.grow_group`) is
#: grown to at least this many of the template's dot spacings a dot: the dots gather where
#: the line turns and their numbers need room beside it, so a line of K spacings carried K
#: dots on 7 of 15 easy to hard whole-photo puzzles (the samples, coffee and rocket), one of
#: 1.5 on 12, one of 2 on 14 at more auxiliary (docs/benchmarks.md section 12)
LINE_PER_DOT = 1.5


def subject_drawing(drawing: Drawing, subject, k: int, level: int, template, page=None,
                    orientation=None, jumps: str = "draw", line_per_dot=None) -> Drawing:
    """The drawing of a puzzle of ``k`` dots: the subject's outline and inner contours up to
    ``level``, as many as the dots can draw at ``params.detail_tolerance_mm`` on the page,
    walked into one line with the drawing's custom ends; with the template's given details
    (:func:`~dotpuzzle.subject.contours.given_details`) in ``details``. Jumps the solver
    draws are kept short; with ``jumps="lift"`` an inner contour may lie anywhere. The
    whole photo's contours are a group grown to ``line_per_dot`` dot spacings a dot
    (default :data:`LINE_PER_DOT`; 0: no group, its contours by rank alone)."""
    from .puzzle.layout import dot_spacing, picture_scale
    from .subject.contours import subject_contours

    params, ph = drawing.params, drawing.photo
    if subject is None:
        h, w = drawing.edges.shape
        subject = _whole_photo(h, w)
    x0, y0, x1, y1 = subject.bbox
    mm_per_px = picture_scale(template, (x1 - x0, y1 - y0), page, orientation)
    chosen, details = subject_contours(drawing.edges, subject.mask, k,
                                       params.detail_tolerance_mm / mm_per_px, level,
                                       snap_px=params.outline_snap,
                                       details=template.given_details,
                                       jump_share=np.inf if jumps == "lift"
                                       or line_per_dot == 0 else None,
                                       least_px=(line_per_dot or LINE_PER_DOT) * k
                                       * dot_spacing(template) / mm_per_px)
    if not chosen.segments:
        return drawing
    t = Timings()
    # the whole photo's group holds its own jumps as short as its dots allow (subject/
    # group.py): a contour left out cuts the line it was grown to for them, and the group
    # grown again for the dots jumped more (hard: 14-36% auxiliary with this guard, 11-34%
    # without, on the samples, coffee and rocket)
    guard = jumps == "draw" and not subject.mask.all()
    chosen, graph, path = _walked(chosen, params, drawing.ends or (None, None), t,
                                  AUX_SHARE if guard else np.inf)
    return Drawing(photo=ph, params=params, edges=chosen, contour_graph=graph, path=path,
                   timings=dict(t), ends=drawing.ends, details=details)


#: The share of a puzzle's walk its drawn jumps may take: the contract's 10% of the line, less
#: a little for the curves (the estimate of :func:`~dotpuzzle.subject.contours._by_rank`
#: misses jumps the Euler walk adds, 11-15% on two of the study's hard puzzles)
AUX_SHARE = 0.09


def _walked(chosen: Edges, params: Params, ends, t, share=AUX_SHARE, rounds=8):
    """The graph of ``chosen`` and its walk; while the walk's jumps take over ``share`` of it,
    the contour with the longest jumps (:func:`~dotpuzzle.subject.contours.jump_lengths`,
    never the longest contour) is left out and the walk found again."""
    from .polyline import length
    from .subject.contours import jump_lengths

    # a puzzle's dots cannot retrace a contour (two numbers on one dot): odd vertices are
    # always joined directly, by a jump, never by duplicating contour edges
    walk_params = replace(params, kappa=1.0, epsilon=10000.0)
    for round_ in range(rounds + 1):
        graph = graph_from_edges(chosen, params, t)
        path = find_path(graph, walk_params, *ends, t)
        st = path.stats
        if st["auxiliary_length"] <= share * st["walk_length"] or round_ == rounds:
            break
        longest = int(np.argmax([length(p) for p in chosen.segments]))
        cost = jump_lengths(chosen.segments, longest)
        if len(cost) < 2 or cost.max() <= 0:
            break
        worst = int(np.argmax(cost))
        keep = np.arange(len(chosen.segments)) != worst
        chosen = replace(chosen, segments=tuple(p for p, k in zip(chosen.segments, keep) if k),
                         levels=chosen.levels[keep], closed=chosen.closed[keep])
    return chosen, graph, path


def default_title(path) -> str:
    """A title from a file name: ``my_cat-2.jpg`` -> ``My Cat 2``."""
    from pathlib import Path as _P
    stem = _P(str(path)).stem.replace("_", " ").replace("-", " ").strip()
    if stem.startswith("<") or not stem:
        return "Connect the dots"
    return " ".join(w[:1].upper() + w[1:] for w in stem.split())


PAGES = ("a4", "letter")
ORIENTATIONS = ("auto", "portrait", "landscape")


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
                       jumps="draw"):
    """Check every option of :func:`make` before any work (cheap: no photo is read).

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
    from .puzzle.layout import dot_count
    from .puzzle.template import Template, load_template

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
    _choice("page", page, PAGES)
    _choice("orientation", orientation, ORIENTATIONS)
    _check_pair(start, end)
    _whole("seed", seed, 0)
    subject_spec(subject)
    _choice("jumps", jumps, JUMPS)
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


def photo_subject(photo: Photo, subject="auto"):
    """The subject of a photo (:func:`~dotpuzzle.subject.find.find_subject`) from a
    ``subject`` option (see :func:`subject_spec`), at the working size."""
    from .subject.find import find_subject
    from .subject.mask import load_mask

    mode, value = subject_spec(subject)
    if mode == "rect":
        (x0, y0), (x1, y1) = photo.to_work(value[:2]), photo.to_work(value[2:])
        h, w = photo.image.shape[:2]
        box = (max(0.0, x0), max(0.0, y0), min(float(w), x1), min(float(h), y1))
        if box[2] - box[0] < 4 or box[3] - box[1] < 4:
            raise UsageError(f"outside the photo ({photo.width}x{photo.height} pixels)",
                             param="subject", value=",".join(f"{v:g}" for v in value))
        return find_subject(photo.image, "rect", rect=box)
    if mode == "mask" and isinstance(value, str):
        value = load_mask(value, photo.image.shape[:2])
    return find_subject(photo.image, mode, mask=value)


def make(photo, *, params: Params = Params(), work_size: int = 1024, level: int | None = None,
         dots: int | None = None, difficulty: str | None = None, template=None,
         title: str | None = None, page: str | None = None, orientation: str | None = None,
         start=None, end=None, seed: int = 0, subject="auto", jumps: str = "draw",
         keep_filtered: bool = False):
    """A whole connect-the-dots puzzle from a photo: what ``dotpuzzle make`` does.

    Every option is checked (:func:`check_make_options`) before the photo is read; then
    :func:`trace`, :func:`photo_subject` and :func:`make_puzzle` do the work.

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
                             subject=subject, jumps=jumps)
    start, end = _floats(start), _floats(end)
    drawing = _with_subject(trace(photo, params, start, end, work_size, keep_filtered),
                            subject)
    puzzle = make_puzzle(drawing, level, dots, difficulty, tpl, title, page, seed,
                         orientation=orientation, subject=drawing.subject, jumps=jumps)
    if puzzle.subject.get("fallback") and not drawing.subject.fallback:
        # fell back for the dots: the mask used is all
        drawing = replace(drawing, subject=_whole_photo(*drawing.edges.shape,
                                                        puzzle.subject["reason"]))
    return drawing, puzzle


def _floats(xy):
    return None if xy is None else tuple(float(v) for v in xy)


def _with_subject(drawing: Drawing, subject) -> Drawing:
    """The drawing with its photo's subject found (timed as ``subject``)."""
    t = Timings()
    with t("subject"):
        found = photo_subject(drawing.photo, subject)
    drawing.timings.update(t)
    return replace(drawing, subject=found)


def _pts(a, nd):
    return [[round(float(x), nd), round(float(y), nd)] for x, y in a]


def _timings_json(timings):
    tm = {k: round(v, 4) for k, v in timings.items()}
    tm["total"] = round(sum(timings.values()), 4)
    return tm


def edges_json(photo: Photo, edges: Edges, timings) -> dict:
    """The contract's ``--json`` object of ``dotpuzzle edges``."""
    n = edges.n_levels
    stats = {"detected_edges": len(edges.segments), "odd_vertices": 0, "graph_edges": 0,
             "duplicate_edges": 0, "auxiliary_edges": 0, "path_length": 0.0,
             "retraced_length": 0.0,
             "per_level": {str(i): int((edges.levels == i).sum()) for i in range(1, n + 1)}}
    return {"version": 1,
            "source": {"path": photo.path, "width": photo.width, "height": photo.height},
            "levels": n, "level": n, "timings": _timings_json(timings), "stats": stats,
            "segments": [{"level": int(lv), "points": _pts(photo.to_source(s), 2)}
                         for s, lv in zip(edges.segments, edges.levels)]}


def result_json(drawing: Drawing, line: Line | None = None, puzzle=None, timings=None) -> dict:
    """The contract's ``--json`` object for a drawing (``draw``) or a puzzle (``make``)."""
    from .puzzle.layout import check_puzzle
    ph = drawing.photo
    tm = _timings_json(drawing.timings if timings is None else timings)
    level = puzzle.level if puzzle is not None else (line.level if line is not None else None)
    out = {"version": 1, "source": {"path": ph.path, "width": ph.width, "height": ph.height},
           "levels": drawing.levels, "level": level, "timings": tm,
           "stats": drawing.stats(line if puzzle is None else None)}
    if puzzle is None:
        out["segments"] = [{"level": int(lv), "points": _pts(ph.to_source(s), 2)}
                           for s, lv in zip(drawing.edges.segments, drawing.edges.levels)]
        if line is not None:
            pts = ph.to_source(line.points)
            out["path"] = _pts(pts, 2)
            out["start"], out["end"] = _pts(pts[:1], 2)[0], _pts(pts[-1:], 2)[0]
        return out
    out["stats"].update(puzzle.stats)
    out["stats"].update({k: (round(v, 4) if isinstance(v, float) else v)
                         for k, v in check_puzzle(puzzle).items()})
    lay = puzzle.layout
    out["title"] = puzzle.title
    out["page"] = {"size_mm": [round(v, 3) for v in lay.size_mm],
                   "margin_mm": round(min(lay.margins_mm), 3),
                   "margins_mm": [round(v, 3) for v in lay.margins_mm],
                   "template": puzzle.template.name,
                   "picture_mm": list(puzzle.picture_mm)}
    out["subject"] = puzzle.subject or subject_json(None, ph)
    out["dot_radius_mm"] = puzzle.dot_radius_mm
    out["label_font_pt"] = puzzle.label_font_pt
    out["path"] = _pts(puzzle.path_mm, 3)
    out["start"], out["end"] = _pts(puzzle.path_mm[:1], 3)[0], _pts(puzzle.path_mm[-1:], 3)[0]
    out["dots"] = [{"n": n, "x": round(float(x), 3), "y": round(float(y), 3),
                    "label": [round(float(v), 3) for v in box]}
                   for n, ((x, y), box) in enumerate(zip(puzzle.dots, puzzle.labels), start=1)]
    for d, lifted in zip(out["dots"], puzzle.lifted):
        if lifted:
            d["jump"] = True
    # given details: thin lines printed on the worksheet, no dots of their own (page mm)
    out["details"] = [_pts(d, 3) for d in puzzle.details_mm]
    return out


def save_json(obj: dict, path):
    """Write a :func:`result_json` object (atomically)."""
    import json
    from .output import write_text
    write_text(path, json.dumps(obj, ensure_ascii=False, separators=(",", ":")) + "\n")
