"""The subject's contours, as many as K dots can draw: its outline, then its inner lines.

Not in the paper, whose line is of the whole photo. A puzzle's K dots draw a polygon of K
vertices; a line 10-40 times longer than K dots can follow comes out as chords across the
picture. So the puzzle's drawing is chosen to fit the dots (a budget of turns, not of pixels):

1. the outline: the boundary of the subject mask, each point moved onto the nearest FDoG line
   within ``snap_px`` (the mask's edge is a blur of superpixels; the photo's own contour lies on
   the line FDoG found), then smoothed a little;
2. the inner contours: pieces of the classified segments S that lie inside the mask, away from
   its outline, ranked by significance (length over level, the measure puzzles already use);
3. the budget: a contour costs the vertices of its Douglas-Peucker polygon at ``tolerance_px``
   (what the dots need to draw it that closely); the outline first, then inner contours in
   rank order while the total stays within K; the whole photo, which has no outline to keep
   them together, takes a group of contours grown from a significant one instead
   (:mod:`.group`), so that the jumps between them stay short;
4. given details, as printed dot-to-dot books have them: a few small closed contours left
   over (an eye, a nostril, a wheel's hub), too small for dots of their own, clear of the
   chosen ones; the page prints them as thin lines (:func:`given_details`).

The result is an :class:`~dotpuzzle.image.edges.Edges` of those contours, for the walk stage,
and the details.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage as ndi
from scipy.spatial import cKDTree
from skimage.measure import find_contours

from ..image.edges import Edges
from ..polyline import length, simplify
from .group import grow_group


def mask_outline(mask, edge_points=None, snap_px=3.0, min_share=0.08):
    """Closed (x, y) polylines round the mask, snapped onto the photo's contours.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
    edge_points : ndarray, shape (m, 2), optional
        Points of the FDoG lines (x, y); none: the mask's own boundary.
    snap_px : float
        How far a boundary point may move onto a line.
    min_share : float
        Boundaries shorter than this share of the longest are left out (specks, small holes).

    Returns
    -------
    list of ndarray, shape (k, 2), each closed (its last point repeats its first)
    """
    mask = np.asarray(mask, bool)
    # marching squares on the mask's box grown by a pixel of the padding (no contour passes
    # outside it): the same rings, in the same order, as on the whole padded mask
    padded = np.pad(mask, 1)
    (y0, y1), (x0, x1) = _box(padded, 1)
    padded = padded[y0:y1, x0:x1].astype(np.uint8)
    rings = [c[:, ::-1] + [x0 - 1.0, y0 - 1.0] for c in find_contours(padded, 0.5)
             if len(c) >= 8]
    if not rings:
        return []
    sizes = np.array([length(r) for r in rings])
    keep = [r for r, s in zip(rings, sizes) if s >= min_share * sizes.max() and s >= 24]
    tree = cKDTree(edge_points) if edge_points is not None and len(edge_points) else None
    h, w = mask.shape
    # a mask cut by the frame has its boundary half a pixel outside (the padding), and the
    # smoothing can carry it further: kept on the photo (the contract's picture_mm holds it)
    return [np.clip(_snap_ring(r, tree, snap_px), 0, [w - 1, h - 1]) for r in keep]


def _snap_ring(ring, tree, snap_px):
    ring = _resample_closed(ring, 1.0)
    if tree is not None:
        d, i = tree.query(ring, distance_upper_bound=snap_px)
        near = np.isfinite(d)
        ring = ring.copy()
        ring[near] = tree.data[i[near]]
    # snapping pulls neighbours onto one pixel of the line: smooth along the ring (wrapping)
    ring = ndi.gaussian_filter1d(ring, 1.5, axis=0, mode="wrap")
    ring = simplify(np.vstack([ring, ring[:1]]), 0.4)
    return ring if np.array_equal(ring[0], ring[-1]) else np.vstack([ring, ring[:1]])


def _resample_closed(ring, step):
    closed = np.vstack([ring, ring[:1]]) if not np.array_equal(ring[0], ring[-1]) else ring
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    at = np.arange(0.0, s[-1], step)
    return np.column_stack([np.interp(at, s, closed[:, 0]), np.interp(at, s, closed[:, 1])])


def inner_pieces(edges: Edges, mask, level, margin_px=5.0, min_px=12.0):
    """The runs of the segments up to ``level`` that lie inside the mask, ``margin_px`` or more
    from its boundary; with each run's level. Runs shorter than ``min_px`` are left out."""
    inside = _inside(np.asarray(mask, bool), margin_px)
    h, w = inside.shape
    pieces, levels = [], []
    chosen = [i for i, lv in enumerate(edges.levels) if lv <= level]
    if not chosen:
        return pieces, np.array(levels, int)
    # every point's pixel looked up at once; the segments' runs found one by one
    segs = [edges.segments[i] for i in chosen]
    pts = np.concatenate(segs)
    x = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    y = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    ins_all = inside[y, x]
    sizes = np.array([len(seg) for seg in segs])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    count = np.concatenate([[0], np.cumsum(ins_all)])
    for i, seg, a0, a1 in zip(chosen, segs, starts, ends):
        if count[a1] == count[a0]:          # no point of it inside
            continue
        ins = ins_all[a0:a1]
        edges_of_runs = np.flatnonzero(np.diff(np.concatenate([[0], ins.view(np.int8), [0]])))
        for a, b in zip(edges_of_runs[::2], edges_of_runs[1::2]):
            run = seg[a:b]
            if len(run) >= 2 and length(run) >= min_px:
                pieces.append(run)
                levels.append(int(edges.levels[i]))
    return pieces, np.array(levels, int)


