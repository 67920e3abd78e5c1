"""Stage 6, puzzle: the continuous line into numbered dots on a page (paper 7.2, and beyond).

A subject's box (:func:`printed_box`), or the whole photo's line with the photo's frame kept
on the page, is scaled to fill the page's picture area, dots are placed along the line
(:mod:`.dots`), their numbers placed around them (:mod:`.labels`); a dot whose number finds no
free place is dropped and the numbers placed again, and where that leaves fewer dots than the
difficulty's least, dots are put back where the line has room for them and their numbers
(:mod:`.room`). Everything is in page millimetres from the top-left.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from reportlab.pdfbase.pdfmetrics import stringWidth
from scipy.spatial import cKDTree

from ..drawing.curves import flatten
from .chords import (chord_deviation, drop_offenders, optimal_dots, refill_dots, spread_dots,
                     trim_dots)
from .dots import place_dots
from .room import add_dots, clear_numbers, renumbered
from ..errors import UsageError
from ..drawing.fonts import BOLD, REGULAR, register_fonts
from .labels import dot_radii, merged_pairs, misattached, place_labels
from ..drawing.line import Line
from ..polyline import arclength, resample
from .template import DIFFICULTY_DOTS, MAX_DOTS, PAGES_MM, Template, dot_count  # noqa: F401
from ..timing import Timings

PT_MM = 25.4 / 72.0
DIGIT_HEIGHT = 0.73      # height of Vera's digits, in ems
DROP_SHARE = 0.3         # at most this share of the dots go to keep numbers off the line
ANEW_ROUNDS = 3          # else so many rounds of fewer dots placed anew, then they go
MIN_LABEL_PT = 7.0       # the smallest number a template may print (docs/templates.md)
MIN_DOT_RADIUS_MM = 0.45  # the smallest dot drawn where a line is short for its dots (adult's)
#: The line a dot needs, in least gaps: the best chords leave the arc between dots uneven
DOT_ROOM = 1.2


@dataclass(frozen=True)
class Layout:
    """Where things go on a page (mm from the top-left)."""

    size_mm: tuple
    margins_mm: tuple          # left, top, right, bottom
    title_baseline: float
    instructions_baseline: float
    name_date_baseline: float | None
    picture: tuple             # x0, y0, x1, y1: the numbers stay inside it
    footer_baseline: float | None


@dataclass(frozen=True)
class Puzzle:
    """A connect-the-dots puzzle ready to print."""

    title: str
    template: Template
    layout: Layout
    line_mm: np.ndarray        # (m, 4, 2) Bezier segments of the line on the page
    path_mm: np.ndarray        # (k, 2) the line, densely sampled
    dots: np.ndarray           # (K, 2)
    labels: np.ndarray         # (K, 4) boxes [x0, y0, x1, y1]
    colors: tuple              # per dot, "#rrggbb"
    dot_radius_mm: float
    label_font_pt: float
    level: int
    stats: dict = field(default_factory=dict)
    jumps: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # per dot
    picture_mm: tuple = ()     # x0, y0, x1, y1: where the photo's frame lies on the page
    subject: dict = field(default_factory=dict)   # how the drawing's subject was chosen
    details_mm: tuple = ()     # given details, (k, 2) polylines printed as thin lines

    @property
    def n_dots(self) -> int:
        return len(self.dots)

    @property
    def lifted(self) -> np.ndarray:
        """Per dot, whether the solver reaches it with the pencil lifted."""
        j = np.asarray(self.jumps, bool)
        return j if len(j) == len(self.dots) else np.zeros(len(self.dots), bool)


def page_layout(template: Template, page: str | None = None, gutter_left: float = 0.0,
                gutter_right: float = 0.0, landscape: bool = False) -> Layout:
    """The page's regions; ``gutter_*`` widen the margins for binding (books)."""
    w, h = PAGES_MM[page or template.page]
    if landscape:
        w, h = h, w
    m = template.margin_mm
    left, right = m + gutter_left, m + gutter_right
    y = m
    title_h = template.title_font_pt * PT_MM
    if template.title_band:
        y += 2.0
    title_baseline = y + 0.8 * title_h
    y += title_h + (4.0 if template.title_band else 2.0)
    text_h = template.text_font_pt * PT_MM
    instr_baseline = y + 0.8 * text_h
    y += 1.3 * text_h
    nd = None
    if template.name_date:
        y += 1.2 * text_h
        nd = y + 0.8 * text_h
        y += 1.3 * text_h
    y += 3.0
    bottom = h - m
    footer = None
    if template.page_numbers:
        footer = bottom - 0.2 * text_h
        bottom -= 1.6 * text_h
    return Layout(size_mm=(w, h), margins_mm=(left, m, right, m), title_baseline=title_baseline,
                  instructions_baseline=instr_baseline, name_date_baseline=nd,
                  picture=(left, y, w - right, bottom - 1.0), footer_baseline=footer)


def _choose_layout(line, to_source, template, page, gutters, orientation, frame,
                   source_size=None):
    orientation = orientation or template.orientation
    if orientation not in ("auto", "portrait", "landscape"):
        raise UsageError("choose auto, portrait or landscape", param="orientation",
                         value=orientation)
    if orientation != "auto":
        return page_layout(template, page, *gutters, landscape=orientation == "landscape")
    inset = DIGIT_HEIGHT * template.label_font_pt * PT_MM + template.dot_radius_mm + 1.0
    best = None
    for landscape in (False, True):
        lay = page_layout(template, page, *gutters, landscape=landscape)
        _, scale = fit_line(line, to_source, lay.picture, inset, frame, source_size,
                            lay.size_mm)
        if best is None or scale > best[0] * 1.05:    # portrait unless clearly better
            best = (scale, lay)
    return best[1]


def fewest_dots(difficulty=None, dots=None, template: Template | None = None) -> int:
    """The fewest dots a puzzle may take where its numbers find no room: the low end of the
    difficulty's range; exactly ``dots`` when that was asked for."""
    if dots is not None:
        return dot_count(difficulty, dots, template)
    diff = difficulty or (template.difficulty if template else "medium")
    dot_count(diff, None, template)                     # the same errors
    return DIFFICULTY_DOTS[diff][0]


