"""A puzzle's drawing composed from a traced photo: the subject's outline and inner contours
that its dots can draw, walked into one line (or the whole photo's, as a group grown for the
dots), and the choices between them that keep a difficulty.

:func:`dotpuzzle.api.make_puzzle` lays the puzzle out from what this module composes; the names
with a leading underscore are its helpers, for that call only.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..drawing.traced import Drawing, puzzle_edges
from ..errors import UsageError
from ..image.edges import Edges
from ..params import Params
from ..timing import Timings
from ..walk.graph import graph_from_edges
from ..walk.path import find_path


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
    from .layout import ambiguous_pairs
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
    ``k`` dots (``dot_placement="shape"``), or the paper's line simplified to them. The line
    is at ``level``: the contours chosen are all of it or coarser, so it draws them all."""
    if drawing.params.dot_placement == "shape" and span is None:
        with t("subject"):
            source = subject_drawing(drawing, subject, k, level, tpl, page, orientation,
                                     jumps, line_per_dot)
        return source, source.line(level, seed)
    return drawing, drawing.line(level, seed, max_edges=puzzle_edges(k), span=span)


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


def printed_subject(subject, drawing: Drawing):
    """The box (photo px) of the photo a subject's puzzle prints, to fill the page
    (:func:`~dotpuzzle.puzzle.layout.printed_box`); None for the whole photo (``all``, and
    ``auto``'s fallback, as the contract has it: its group of contours is printed with the
    photo's whole frame on the page, as ``all``'s)."""
    if subject is None or subject.mask.all():
        return None
    # the box's edges, x1 and y1 exclusive, as coordinates of pixel centres (the line's)
    x0, y0, x1, y1 = np.asarray(subject.bbox, float) - 0.5
    (a, b), (c, d) = drawing.to_source(np.array([[x0, y0], [x1, y1]], float))
    return (float(a), float(b), float(c), float(d))


def _whole_photo(h, w, reason=""):
    """The whole photo as the subject: ``all``, or ``auto``'s fallback for ``reason``."""
    from ..subject.find import Subject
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
    """The drawing of a puzzle of ``k`` dots: the subject's outline and inner contours, as
    many as the dots can draw at ``params.detail_tolerance_mm`` on the page at the top level
    and fewer, the most significant, at a lower ``level``
    (:func:`~dotpuzzle.subject.contours.subject_contours`), walked into one line with the
    drawing's custom ends; with the template's given details
    (:func:`~dotpuzzle.subject.contours.given_details`) in ``details``. Jumps the solver
    draws are kept short; with ``jumps="lift"`` an inner contour may lie anywhere. The
    whole photo's contours are a group grown to ``line_per_dot`` dot spacings a dot
    (default :data:`LINE_PER_DOT`; 0: no group, its contours by rank alone)."""
    from .layout import SUBJECT_MARGIN, dot_spacing, picture_scale
    from ..subject.contours import contour_parts, subject_contours

    params, ph = drawing.params, drawing.photo
    if subject is None:
        h, w = drawing.edges.shape
        subject = _whole_photo(h, w)
    x0, y0, x1, y1 = subject.bbox
    w, h = x1 - x0, y1 - y0
    if not subject.mask.all():      # the page prints its box with a margin (printed_box)
        w, h = w + 2 * SUBJECT_MARGIN * max(w, h), h + 2 * SUBJECT_MARGIN * max(w, h)
    mm_per_px = picture_scale(template, (w, h), page, orientation)
    whole = subject.mask.all()

    tolerance = params.detail_tolerance_mm / mm_per_px

    def contours(at, top=None):
        return subject_contours(drawing.edges, subject.mask, k, tolerance, at,
                                snap_px=params.outline_snap, details=template.given_details,
                                jump_share=np.inf if jumps == "lift"
                                or line_per_dot == 0 else None,
                                least_px=(line_per_dot or LINE_PER_DOT) * k
                                * dot_spacing(template) / mm_per_px, top=top, parts=parts)

    # a subject's levels are nested as drawn: the top level's contours are walked (the
    # guard leaves out those whose jumps are long), and a lower level's thinned from those
    # and walked again; thinned before the walk, the guard's cuts made level 2 of the
    # astronaut's medium draw more inner line than level 3 (2418 px of line to 2293, with
    # the u2netp-d3 stand-in's subject). Both choose from one outline and set of pieces.
    lower = not whole and level is not None and level < drawing.edges.n_levels
    parts = contour_parts(drawing.edges, subject.mask, tolerance, None if lower else level,
                          params.outline_snap)
    chosen, details = contours(None if lower else level)
    if not chosen.segments:
        return drawing
    t = Timings()
    # the whole photo's group holds its own jumps as short as its dots allow (subject/
    # group.py): a contour left out cuts the line it was grown to for them, and the group
    # grown again for the dots jumped more (hard: 14-36% auxiliary with this guard, 11-34%
    # without, on the samples, coffee and rocket)
    share = AUX_SHARE if jumps == "draw" and not whole else np.inf
    chosen, graph, path = _walked(chosen, params, drawing.ends or (None, None), t, share)
    if lower:                   # removing a contour can lengthen a jump: guarded again
        chosen, details = contours(level, top=chosen)
        chosen, graph, path = _walked(chosen, params, drawing.ends or (None, None), t, share)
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
    from ..polyline import length
    from ..subject.contours import jump_lengths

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