def _box(mask, grow):
    """The rows and columns (start, stop) of ``mask``'s True pixels grown by ``grow`` pixels,
    within the array; the whole array when it has none."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return (0, mask.shape[0]), (0, mask.shape[1])
    return ((max(rows[0] - grow, 0), min(rows[-1] + 1 + grow, mask.shape[0])),
            (max(cols[0] - grow, 0), min(cols[-1] + 1 + grow, mask.shape[1])))


def _inside(mask, margin_px):
    """The pixels of ``mask`` further than ``margin_px`` from its background, as its Euclidean
    distance transform over the photo has them, computed on the mask's box grown by one pixel
    (that ring is background, and nearer than any background beyond it; on a side the box
    meets the photo's frame, the photo's own edge, as over the whole photo): the mask eroded
    by the disc of the offsets the transform measures within ``margin_px``
    (:func:`_eroded`). Under one pixel, the mask itself (the transform is 0 off it, 1 or
    more on it); under 0, every pixel; a mask without background, the transform's own."""
    if margin_px < 0.0:
        return np.ones_like(mask)
    if margin_px < 1.0:
        return mask.copy()
    if mask.all():
        return ndi.distance_transform_edt(mask) > margin_px
    (y0, y1), (x0, x1) = _box(mask, 1)
    inside = np.zeros_like(mask)
    inside[y0:y1, x0:x1] = _eroded(np.ascontiguousarray(mask[y0:y1, x0:x1]), margin_px)
    return inside


def _eroded(mask, margin_px):
    """The pixels of ``mask`` (with some background) with no background pixel within
    ``margin_px``: ``distance_transform_edt(mask) > margin_px``, 3-5 times faster. The disc
    of offsets (dx, dy) with sqrt(dx^2 + dy^2) <= ``margin_px`` (the transform's distances,
    compared as it is) is cut into rows; a row's erosion is a running minimum along x
    (outside the photo counts as the mask, as the transform has no background there), and the
    rows' are shifted by their dy and intersected."""
    r = int(np.floor(margin_px))
    h = mask.shape[0]
    as_int = mask.view(np.uint8)
    out, rows = mask.copy(), {}
    dx = np.arange(r + 1)
    for dy in range(-r, r + 1):
        within = np.sqrt(dx * dx + dy * dy) <= margin_px
        if not within.any() or abs(dy) >= h:    # a row shifted off the mask's box meets none
            continue
        half = int(dx[within].max())
        if half not in rows:
            rows[half] = ndi.minimum_filter1d(as_int, 2 * half + 1, axis=1, mode="constant",
                                              cval=1).view(bool)
        row = rows[half]
        if dy > 0:
            out[:h - dy] &= row[dy:]
        elif dy < 0:
            out[-dy:] &= row[:h + dy]
        else:
            out &= row
    return out