def picture_scale(template: Template, size, page: str | None = None,
                  orientation: str | None = None) -> float:
    """Millimetres per pixel at which a picture of ``size`` (w, h) px fills the page's picture
    area, less the room for numbers (the larger of the two orientations for ``auto``)."""
    inset = _Geometry.of(template).inset
    orientation = orientation or template.orientation
    turns = (False, True) if orientation == "auto" else (orientation == "landscape",)
    best = 0.0
    for landscape in turns:
        x0, y0, x1, y1 = page_layout(template, page, landscape=landscape).picture
        best = max(best, min((x1 - x0 - 2 * inset) / max(size[0], 1),
                             (y1 - y0 - 2 * inset) / max(size[1], 1)))
    return best


def dot_spacing(template: Template) -> float:
    """The spacing (mm) the template asks between consecutive dots: a line shorter than K
    times it cannot carry K dots (:func:`layout_puzzle` then places fewer)."""
    return _Geometry.of(template).min_gap


def fit_line(line: Line, to_source, picture, inset, frame=None, photo_size=None,
             page_size=None):
    """The map working px -> page mm that makes the line fill ``picture`` less ``inset``.

    ``frame`` (x0, y0, x1, y1 in photo pixels), when given, is fitted instead of the line's own
    extent, so that puzzles of one photo at several levels share one scale and place; a
    subject's :func:`printed_box` is fitted so, centred, and the photo's frame may then reach
    past the page. With ``photo_size`` (w, h px) and ``page_size`` (w, h mm), the photo's whole
    frame stays on the page too, as the whole photo's puzzles have it: the line is enlarged
    only as far as that allows, and moved off centre first where that is enough.

    Returns
    -------
    to_page : callable
        (..., 2) working pixels -> (..., 2) page millimetres.
    scale : float
        Millimetres per photo pixel.
    """
    if frame is None:
        pts = to_source(line.points)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo, hi = np.asarray(frame[:2], float), np.asarray(frame[2:], float)
    x0, y0, x1, y1 = picture
    a0 = np.array([x0 + inset, y0 + inset])
    a1 = np.array([x1 - inset, y1 - inset])
    span = np.maximum(hi - lo, 1e-9)
    s = float(np.min((a1 - a0) / span))
    if photo_size is not None and page_size is not None:
        size, paper = np.asarray(photo_size, float), np.asarray(page_size, float)
        # photo pixel 0 at o: o + s lo >= a0, o + s hi <= a1, o >= 0, o + s w <= paper
        s = float(min(s, np.min((paper - a0) / np.maximum(size - lo, 1e-9)),
                      np.min(a1 / np.maximum(hi, 1e-9)), np.min(paper / size)))
        centred = a0 + ((a1 - a0) - s * span) / 2 - s * lo
        o = np.clip(centred, np.maximum(a0 - s * lo, 0.0), np.minimum(a1 - s * hi, paper - s * size))
        off = o + s * lo
    else:
        off = a0 + ((a1 - a0) - s * span) / 2

    def to_page(xy):
        xy = np.asarray(xy, float)
        return ((to_source(xy.reshape(-1, 2)) - lo) * s + off).reshape(xy.shape)
    return to_page, s


#: A subject's box is printed with this share of its longer side around it (each side): the
#: outline is snapped up to ``outline_snap`` px off the mask and its curves smoothed, so the
#: line reaches a little past the mask's box; with this margin it stays inside on the
#: samples and the study's small subjects (docs/benchmarks.md section 15), and the page's
#: scale is then the subject's alone, the same at every difficulty
SUBJECT_MARGIN = 0.03


def printed_box(subject_box, line: Line, to_source, details=(), margin=SUBJECT_MARGIN):
    """The part of the photo a subject's page prints, (x0, y0, x1, y1) photo pixels: the
    subject's box with ``margin`` of its longer side around it, grown to hold the line and
    the given details (working pixels) wherever they reach past it, so that all of them lie
    in the drawing area once the box fills it."""
    lo, hi = np.asarray(subject_box[:2], float), np.asarray(subject_box[2:], float)
    pad = margin * float(np.max(hi - lo))
    pts = to_source(np.vstack([line.points, *[np.asarray(d, float).reshape(-1, 2)
                                              for d in details]]))
    lo = np.minimum(lo - pad, pts.min(axis=0))
    hi = np.maximum(hi + pad, pts.max(axis=0))
    return (*lo.tolist(), *hi.tolist())


def _fitted(line, to_source, frame, subject_box, source_size, details):
    """The box :func:`fit_line` fits and the photo size whose frame it keeps on the page:
    a subject's :func:`printed_box` (with ``frame`` if given) and none, else ``frame`` and
    ``source_size`` (the whole photo's rule)."""
    if subject_box is None:
        return frame, source_size
    box = subject_box if frame is None else (*np.minimum(subject_box[:2], frame[:2]),
                                             *np.maximum(subject_box[2:], frame[2:]))
    return printed_box(box, line, to_source, details), None


def layout_puzzle(line: Line, to_source, template: Template, k: int, title: str = "",
                  page: str | None = None, seed: int = 0, gutters=(0.0, 0.0),
                  timings: Timings | None = None, frame=None,
                  orientation: str | None = None, placement: str = "shape",
                  jumps: str = "draw", source_size=None, details=(),
                  fewest: int | None = None, subject_box=None) -> Puzzle:
    """Dots and numbers for ``line`` on a page.

    Parameters
    ----------
    line : Line
        The continuous line (working pixels).
    to_source : callable
        Working pixels -> photo pixels (``Drawing.to_source``).
    template : Template
    k : int
        Number of dots: exactly this many with ``placement="shape"``, at most with ``"arc"``.
    title : str
    page : {'a4', 'letter'}, optional
        Overrides the template's page.
    seed : int
        Seeds the label annealing.
    gutters : (left, right)
        Extra inner margin for a bound book's page.
    frame : (x0, y0, x1, y1), optional
        The photo-pixel box to fit, the photo's whole frame on the page (default: the line).
    orientation : {'auto', 'portrait', 'landscape'}, optional
        Default the template's; ``auto`` turns the page to whichever shows the picture larger.
    placement : {'shape', 'arc'}
        ``shape``: the K dots whose chords follow the line best (:mod:`.chords`), numbers
        shrunk to fit rather than dots dropped; ``arc``: dots along the arc, corners first,
        a dot dropped where its number finds no room (:mod:`.dots`).
    jumps : {'draw', 'lift'}
        ``lift``: the dot an auxiliary connection reaches is marked, and the solver lifts the
        pencil before it (``shape`` only).
    source_size : (w, h), optional
        The photo's size in its own pixels, for ``picture_mm`` (where its frame lies on the
        page); default the line's extent.
    details : sequence of ndarray, shape (k, 2)
        Given details (working pixels): printed as thin lines, kept clear of the numbers.
    fewest : int, optional
        With ``shape``: where the numbers do not fit even at the smallest type, fewer dots,
        down to this many (default ``k``: exactly k).
    subject_box : (x0, y0, x1, y1), optional
        The subject's box (photo px): its :func:`printed_box` fills the drawing area, centred,
        and ``picture_mm`` may reach past the page.
    """
    t = timings if timings is not None else Timings()
    register_fonts()
    frame, kept = _fitted(line, to_source, frame, subject_box, source_size, details)
    lay = _choose_layout(line, to_source, template, page, gutters, orientation, frame, kept)
    g = _Geometry.of(template)
    to_page, scale = fit_line(line, to_source, lay.picture, g.inset, frame, kept, lay.size_mm)
    line_mm = to_page(line.beziers)
    frame_mm = _picture_mm(to_page, to_source, source_size, line)
    # the curves through a contour at the photo's edge can bulge a little past it
    path = np.clip(flatten(line_mm, 0.25), frame_mm[:2], frame_mm[2:])
    details_mm = tuple(to_page(np.asarray(d, float)) for d in details)
    if placement == "shape":
        g = _room_for(g, template, arclength(path)[-1], k)
        with t("dots"):
            g, first = _sized(path, k, line, to_page, g, template, jumps == "lift")
        path, q, idx, jump, boxes, placed, fpt, unclear = _shape_puzzle(
            path, k, k if fewest is None else min(int(fewest), k), line, to_page, g, lay,
            template, seed, jumps == "lift", details_mm, t, first)
    else:
        with t("dots"):
            feats = to_page(np.array([[fx, fy] for _, fx, fy in line.features]).reshape(-1, 2))
            q, idx = place_dots(path, k, g.min_gap, g.clear, features=feats, step=0.25,
                                end_gap=g.marker + g.radius + 0.3)
        with t("labels"):
            idx, boxes, placed = _labels_dropping(q, idx, lay, g, seed)
        jump, fpt = np.zeros(len(idx), bool), template.label_font_pt
        unclear = int((~placed).sum())
    stats = _stats(k, q, idx, jump, placed, scale, unclear)
    colors = tuple(_color(n, len(idx), template) for n in range(1, len(idx) + 1))
    return Puzzle(title=title, template=template, layout=lay, line_mm=line_mm, path_mm=path,
                  dots=q[idx], labels=boxes, colors=colors, dot_radius_mm=g.radius,
                  label_font_pt=fpt, level=line.level, stats=stats, jumps=jump,
                  picture_mm=frame_mm, details_mm=details_mm)


@dataclass(frozen=True)
class _Geometry:
    """A template's sizes that dots and numbers keep to (mm)."""

    radius: float
    label_pt: float
    label_h: float
    inset: float         # the picture's margin inside its area: room for a number
    min_gap: float       # between consecutive dots
    clear: float         # from a dot to a chord it is not on
    marker: float        # radius of the start and end markers

    @classmethod
    def of(cls, template: Template, radius: float | None = None,
           spacing_pt: float | None = None):
        """The template's sizes; dots of ``radius`` instead of its own, and consecutive dots
        kept apart for numbers of ``spacing_pt`` instead of its size, if given."""
        r = template.dot_radius_mm if radius is None else radius
        fpt = template.label_font_pt
        label_h = DIGIT_HEIGHT * fpt * PT_MM
        spaced_h = label_h if spacing_pt is None else DIGIT_HEIGHT * spacing_pt * PT_MM
        return cls(r, fpt, label_h, label_h + r + 1.0,
                   max(2 * r + DOT_GAP_MM, 0.6 * spaced_h), r + 0.3, 1.9 * r)


#: Between two dots' discs at the least: the contract's 0.5 mm and 2 um more, since the JSON
#: gives positions to the micrometre and two dots exactly that far apart could read closer
DOT_GAP_MM = 0.502


def _room_for(g: _Geometry, template: Template, length_mm: float, k: int) -> _Geometry:
    """``g`` with dots small enough that a line of ``length_mm`` carries ``k`` of them
    (:data:`DOT_ROOM` least gaps each), as printed puzzles of many dots have them: never
    larger than the template's, never under :data:`MIN_DOT_RADIUS_MM`."""
    fit = (length_mm / (DOT_ROOM * max(int(k), 1)) - DOT_GAP_MM) / 2
    r = round(max(MIN_DOT_RADIUS_MM, min(g.radius, fit)), 2)
    if r >= g.radius:
        return g
    # as many dots as that want the smallest type too: the numbers' spacing rule follows it
    return _Geometry.of(template, radius=r, spacing_pt=MIN_LABEL_PT)