def drawn_contours(edges: Edges, mask, snap_px=3.0, margin_px=5.0, min_px=12.0) -> Edges:
    """The contours of ``dotpuzzle draw --subject``: the subject's outline (level 1,
    :func:`mask_outline`) and every piece of the segments inside it (:func:`inner_pieces`,
    their own levels). No dot budget: a drawing has no dots, and its level picks the
    contours as the paper's line does. The whole photo: ``edges`` itself."""
    mask = np.asarray(mask, bool)
    if mask.all():
        return edges
    outline = mask_outline(mask, _points(edges), snap_px)
    pieces, levels = inner_pieces(edges, mask, edges.n_levels, margin_px, min_px)
    return _with_outline(edges, outline, pieces, levels)


def _with_outline(edges: Edges, outline, inner, levels) -> Edges:
    """The contours ``outline`` (closed rings, level 1) then ``inner`` (their ``levels``,
    closed where they end where they start), on ``edges``' maps and shape."""
    segs = tuple(outline) + tuple(inner)
    lv = np.concatenate([np.ones(len(outline), int), levels]).astype(edges.levels.dtype)
    closed = np.array([True] * len(outline)
                      + [bool(np.array_equal(p[0], p[-1])) for p in inner], bool)
    return Edges(segments=segs, levels=lv, closed=closed, maps=edges.maps, shape=edges.shape)


def turn_cost(poly, tolerance_px) -> int:
    """Dots a contour needs to be drawn within ``tolerance_px``: its Douglas-Peucker vertices
    (a closed contour's first and last are one dot)."""
    n = len(simplify(np.asarray(poly, float), tolerance_px))
    closed = len(poly) > 2 and np.array_equal(poly[0], poly[-1])
    return max(2, n - 1 if closed else n)


# The jumps between the contours chosen stay within this share of the line (a solver draws
# them as shape): a contour is reached by one jump and left by another, estimated as the
# distances from its two ends to the contours already chosen (twice its gap if closed).
# The estimate falls short of the walk's own connections: at 8% the hard puzzles of the 16
# study photos and the samples had 8 of 19 over 10% auxiliary, at 5% 4 of 19 (two of them
# whole-photo fallbacks), easy and medium the same (docs/benchmarks.md section 12)
JUMP_SHARE = 0.05


@dataclass(frozen=True)
class ContourParts:
    """What :func:`subject_contours` chooses from: the subject's outline (:func:`mask_outline`)
    and the inner pieces with their levels (:func:`inner_pieces`), with the settings they were
    found with (``key``: the pieces' level, ``snap_px``, ``margin_px``, ``min_px``)."""
    outline: tuple
    pieces: tuple
    levels: np.ndarray
    key: tuple


def contour_parts(edges: Edges, mask, tolerance_px, level=None, snap_px=3.0, margin_px=5.0,
                  min_px=None) -> ContourParts:
    """The outline and inner pieces :func:`subject_contours` of the same arguments chooses
    from, found once for the calls that differ only in what they choose (a lower level's,
    thinned from the top level's: ``top``); the parameters are :func:`subject_contours`'s."""
    mask = np.asarray(mask, bool)
    whole = mask.all()
    key = _parts_key(edges, whole, tolerance_px, level, snap_px, margin_px, min_px)
    inner_level, _, margin, least = key
    outline = () if whole else tuple(mask_outline(mask, _points(edges), snap_px))
    pieces, levels = inner_pieces(edges, mask, inner_level, margin, least)
    return ContourParts(outline, tuple(pieces), levels, key)