def _sized(path, k, line: Line, to_page, g: _Geometry, template: Template, lift: bool):
    """``g`` with dots smaller (15% a step, down to :data:`MIN_DOT_RADIUS_MM`) while the line
    carries fewer than ``k`` of them at its size: :func:`_room_for` guesses from the length
    alone, and a line that turns tightly or passes a place twice carries fewer.

    Returns
    -------
    g : _Geometry
        The size that carries the most dots, the larger of two that carry as many.
    shaped : tuple
        Its :func:`_shape_dots`.
    """
    best = None
    while True:
        try:
            shaped = _shape_dots(path, k, line, to_page, g, lift)
            if best is None or len(shaped[2]) > len(best[1][2]):
                best = (g, shaped)
        except UsageError:
            if g.radius <= MIN_DOT_RADIUS_MM and best is None:
                raise
        if best is not None and len(best[1][2]) >= k or g.radius <= MIN_DOT_RADIUS_MM:
            return best
        r = max(MIN_DOT_RADIUS_MM, round(0.85 * g.radius, 2))
        g = _Geometry.of(template, radius=r, spacing_pt=MIN_LABEL_PT)


def _least_gap(g: _Geometry) -> float:
    """The least distance between two dots' centres, 2 r + :data:`DOT_GAP_MM`."""
    return 2 * g.radius + DOT_GAP_MM


def _picture_mm(to_page, to_source, source_size, line):
    """Where the photo's frame lies on the page, (x0, y0, x1, y1) mm: the page points of photo
    pixels (0, 0) and (w, h). The map is a uniform scale and shift, read off two points."""
    a, b = np.zeros(2), np.full(2, 100.0)
    pa, pb = to_page(a[None])[0], to_page(b[None])[0]
    sa, sb = to_source(a[None])[0], to_source(b[None])[0]
    per_px = (pb - pa) / (sb - sa)
    if source_size is None:
        source_size = to_source(line.points).max(axis=0)
    x0, y0 = pa - sa * per_px
    x1, y1 = np.array([x0, y0]) + np.asarray(source_size, float) * per_px
    return tuple(round(float(v), 3) + 0.0 for v in (x0, y0, x1, y1))     # no -0.0


def _shape_dots(path, k, line: Line, to_page, g: _Geometry, lift: bool):
    """Exactly ``k`` dots by :func:`.chords.optimal_dots`, as far as the line has room.

    Each jump (an auxiliary connection between contours) becomes one straight chord between
    two dots on the contours it joins: it is a connection, not shape, so no dot goes on it.
    Where the line passes a place twice, dots of the two passes that cannot be parted go
    (:func:`.chords.drop_offenders`); so many more are asked of the programme again
    (:data:`MORE_ROUNDS` times at most), and the rest go where the chords stray furthest.

    Returns the puzzle's line (jumps straight), that line resampled with the dots among its
    points, the dots' indices into it, which dots a jump reaches (marked when ``lift``), and
    which of the resampled line's points lie inside a jump (no dot may go there).
    """
    path, spans = _straight_jumps(path, line, to_page, g.min_gap, 2 * g.marker + g.radius + 0.5)
    forced = sorted({i for span in spans for i in span})
    want = ask = max(int(k), len(forced) + 2)
    dense = resample(path, 0.25)            # the same line for every round
    best = None
    for _ in range(MORE_ROUNDS + 1):
        took, gap, at = _optimal_at(path, ask, spans, forced, g)
        q, idx, tags, bare = _parted(path, dense, at, spans, gap, g, want)
        if len(idx) > want:                  # more asked than went: the least needed go
            idx, tags = trim_dots(q, idx, want, g.clear, tags)
        if best is not None and len(idx) <= len(best[1]):
            break                            # asking more crowded the two runs more
        best = (q, idx, tags, bare)
        if len(idx) >= want or took < ask:   # all there, or the line carries no more
            break
        ask += want - len(idx)
    q, idx, tags, bare = best
    jump = (tags > 0) if lift else np.zeros(len(idx), bool)
    return path, q, idx, jump, bare


#: Rounds of more dots asked of the programme where dots of two passes had to go
MORE_ROUNDS = 2


def _optimal_at(path, k, spans, forced, g: _Geometry):
    """:func:`.chords.optimal_dots` for ``k`` dots, the preferred gap first; where the line
    is too short, closer dots (never nearer than the contract's), then fewer. Returns the k
    and the gap it took and the dots' arc positions."""
    gap = g.min_gap
    while True:
        try:
            return k, gap, optimal_dots(path, k, gap, forced=forced, bare=spans)[1]
        except ValueError:
            if gap > _least_gap(g):
                # a short line: dots closer together, never nearer than the contract's
                gap = max(_least_gap(g), 0.8 * gap)
            elif k > len(forced) + 2:
                # still too short for k dots that do not touch: as many as it can carry
                k = max(len(forced) + 2, min(int(0.9 * k), int(arclength(path)[-1] / gap)))
            elif forced:
                raise UsageError(f"the drawing has {len(spans)} jumps between its contours, "
                                 f"and their {len(forced)} ends do not fit on its line as "
                                 f"dots {gap:.2f} mm apart: choose a lower level or a "
                                 f"subject", param="dots") from None
            else:
                raise


def _parted(path, dense, at, spans, gap, g: _Geometry, want):
    """The dots at arc positions ``at`` on ``path`` (``dense``: its resampling and arc
    positions) put among the line's points, spread apart, the dots that cannot be parted
    dropped, and dots added up to ``want`` where there is room. Returns the line with the
    dots among its points, the dots' indices into it, their jump tags and which of the line's
    points lie inside a jump."""
    q, s = dense
    marks = np.unique(np.concatenate([s, at]))
    q = np.column_stack([np.interp(marks, s, q[:, 0]), np.interp(marks, s, q[:, 1])])
    idx = np.searchsorted(marks, at)
    s_path = arclength(path)
    where = {round(float(a), 6): i for i, a in enumerate(at)}
    tags = np.zeros(len(at), np.int64)
    tags[[where[round(float(s_path[a]), 6)] for a, _ in spans]] = -1
    tags[[where[round(float(s_path[b]), 6)] for _, b in spans]] = 1
    spread = max(_least_gap(g), min(gap, g.min_gap))
    idx, tags = spread_dots(q, idx, spread, g.clear, tags)
    idx, tags = drop_offenders(q, idx, _least_gap(g), tags)
    idx, tags = refill_dots(q, idx, want, spread, g.clear, tags)
    bare = np.zeros(len(q), bool)
    for a, b in spans:
        bare |= (marks > s_path[a]) & (marks < s_path[b])
    return q, idx, tags, bare


def _straight_jumps(path, line: Line, to_page, shortest, loop_gap):
    """``path`` with each jump replaced by the straight segment between its two ends, and the
    (leave, reach) index pair of each jump in the new path. A jump shorter than ``shortest``
    stays part of the line (it is drawn, as a step between two contours that nearly meet)."""
    cuts, i0 = [], 0
    for j in line.jumps:
        leave, reach = to_page(np.asarray([j[0], j[-1]], float))
        # the line passes through both ends; a closed contour passes its start twice, so the
        # jump leaves from the last pass before it reaches the next contour
        b = i0 + _first_near(path[i0:], reach)
        a = i0 + _last_near(path[i0:b + 1], leave)
        if b > a and np.hypot(*(path[b] - path[a])) >= shortest:
            cuts.append((a, b))
            i0 = b
    # a line does not begin or end with a jump: it begins and ends on a contour
    if cuts and cuts[0][0] <= 1:
        path, cuts = path[cuts[0][1]:], [(a - cuts[0][1], b - cuts[0][1]) for a, b in cuts[1:]]
    if cuts and cuts[-1][1] >= len(path) - 2:
        path, cuts = path[:cuts[-1][0] + 1], cuts[:-1]
    # a closed contour stops short of where it began, so its last dot does not cover its
    # first: before the jump that leaves it, and at the end of the line
    s = arclength(path)
    runs = [0] + [b for _, b in cuts]
    cuts = [(_short_of(s, path, r, a, loop_gap), b) for r, (a, b) in zip(runs, cuts)]
    end = _short_of(s, path, runs[-1], len(path) - 1, loop_gap)
    if cuts:
        # a line that comes back to where it began over its jumps (a closed contour left for
        # others and taken up again) stops short of its first dot too, not on it
        end = _short_of(s, path, 0, end, loop_gap)
    path = path[:end + 1]
    pieces, spans, last, n = [], [], 0, 0
    for a, b in cuts:
        pieces.append(path[last:a + 1])
        n += a + 1 - last
        spans.append((n - 1, n))                    # the chord from point n - 1 to point n
        last = b
    pieces.append(path[last:])
    return np.vstack(pieces), spans


def _first_near(path, xy, eps=0.3):
    d = np.hypot(*(path - xy).T)
    near = np.flatnonzero(d < eps)
    return int(near[0]) if len(near) else int(np.argmin(d))


def _last_near(path, xy, eps=0.3):
    d = np.hypot(*(path - xy).T)
    near = np.flatnonzero(d < eps)
    return int(near[-1]) if len(near) else int(np.argmin(d))


def _short_of(s, path, r, a, gap):
    """Where a contour run r..a ends: at a, or, when it ends where it began (a closed
    contour), ``gap`` before a along the line."""
    if a - r < 3 or np.hypot(*(path[a] - path[r])) >= gap:
        return a
    back = np.flatnonzero(s[r:a + 1] <= s[a] - gap)
    return r + int(back[-1]) if len(back) > 1 else a


def _label_sizes(n, fpt):
    """(n, 2) width and height (mm) of the numbers 1..n at ``fpt``, the first and last bold."""
    return _sizes_of(int(n), float(fpt)).copy()


@functools.lru_cache(maxsize=64)
def _sizes_of(n, fpt):
    """:func:`_label_sizes`, cached: the placement asks again for nearly the same dots, and
    reportlab's widths of the same numbers at the same size do not change (callers copy the
    cached array, so it is never written)."""
    h = DIGIT_HEIGHT * fpt * PT_MM
    return np.array([[stringWidth(str(i), BOLD if i in (1, n) else REGULAR, fpt) * PT_MM, h]
                     for i in range(1, n + 1)])


def _stats(k, q, idx, jump, placed, scale, unclear):
    dev = chord_deviation(q, idx, jump)
    return {"dots": int(len(idx)), "dots_asked": int(k),
            "labels_unplaced": int((~placed).sum()), "labels_unclear": int(unclear),
            "fidelity_p95_mm": round(float(np.percentile(dev, 95)), 3),
            "fidelity_max_mm": round(float(dev.max()), 3),
            "scale_mm_per_px": round(float(scale), 5)}


def _shape_puzzle(path, k, fewest, line, to_page, g, lay, template, seed, lift, details_mm, t,
                  first=None):
    """Dots (:func:`_shape_dots`) and their numbers (:func:`_fit_labels`); where the numbers
    do not fit even at the smallest type, fewer dots (as many fewer as numbers failed, down to
    ``fewest``) and the numbers placed again, starting at that smallest size. Where that
    leaves at least ``fewest`` (and always at ``fewest``, or under it on a line too short for
    it) the dots whose numbers find no room go, and where that leaves fewer than ``fewest``,
    dots are put back where the line has room (:func:`_refilled`); if that takes many others
    with it, fewer dots are also placed anew (:data:`ANEW_ROUNDS` times at most at
    ``fewest`` or under), and the puzzle with clear numbers and the most dots is kept.
    ``first``: the first round's dots, if already shaped."""
    fpt = template.label_font_pt
    before = math.inf                # dots of the previous round: a round must take fewer
    anew = 0                         # rounds at or under the floor
    best = None                      # ((clear, dots), puzzle) of those at the floor
    while True:
        try:
            with t("dots"):
                shaped = first if first is not None else \
                    _shape_dots(path, k, line, to_page, g, lift)
            first = None
        except UsageError:
            if best is None:
                raise
            return best[1]          # fewer dots than the jumps' ends: the floor's drops
        q, idx = shaped[1], shaped[2]
        with t("labels"):
            # numbers keep off the given details as off the line
            printed = np.vstack([q] + [resample(d, 0.25)[0] for d in details_mm])
            boxes, placed, fpt, bad, on_line = _fit_labels(q, idx, lay, g, template, seed,
                                                           printed, fpt, shaped[3])
        unplaced = int((~placed).sum())
        if unplaced == 0 and bad <= 0.02 * len(idx):
            return _better(best, (*shaped[:4], boxes, placed, fpt, bad))
        floor = len(idx) <= fewest
        anew += floor
        last = len(idx) >= before or anew > ANEW_ROUNDS
        if last or floor or len(idx) - 2 * unplaced >= fewest:
            # the dots whose numbers found no room go (a number is never printed over
            # another); kept at once, clear and faithful, unless that took many others along
            # or left fewer than the range's least. A drop keeps the dots that fit; the next
            # round's fewer dots placed anew are better placed but fewer, so the best of both
            dropped = _dropping_unplaced(q, idx, shaped[3], boxes, placed, on_line, lay, g,
                                         seed, printed, fpt)
            if len(dropped[0]) < fewest:
                dropped = _refilled(q, dropped, shaped[4], fewest, lay, g, printed, fpt)
            kept = len(dropped[0])
            # over the floor, only a clear drop is worth keeping: fewer dots placed anew
            # will be clearer
            if last or floor or dropped[4] <= 0.02 * kept:
                best = _better(best, (shaped[0], q, *dropped[:4], fpt, dropped[4]), keyed=True)
                if last or all(best[0][:2]) and kept >= len(idx) - 2 * unplaced and \
                        (floor or kept >= fewest):
                    return best[1]
        before = len(idx)
        # at the floor or under it (a line too short for it), fewer dots placed anew: a dot
        # dropped can take others with it (drop_dots) and leave chords across the shape
        k = max(10, len(idx) - bad) if floor else \
            max(fewest, min(int(0.9 * len(idx)), len(idx) - bad))