def _parts_key(edges, whole, tolerance_px, level, snap_px, margin_px, min_px):
    """The settings the parts depend on: a subject's inner pieces are of the top level (then
    thinned to ``level``), the whole photo's of ``level``, which has no margin to keep."""
    level = edges.n_levels if level is None else int(level)
    min_px = 3.0 * tolerance_px if min_px is None else float(min_px)
    return (level if whole else edges.n_levels, float(snap_px),
            0.0 if whole else float(margin_px), min_px)


def subject_contours(edges: Edges, mask, dots, tolerance_px, level=None, snap_px=3.0,
                     margin_px=5.0, min_px=None, details=0, jump_share=None, least_px=0.0,
                     top=None, parts=None):
    """The contours a puzzle of ``dots`` dots draws: the subject's outline and inner lines.

    Parameters
    ----------
    edges : Edges
        The photo's classified segments (working pixels).
    mask : ndarray of bool, shape (H, W)
        The subject (working pixels); all True for the whole photo, which has no outline.
    dots : int
        K, the dot budget.
    tolerance_px : float
        How closely the dots should follow a contour (the page's tolerance in working pixels).
    level : int, optional
        The detail level D of the ``edges.n_levels`` = n (default n): how much of the
        subject's inner detail is drawn (:func:`_at_level`). At n, every inner contour the
        dots can draw; below it, of those, the ones of levels up to D, the most significant
        first, while their dots stay within D/n of the top level's. The whole photo, which
        has no outline: its contours of levels up to D, as many as the dots can draw.
    snap_px, margin_px : float
        See :func:`mask_outline` and :func:`inner_pieces`.
    min_px : float, optional
        Shortest inner contour; default three tolerances (a shorter one draws as a dot or two).
    details : int
        At most this many given details (:func:`given_details`); none for the whole photo.
    jump_share : float, optional
        The jumps between the contours (estimated) stay within this share of the line;
        default :data:`JUMP_SHARE`; inf when the solver lifts the pencil for them.
    least_px : float
        The whole photo's line the dots need (working pixels): its group of contours
        (:func:`~dotpuzzle.subject.group.grow_group`) relaxes its jumps' share only as far
        as reaches it. Unused with a subject, or with ``jump_share`` inf.
    top : Edges, optional
        A subject's contours at the top level as drawn (walked, those its jumps left out
        gone): a lower ``level``'s inner contours are thinned from its, not chosen again, so
        that a level's are among the next one's.
    parts : ContourParts, optional
        The outline and pieces of these arguments (:func:`contour_parts`), when already
        found; a ValueError if found with other settings.

    Returns
    -------
    chosen : Edges
        The chosen contours, outline first (level 1), inner ones with their own levels.
    details : tuple of ndarray, shape (k, 2)
        The given details (working pixels).
    """
    mask = np.asarray(mask, bool)
    level = edges.n_levels if level is None else int(level)
    min_px = 3.0 * tolerance_px if min_px is None else float(min_px)
    whole = mask.all()
    # a subject's inner contours are chosen at the top level, then thinned to the level
    key = _parts_key(edges, whole, tolerance_px, level, snap_px, margin_px, min_px)
    if parts is None:
        parts = contour_parts(edges, mask, tolerance_px, level, snap_px, margin_px, min_px)
    elif parts.key != key:
        raise ValueError(f"contour parts found with {parts.key}, not {key}")
    outline, pieces, levels = list(parts.outline), list(parts.pieces), parts.levels
    share = JUMP_SHARE if jump_share is None else jump_share
    if top is not None and not whole:       # thinned from the top level's: no budget
        outline, chosen, chosen_levels = _drawn(top, outline)
    else:
        budget = int(dots) - sum(turn_cost(r, tolerance_px) for r in outline)
        if whole and np.isfinite(share):
            chosen, chosen_levels = _grown(pieces, levels, budget, tolerance_px, share,
                                           least_px)
        else:
            chosen, chosen_levels = _by_rank(pieces, levels, budget, tolerance_px, outline,
                                             share)
    if not whole:
        chosen, chosen_levels = _at_level(chosen, chosen_levels, tolerance_px, level,
                                          edges.n_levels)
        up_to = levels <= level                   # given details: of the level's contours
        pieces, levels = [p for p, u in zip(pieces, up_to) if u], levels[up_to]
    out = _with_outline(edges, outline, chosen, chosen_levels)
    given = () if whole or not details else \
        given_details(pieces, levels, out.segments, tolerance_px, details)
    return out, given