#: A puzzle whose chords stray further from the line (p95) has lost its shape: dots dropped
#: where their numbers found no room left chords across it (the issue's 2 mm at hard)
FAITHFUL_MM = 2.0


def _better(best, puzzle, keyed=False):
    """Of ``best`` (a ``(key, puzzle)`` pair or None) and ``puzzle`` (a :func:`_shape_puzzle`
    tuple), the one with clear numbers, then chords within :data:`FAITHFUL_MM` of the line,
    then more dots: the pair if ``keyed``, else the puzzle."""
    _, q, idx, jump, _, placed, _, bad = puzzle
    faithful = np.percentile(chord_deviation(q, idx, jump), 95) <= FAITHFUL_MM
    # a number without room is printed over another: never clear (the contract's overlaps)
    clear = bad <= 0.02 * len(idx) and bool(np.all(placed))
    pair = ((clear, bool(faithful), len(idx)), puzzle)
    if best is not None and best[0] >= pair[0]:
        pair = best
    return pair if keyed else pair[1]


def _dropping_unplaced(q, idx, jump, boxes, placed, on_line, lay, g: _Geometry, seed,
                       printed, fpt, rounds=6):
    """The dots whose numbers found no room dropped (:func:`drop_dots`, the order kept
    unambiguous) and the numbers placed again at ``fpt``, until every number has room.
    Returns the dots, their marks, the numbers' boxes, which are placed, how many are unplaced
    or on the line, and which are on the line."""
    bad = int((~placed).sum()) + int((on_line & placed).sum())
    for _ in range(rounds):
        out = np.flatnonzero(~placed & _droppable(jump))
        if len(out) == 0:
            break
        kept = drop_dots(q, idx, out, g.clear)
        jump = jump[np.isin(idx, kept)]
        idx = kept
        boxes, placed, on_line = _numbers(q, idx, _label_sizes(len(idx), fpt), lay, g,
                                          printed, seed)
        bad = int((~placed).sum()) + int((on_line & placed).sum())
    return idx, jump, boxes, placed, bad, on_line


def _refilled(q, dropped, bare, want, lay, g: _Geometry, printed, fpt):
    """:func:`_dropping_unplaced`'s puzzle, fewer than ``want`` dots, with dots added up to
    ``want`` where the line has room for them and their numbers (:func:`.room.add_dots`; none
    inside a jump, ``bare``), the numbers placed kept: the dots a crowded stretch lost go
    where the line runs alone. First the numbers on the line are placed again off it where
    they can be (:func:`.room.clear_numbers`), and if more than 2% still lie on it, their
    dots go too (:func:`_off_line`), to be put back with the others: the puzzle's numbers
    are then clear."""
    idx, jump, boxes, placed, bad, on_line = dropped
    if not placed.all():
        return dropped
    n = len(idx)
    boxes, placed, on_line = clear_numbers(
        q[idx], boxes, placed, on_line, _label_sizes(n, fpt), g.radius,
        _radii(n, g), lay.picture, printed)
    if on_line.sum() > 0.02 * n:
        idx, jump, boxes, placed, on_line = _off_line(q, idx, jump, boxes, placed, on_line, lay,
                                                      g, printed, fpt)
    # the sizes of n numbers, asked again and again as dots are added
    sizes_of = functools.lru_cache(maxsize=8)(lambda n: _label_sizes(n, fpt))
    idx, boxes, placed, jump, on_line = add_dots(
        q, idx, boxes, placed, want, sizes_of, g.radius,
        lambda n: _radii(n, g), lay.picture, printed,
        _least_gap(g), g.marker + g.radius + DOT_GAP_MM, g.clear, bare, jump, on_line)
    bad = int((~placed).sum()) + int((on_line & placed).sum())
    return idx, jump, boxes, placed, bad, on_line


def _off_line(q, idx, jump, boxes, placed, on_line, lay, g: _Geometry, printed, fpt):
    """The dots whose numbers lie on the line dropped (:func:`drop_dots`; not the ends nor a
    marked jump's two), the other numbers kept where they are, those that changed width
    placed again (:func:`.room.renumbered`)."""
    kept = drop_dots(q, idx, np.flatnonzero(on_line & _droppable(jump)), g.clear)
    keep = np.isin(idx, kept)
    n = len(kept)
    boxes, placed, on_line = renumbered(
        q[kept], boxes[keep], placed[keep], on_line[keep], _label_sizes(len(idx), fpt)[keep],
        _label_sizes(n, fpt), g.radius, _radii(n, g),
        lay.picture, printed)
    return kept, jump[keep], boxes, placed, on_line