def _drawn(top: Edges, outline):
    """The rings of ``outline`` that ``top`` draws, and its other contours (inner) with their
    levels, in its order (the most significant first)."""
    def among(s, rings):
        return any(len(s) == len(r) and np.array_equal(s, r) for r in rings)
    rings = [r for r in outline if among(r, top.segments)]
    inner = [i for i, s in enumerate(top.segments) if not among(s, rings)]
    return rings, [top.segments[i] for i in inner], np.asarray(top.levels, int)[inner]


def _at_level(chosen, levels, tolerance_px, level, n):
    """The inner contours of detail level ``level`` of ``n``, from those of the top level
    (``chosen``, most significant first; as drawn, with ``top`` of :func:`subject_contours`): of them, those of levels up to ``level``, in order,
    each whose dots (:func:`turn_cost`) still fit within ``level / n`` of all of theirs (one
    that does not is passed over, as :func:`_by_rank` passes over one the budget cannot
    take); always the first. Level 1 draws the outline and the most significant inner
    contours, level n all of them.

    Why a share of the top level's, not the contours of levels up to D chosen anew: the
    subject's inner contours are held back by their jumps (:data:`JUMP_SHARE`), not by the
    dots, and the few that fit are mostly of level 1 (length over level ranks them): chosen
    anew from levels up to 1, 2 and 3 (at work size 1024), chelsea's drew 132, 144 and 144 px
    of inner line at hard and expert, the astronaut's 441 px and the boxed motorcycle's 724 px
    at each. A
    jump share scaled to the level did not order them either (an early long jump leaves no
    room for the rest: chelsea's level 2 drew 245 px, its level 3 144 px).
    """
    if level >= n or not len(chosen):
        return chosen, levels
    up_to = [i for i in range(len(chosen)) if levels[i] <= level]
    if not up_to:
        return [], np.zeros(0, int)
    costs = [turn_cost(p, tolerance_px) for p in chosen]
    budget, keep = level / n * sum(costs), []
    for i in up_to:
        if not keep or sum(costs[j] for j in keep) + costs[i] <= budget:
            keep.append(i)
    return [chosen[i] for i in keep], np.asarray(levels, int)[keep]


def given_details(pieces, levels, drawn, tolerance_px, most=3, max_dots=8):
    """Small closed contours that name a subject without dots of their own (an eye, a
    nostril), printed as thin lines on the worksheet, as printed dot-to-dot books do.

    A detail is an inner contour not drawn by the dots that closes on itself (its ends
    within a quarter of its length), would need at most ``max_dots`` dots, is at least four
    tolerances long (a shorter one prints as a speck) and lies at least three tolerances from
    every ``drawn`` contour (so that no dot or chord touches it and it is not mistaken for
    the line). The ``most`` of them that rank highest, by length over level, as the inner
    contours are ranked.

    Parameters
    ----------
    pieces : sequence of ndarray, shape (k, 2)
        The inner contours (:func:`inner_pieces`).
    levels : ndarray of int
        Their levels.
    drawn : sequence of ndarray
        The contours the dots draw.
    tolerance_px : float
    most, max_dots : int

    Returns
    -------
    tuple of ndarray, shape (k, 2)
    """
    if not len(pieces) or most <= 0:
        return ()
    tree = cKDTree(np.vstack(drawn)) if len(drawn) else None
    found = []
    for i in np.argsort(-np.array([length(p) for p in pieces]) / np.maximum(levels, 1),
                        kind="stable"):
        p = np.asarray(pieces[i], float)
        n = length(p)
        if n < 4 * tolerance_px:
            continue
        if np.hypot(*(p[-1] - p[0])) > 0.25 * n or turn_cost(p, tolerance_px) > max_dots:
            continue
        near = [tree] if tree is not None else []
        near += [cKDTree(f) for f in found]
        if any(t.query(p)[0].min() < 3 * tolerance_px for t in near):
            continue
        found.append(p)
        if len(found) == most:
            break
    return tuple(found)