def _numbers(q, idx, sizes, lay, g: _Geometry, printed, seed, unread=False):
    """:func:`.labels.place_labels` for the dots ``q[idx]``: their numbers' boxes, which
    were placed, which lie on the ``printed`` lines (and with ``unread``, which are unplaced
    only for want of a place that reads as their own); the two ends keep clear of their
    markers."""
    return place_labels(q[idx], sizes, g.radius, lay.picture, printed, 0.25,
                        _ends(len(idx), g), seed, unread=unread)


def _ends(n, g: _Geometry) -> dict:
    """The radii of the two ends' markers, by dot: what their numbers keep clear of."""
    return {0: g.marker, n - 1: g.marker}


def _radii(n, g: _Geometry):
    """The radii of ``n`` dots: ``g.radius``, the two ends their markers' (:func:`dot_radii`)."""
    return dot_radii(n, g.radius, _ends(n, g))


def _droppable(jump):
    """Which dots may be dropped: not the two ends, nor a marked jump's two (the dot it
    reaches and the one before it), so the pencil is still lifted over the jump and only
    there."""
    inner = np.zeros(len(jump), bool)
    inner[1:-1] = True
    return inner & ~jump & ~np.append(jump[1:], False)


# Numbers whose boxes would cover more than this share of the picture area never all found
# room in the study puzzles (they did at 0.025-0.04); such sizes are not tried, only the
# smallest is
CROWDED = 0.08

#: At most this share of the numbers may find no place that reads as their own at a size,
#: their dots dropped (:func:`_shape_puzzle`) rather than every number printed smaller. Off
#: (0): ``shape`` keeps exactly K dots where it can. At 0.02, one dot crowded by four others
#: no longer took a hard puzzle's 150 numbers from 12 pt to 7 (docs/benchmarks.md section 16)
UNREAD_SHARE = 0.0


def _fit_labels(q, idx, lay, g: _Geometry, template: Template, seed, printed=None,
                start_pt=None, fixed=None):
    """Numbers for every dot: at ``start_pt`` (default the template's size), else smaller,
    down to :data:`MIN_LABEL_PT`, until all are placed and at most 2% lie on the hidden line
    (or on the ``printed`` points, default the line ``q``); or until the only ones unplaced
    are a few (:data:`UNREAD_SHARE`) that find no place reading as their own, whose dots can
    go (not the ends, nor the ``fixed`` ones: marked jumps, and so the dots before them).
    Returns the boxes, which were placed, the size, how many numbers are unplaced or on
    the line, and which are on the line."""
    fpt = template.label_font_pt if start_pt is None else start_pt
    printed = q if printed is None else printed
    x0, y0, x1, y1 = lay.picture
    room = CROWDED * (x1 - x0) * (y1 - y0)
    keep = np.zeros(len(idx), bool) if fixed is None else np.array(fixed, bool)
    keep |= np.append(keep[1:], False)      # a marked jump's dot and the one before it stay
    keep[[0, -1]] = True
    best = None
    while True:
        sizes = _label_sizes(len(idx), fpt)
        if fpt > MIN_LABEL_PT and (sizes[:, 0] * sizes[:, 1]).sum() > room:
            fpt = max(MIN_LABEL_PT, round(fpt * 0.85, 2))
            continue
        boxes, placed, on_line, unread = _numbers(q, idx, sizes, lay, g, printed, seed, True)
        bad = int((~placed).sum()) + int((on_line & placed).sum())
        if best is None or bad < best[0]:
            best = (bad, boxes, placed, fpt, on_line)
        clear = on_line.sum() <= 0.02 * len(idx)
        if (~placed).sum() == 0 and clear or fpt <= MIN_LABEL_PT:
            break
        if clear and np.array_equal(~placed, unread) and not (unread & keep).any() \
                and 0 < unread.sum() <= UNREAD_SHARE * len(idx):
            return boxes, placed, fpt, bad, on_line
        fpt = max(MIN_LABEL_PT, round(fpt * 0.85, 2))
    return best[1], best[2], best[3], best[0], best[4]


def _labels_dropping(q, idx, lay, g: _Geometry, seed):
    """Numbers at the template's size; a number with no room, or only room on the hidden line,
    loses its dot (up to ``DROP_SHARE`` of the dots for the latter), and the numbers are
    placed again."""
    floor = max(10, int(math.ceil((1 - DROP_SHARE) * len(idx))))
    for _round in range(6):
        boxes, placed, on_line = _numbers(q, idx, _label_sizes(len(idx), g.label_pt), lay, g,
                                          q, seed)
        inner = np.zeros(len(idx), bool)
        inner[1:-1] = True
        bad = np.flatnonzero(~placed & inner)
        room = len(idx) - floor - len(bad)
        if room > 0:
            bad = np.union1d(bad, np.flatnonzero(on_line & placed & inner)[:room])
        if len(bad) == 0 or len(idx) - len(bad) < 10:
            break
        idx = drop_dots(q, idx, bad, g.clear)
    return idx, boxes, placed


def ambiguous_pairs(xy, clear):
    """(segment i, dot j) pairs where dot j touches the segment from dot i to dot i + 1.

    Only the segments that a dot comes near (a k-d tree's query round each segment, the
    distances to it vectorised, a hair's margin) are measured as :func:`_touching` measures
    them: the same pairs, without a pass over every dot per segment.
    """
    xy = np.asarray(xy, float)
    if len(xy) < 3:
        return []
    a, b = xy[:-1], xy[1:]
    mid, half = 0.5 * (a + b), 0.5 * np.hypot(*(b - a).T)
    near = cKDTree(xy).query_ball_point(mid, half + clear + 1e-6)
    seg = np.repeat(np.arange(len(a)), [len(n) for n in near])
    dot = np.concatenate([np.asarray(n, np.int64) for n in near])
    keep = (dot != seg) & (dot != seg + 1)
    seg, dot = seg[keep], dot[keep]
    ab = (b - a)[seg]
    tt = np.clip(np.einsum("ij,ij->i", xy[dot] - a[seg], ab)
                 / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
    dist = np.hypot(*(a[seg] + tt[:, None] * ab - xy[dot]).T)
    out = []
    for i in np.unique(seg[dist < clear + 1e-9]):
        out += _touching(xy, int(i), clear)
    return out


def _touching(xy, i, clear):
    """(i, j) for each dot j that touches the segment from dot i to dot i + 1."""
    a, b = xy[i], xy[i + 1]
    ab = b - a
    L2 = max(float(ab @ ab), 1e-12)
    tt = np.clip(((xy - a) @ ab) / L2, 0, 1)
    dist = np.hypot(*(a + tt[:, None] * ab - xy).T)
    dist[[i, i + 1]] = np.inf
    return [(i, int(j)) for j in np.flatnonzero(dist < clear)]


def drop_dots(q, idx, bad, clear, rounds=20):
    """``idx`` without the dots ``bad``; a dot the new, longer segments then touch goes too,
    so the order stays unambiguous (the first and last dots always stay)."""
    idx = np.delete(idx, bad)
    for _ in range(rounds):
        hits = ambiguous_pairs(q[idx], clear)
        last = len(idx) - 1
        # drop the dot that touches the segment; the first and last stay, so for them one of
        # the segment's own ends goes instead
        drop = sorted({j if 0 < j < last else (i + 1 if i + 1 < last else i)
                       for i, j in hits} - {0, last})
        if not drop:
            break
        idx = np.delete(idx, drop)
    return idx


def _color(n, k, template: Template):
    if k < 100:
        return template.hundreds_colors[0]
    cols = template.hundreds_colors
    return cols[min(n // 100, len(cols) - 1)]


def check_puzzle(p: Puzzle) -> dict:
    """The contract's invariants, counted: overlaps, spacing, ambiguity, margins, on-line,
    numbers misattached (nearer another dot than their own) and pairs merged (side by side,
    reading as one number)."""
    xy, boxes, r = p.dots, p.labels, p.dot_radius_mm
    k = len(xy)
    lab_lab = 0
    for a in range(k):
        b = boxes[a + 1:]
        lab_lab += int(np.sum((boxes[a, 0] < b[:, 2]) & (b[:, 0] < boxes[a, 2])
                              & (boxes[a, 1] < b[:, 3]) & (b[:, 1] < boxes[a, 3])))
    cx = np.clip(xy[None, :, 0], boxes[:, None, 0], boxes[:, None, 2])
    cy = np.clip(xy[None, :, 1], boxes[:, None, 1], boxes[:, None, 3])
    lab_dot = int(np.sum((cx - xy[None, :, 0]) ** 2 + (cy - xy[None, :, 1]) ** 2 < (r + 0.2) ** 2))
    d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    amb = len(ambiguous_pairs(xy, r))
    (w, h), (ml, mt, mr, mb) = p.layout.size_mm, p.layout.margins_mm
    outside = int(np.sum((boxes[:, 0] < ml) | (boxes[:, 1] < mt) | (boxes[:, 2] > w - mr)
                         | (boxes[:, 3] > h - mb)))
    dense, _ = resample(p.path_mm, 0.1)
    tree = cKDTree(dense)
    on_line = 0
    for b in boxes:
        c = [(b[0] + b[2]) / 2, (b[1] + b[3]) / 2]
        near = tree.query_ball_point(c, math.hypot(b[2] - b[0], b[3] - b[1]) / 2 + 0.01)
        pts = dense[near]
        if len(pts) and np.any((pts[:, 0] >= b[0]) & (pts[:, 0] <= b[2])
                               & (pts[:, 1] >= b[1]) & (pts[:, 1] <= b[3])):
            on_line += 1
    return {"label_label_overlaps": lab_lab, "label_dot_overlaps": lab_dot,
            "min_dot_gap_mm": float(d.min()) if k > 1 else math.inf, "ambiguous": amb,
            "labels_outside": outside, "labels_clear_of_line": 1 - on_line / max(k, 1),
            # every number reads as its own: nearer its dot than any other, and never run
            # together with another side by side
            "labels_misattached": int(misattached(boxes, xy).sum()),
            "labels_merged": len(merged_pairs(boxes))}


def puzzle_to_dict(p: Puzzle) -> dict:
    """A JSON-ready dict from which :func:`puzzle_from_dict` rebuilds the same puzzle."""
    import dataclasses
    tpl = dataclasses.asdict(p.template)
    tpl["hundreds_colors"] = list(tpl["hundreds_colors"])
    return {"title": p.title, "template": tpl, "layout": dataclasses.asdict(p.layout),
            "line_mm": np.round(p.line_mm, 4).tolist(), "path_mm": np.round(p.path_mm, 4).tolist(),
            "dots": np.round(p.dots, 4).tolist(), "labels": np.round(p.labels, 4).tolist(),
            "colors": list(p.colors), "dot_radius_mm": p.dot_radius_mm,
            "label_font_pt": p.label_font_pt, "level": p.level, "stats": p.stats,
            "jumps": [bool(v) for v in p.jumps], "picture_mm": list(p.picture_mm),
            "subject": p.subject}


def puzzle_from_dict(d: dict) -> Puzzle:
    tpl = dict(d["template"])
    tpl["hundreds_colors"] = tuple(tpl["hundreds_colors"])
    lay = dict(d["layout"])
    for key in ("size_mm", "margins_mm", "picture"):
        lay[key] = tuple(lay[key])
    return Puzzle(title=d["title"], template=Template(**tpl), layout=Layout(**lay),
                  line_mm=np.array(d["line_mm"], float).reshape(-1, 4, 2),
                  path_mm=np.array(d["path_mm"], float).reshape(-1, 2),
                  dots=np.array(d["dots"], float).reshape(-1, 2),
                  labels=np.array(d["labels"], float).reshape(-1, 4), colors=tuple(d["colors"]),
                  dot_radius_mm=d["dot_radius_mm"], label_font_pt=d["label_font_pt"],
                  level=d["level"], stats=d.get("stats", {}),
                  jumps=np.array(d.get("jumps", []), bool),
                  picture_mm=tuple(d.get("picture_mm", ())), subject=d.get("subject", {}))