def _by_rank(pieces, levels, budget, tolerance_px, drawn=(), jump_share=JUMP_SHARE):
    """Inner contours in rank order (length over level) while their cost fits ``budget``.

    With an outline (``drawn``), a contour further from those already chosen than half its
    own length is left out (the jump to it would draw more connection than shape), and so is
    one whose jumps would take the line's over ``jump_share``. Without one (the whole photo
    with ``jumps="lift"``, whose jumps are not drawn), rank alone: the whole photo whose
    jumps are drawn grows a group instead (:func:`_grown`).
    """
    if not pieces or budget <= 0:
        return [], np.zeros(0, int)
    score = np.array([length(p) for p in pieces]) / np.maximum(levels, 1)
    chosen, chosen_levels = [], []
    near = [np.asarray(d, float) for d in drawn]
    grouped = bool(near)         # the whole photo has no outline to keep contours near
    line, jumps = sum(length(d) for d in near), 0.0
    tree = None                  # of the chosen contours' points, built again when they grow
    for i in np.argsort(-score, kind="stable"):
        cost = turn_cost(pieces[i], tolerance_px)
        if cost > budget:
            continue
        n = length(pieces[i])
        if grouped:
            if tree is None:
                tree = cKDTree(np.vstack(near))
            gap, there = _gap(tree, pieces[i])
            if gap > 0.5 * n or jumps + there > jump_share * (line + n):
                continue
            jumps += there
            tree = None
        chosen.append(pieces[i])
        chosen_levels.append(levels[i])
        near.append(np.asarray(pieces[i], float))
        budget -= cost
        line += n
        if budget < 2:
            break
    return chosen, np.array(chosen_levels, int)


def _grown(pieces, levels, budget, tolerance_px, share, least_px):
    """The whole photo's contours, in the order they joined a group grown from one of the
    most significant (:func:`~dotpuzzle.subject.group.grow_group`), its jumps within
    ``share`` of the line where the line still reaches ``least_px``; ranked as
    :func:`_by_rank` ranks them."""
    if not pieces or budget <= 0:
        return [], np.zeros(0, int)
    score = np.array([length(p) for p in pieces]) / np.maximum(levels, 1)
    costs = np.array([turn_cost(p, tolerance_px) for p in pieces], int)
    order, _ = grow_group(pieces, score, costs, budget, share, least_px)
    return [pieces[i] for i in order], np.asarray(levels, int)[order]


def jump_lengths(segments, keep):
    """The jumps each contour of ``segments`` costs the line, estimated as in :func:`_by_rank`
    (its ends' distances to the other contours, twice the shortest for a closed one); 0 for
    the index ``keep`` (the outline, which is never dropped for its jumps)."""
    segs = [np.asarray(p, float) for p in segments]
    out = np.zeros(len(segs))
    for i in range(len(segs)):
        others = [p for j, p in enumerate(segs) if j != i]
        if i != keep and others:
            out[i] = _gap(cKDTree(np.vstack(others)), segs[i])[1]
    return out


def _gap(tree, piece):
    """The shortest distance from ``piece`` to the drawn contours (``tree``, a cKDTree of
    their points), and the jumps to and from it: its two ends' distances, or twice the
    shortest for a closed piece."""
    piece = np.asarray(piece, float)
    d = tree.query(piece)[0]
    closed = len(piece) > 2 and np.array_equal(piece[0], piece[-1])
    return float(d.min()), float(2 * d.min() if closed else d[0] + d[-1])


def _points(edges: Edges):
    return np.vstack(edges.segments) if len(edges.segments) else np.zeros((0, 2))
