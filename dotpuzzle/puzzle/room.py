"""Dots added where the line has room for them and their numbers (not in the paper).

Where the line runs back beside itself, a 7 pt number has no place that reads as its own, and
its dot goes (:func:`.layout.drop_dots`, which can take others with it); a puzzle can then fall
under its difficulty's least dots. The dots it lost are put back where the line has room: in the
longest stretches between two dots (a straight side carries few dots, the shape's turns many),
each where it keeps the dots' rules (as :mod:`.dots` and :mod:`.chords` keep them: never nearer
another dot than 2 r + 0.5 mm, never on or near a chord it is not on) and where its number has
a place that overlaps no other number nor dot, covers no line, lies nearer its own dot than any
other and reads as one with no number beside it (:mod:`.labels`' rules). The numbers already
placed stay where they are; a number whose width changes as the dots are numbered anew (99 to
100, the boxed last), or that a new dot stands on or comes nearer than its own, is placed again
beside its dot, and where it finds no place the dot added is taken back. A number with no free
place may take one that one or two others hold, if they then find free places
(:func:`place_number`).

:func:`add_dots` runs these steps: the stretches in order (:func:`_stretches`), a spot's dot rules
(:func:`_dot_fits`), a number's free place (:func:`free_box`, :func:`place_number`).
:func:`clear_numbers` places the numbers that lie on the line again off it, and
:func:`renumbered` the numbers whose width changed once dots went.
"""
from __future__ import annotations

import functools

import numpy as np

from ..polyline import arclength
from .labels import (MISATTACH_MM, READ_SLACK_MM, box_distance, candidate_boxes, close_boxes,
                     reads_as_one)

#: A stretch's spots tried, nearest its middle first (a spot every so many mm along it)
SPOT_MM = 0.5
SPOTS = 24
#: A number counts as on the line where a sample lies within this of its box (mm): the labels'
#: summed-area table reads the line in cells of 0.25 mm grown by a step of 0.25 mm
COVER_MM = 0.5
#: At most so many placed numbers move for a dot added (its disc on them, or nearer them)
MOVED = 3
#: A number with no free place may take one that so many others hold (each then placed
#: again where it is free), trying so many of its cheapest such places
DISPLACED = 2
DISPLACING = 12
#: A stretch that failed is tried again once a dot is added within this of it (mm)
NEAR_MM = 15.0


@functools.lru_cache(maxsize=64)
def _offsets(w, h, radius, close_radius):
    """The candidate boxes of a number ``w`` x ``h`` mm around a dot at the origin (the
    labels' rings, then their close places about a dot drawn ``close_radius``), and their
    base costs: the same for every dot of one size."""
    origin, size = np.zeros((1, 2)), np.array([[w, h]])
    ring, base = candidate_boxes(origin, size, radius)
    near, extra = close_boxes(origin, size, close_radius)
    return np.concatenate([ring[0], near[0]]), np.concatenate([base, extra])


def _places(j, xy, sizes, radius, radii, boxes, placed, area, line_cover):
    """Dot ``j``'s candidate places (:func:`.labels.candidate_boxes`,
    :func:`.labels.close_boxes`) and their costs; which keep every rule but the other numbers
    (inside ``area``, off every dot, nearer their own than any other, off the line); and per
    place, which of the placed numbers ``others`` it overlaps or reads as one with."""
    p = xy[j]
    offsets, cost = _offsets(*map(float, sizes[j]), float(radius), float(radii[j] - 0.25))
    cand = offsets + np.r_[p, p]
    x0, y0, x1, y1 = area
    ok = (cand[:, 0] >= x0) & (cand[:, 1] >= y0) & (cand[:, 2] <= x1) & (cand[:, 3] <= y1)
    own = box_distance(cand, np.broadcast_to(p, (len(cand), 2)))
    ok &= own >= radii[j]
    # a box lies within ``reach`` of its dot; a dot under it or nearer it than its own, and
    # a number beside it, within twice that
    reach = float(np.abs(offsets).max()) * 1.5
    near = np.hypot(*(xy - p).T) < 2 * reach + float(radii.max())
    near[j] = False
    dots = np.flatnonzero(near)
    if len(dots):
        d = box_distance(cand[:, None, :], xy[dots][None])
        ok &= ~(d < radii[dots][None]).any(axis=1)
        ok &= ~(d < own[:, None] - MISATTACH_MM + READ_SLACK_MM).any(axis=1)
    ok &= line_cover(cand) == 0
    centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    others = np.flatnonzero(placed & (np.hypot(*(centre - p).T) < 2 * reach))
    others = others[others != j]
    o, c = boxes[others][None], cand[:, None, :]
    block = (c[..., 0] < o[..., 2]) & (o[..., 0] < c[..., 2]) \
        & (c[..., 1] < o[..., 3]) & (o[..., 1] < c[..., 3])
    block |= reads_as_one(c, o, READ_SLACK_MM)
    return cand, cost, ok, block, others


def free_box(j, xy, sizes, radius, radii, boxes, placed, area, line_cover):
    """The cheapest place for dot ``j``'s number among its candidates
    (:func:`.labels.candidate_boxes`, :func:`.labels.close_boxes`) that every rule allows with
    the other dots' placed numbers where they are, or None.

    Parameters
    ----------
    j : int
    xy : ndarray, shape (K, 2)
        The dots, ``j`` among them.
    sizes : ndarray, shape (K, 2)
        The numbers' widths and heights (mm).
    radius : float
        The dots' radius; ``radii`` (K,), each dot's keep-clear radius (:func:`.labels.dot_radii`).
    boxes, placed : ndarray, shape (K, 4), (K,)
        The numbers' boxes and which are placed (``j``'s own does not count).
    area : (x0, y0, x1, y1)
    line_cover : callable
        (n, 4) boxes -> (n,) how many samples of the printed lines lie under each
        (:func:`covering`).
    """
    cand, cost, ok, block, _ = _places(j, xy, sizes, radius, radii, boxes, placed, area,
                                       line_cover)
    good = np.flatnonzero(ok & ~block.any(axis=1))
    return cand[good[np.argmin(cost[good])]] if len(good) else None


def place_number(j, xy, sizes, radius, radii, boxes, placed, area, line_cover):
    """Dot ``j``'s number placed (:func:`free_box`), or else at one of its
    :data:`DISPLACING` cheapest places that only other numbers hold, at most
    :data:`DISPLACED` of them, each then placed again where it is free. Returns the boxes,
    which are placed and which moved (``j`` among them), or None."""
    box = free_box(j, xy, sizes, radius, radii, boxes, placed, area, line_cover)
    if box is not None:
        boxes, placed = boxes.copy(), placed.copy()
        boxes[j], placed[j] = box, True
        moved = np.zeros(len(xy), bool)
        moved[j] = True
        return boxes, placed, moved
    cand, cost, ok, block, others = _places(j, xy, sizes, radius, radii, boxes, placed, area,
                                            line_cover)
    n = block.sum(axis=1)
    tries = np.flatnonzero(ok & (n <= DISPLACED))
    for c in tries[np.argsort(cost[tries], kind="stable")][:DISPLACING]:
        held = others[block[c]]
        new_boxes, new_placed = boxes.copy(), placed.copy()
        new_boxes[j], new_placed[j] = cand[c], True
        new_placed[held] = False
        for b in held:
            box = free_box(b, xy, sizes, radius, radii, new_boxes, new_placed, area, line_cover)
            if box is None:
                break
            new_boxes[b], new_placed[b] = box, True
        else:
            moved = np.zeros(len(xy), bool)
            moved[held] = moved[j] = True
            return new_boxes, new_placed, moved
    return None


def covering(printed, area, cell=0.25):
    """A function that counts the samples of the printed lines (m, 2) under boxes (n, 4),
    each grown by :data:`COVER_MM`: a summed-area table on a grid of ``cell`` over ``area``
    (with a margin), made once, as :func:`.labels.line_cover` makes one per call."""
    lo = np.asarray(area[:2], float) - 2 * COVER_MM - 10.0
    hi = np.asarray(area[2:], float) + 2 * COVER_MM + 10.0
    shape = np.ceil((hi - lo) / cell).astype(int) + 2
    pts = printed[np.all((printed >= lo) & (printed < hi), axis=1)]
    grid = np.zeros((shape[1], shape[0]), np.int64)
    gi = ((pts - lo) / cell).astype(int)
    np.add.at(grid, (gi[:, 1], gi[:, 0]), 1)
    sat = np.zeros((shape[1] + 1, shape[0] + 1), np.int64)
    sat[1:, 1:] = grid.cumsum(0).cumsum(1)

    def count(boxes):
        b0 = np.floor((boxes[:, :2] - COVER_MM - lo) / cell).astype(int)
        b1 = np.floor((boxes[:, 2:] + COVER_MM - lo) / cell).astype(int) + 1
        b0 = np.clip(b0, 0, shape - 1)
        b1 = np.clip(b1, 0, shape)
        return sat[b1[:, 1], b1[:, 0]] - sat[b0[:, 1], b1[:, 0]] - sat[b1[:, 1], b0[:, 0]] \
            + sat[b0[:, 1], b0[:, 0]]
    return count


def _dot_fits(p, xy, i, gap, end_gap, clear, boxes, placed, radii):
    """Whether a dot at ``p`` between dots i and i + 1 keeps the dots' rules: ``gap`` from
    every dot (``end_gap`` from the two ends, which carry markers), ``clear`` from every chord
    but the one it splits, its two chords ``clear`` of every other dot. None where it does not,
    else the placed numbers it disturbs (its disc on them, or nearer them than their own dot),
    which must move."""
    d = np.hypot(*(xy - p).T)
    d[[0, -1]] -= end_gap - gap
    if d.min() < gap:
        return None
    a, b = xy[:-1], xy[1:]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
    to_chord = np.hypot(*(a + t[:, None] * ab - p).T)
    to_chord[i] = np.inf
    if to_chord.min() < clear:
        return None
    rest = np.delete(xy, [i, i + 1], axis=0)
    for e in (xy[i], xy[i + 1]):
        ab = e - p
        t = np.clip(((rest - p) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
        if len(rest) and np.hypot(*(p + t[:, None] * ab - rest).T).min() < clear:
            return None
    on = np.flatnonzero(placed)
    to_box = box_distance(boxes[on], np.broadcast_to(p, (len(on), 2)))
    own = box_distance(boxes[on], xy[on])
    return on[(to_box < radii.min()) | (to_box < own - MISATTACH_MM + READ_SLACK_MM)]


def _stretches(s, idx, bare):
    """The gaps between consecutive dots (i: between dots i and i + 1) a dot can split, the
    longest along the line first; none inside a jump (``bare``, per point of the line)."""
    arc = s[idx[1:]] - s[idx[:-1]]
    open_ = np.array([not bare[a + 1:b].any() if b > a + 1 else False
                      for a, b in zip(idx[:-1], idx[1:])], bool)
    order = np.argsort(-arc, kind="stable")
    return order[open_[order]]


def add_dots(q, idx, boxes, placed, want, sizes_of, radius, radii_of, area, printed, gap,
             end_gap, clear, bare=None, jump=None, on_line=None):
    """Dots added to ``idx``, up to ``want``, where they and their numbers have room (see the
    module's docstring); the numbers placed are kept.

    Parameters
    ----------
    q : ndarray, shape (n, 2)
        The line, densely sampled; ``idx`` (K,), the dots' indices into it, increasing.
    boxes, placed : ndarray, shape (K, 4), (K,)
        The numbers' boxes and which are placed.
    want : int
    sizes_of : callable
        n -> (n, 2) the sizes of the numbers 1..n.
    radius : float
        The dots' radius; ``radii_of(n)``, the keep-clear radii of n dots (the ends' markers).
    area : (x0, y0, x1, y1)
    printed : ndarray, shape (m, 2)
        The printed lines' samples, which numbers keep off.
    gap, end_gap, clear : float
        The dots' rules (mm): between dots, from the two ends, from a chord.
    bare : ndarray of bool, shape (n,), optional
        The line's points no dot may take (inside a jump).
    jump : ndarray of bool, shape (K,), optional
        Marked jumps; an added dot is not one.
    on_line : ndarray of bool, shape (K,), optional
        Which numbers lie on the line; an added or placed-again number does not.

    Returns
    -------
    idx, boxes, placed, jump, on_line : the dots, their numbers' boxes, which are placed,
        the marks, which numbers lie on the line.
    """
    idx, boxes, placed = np.array(idx, np.int64), np.array(boxes, float), np.array(placed, bool)
    jump = np.zeros(len(idx), bool) if jump is None else np.array(jump, bool)
    on_line = np.zeros(len(idx), bool) if on_line is None else np.array(on_line, bool)
    bare = np.zeros(len(q), bool) if bare is None else np.asarray(bare, bool)
    s = arclength(q)
    cover = covering(printed, area)
    failed = {}                             # (a, b) point indices of a stretch: where it lies
    while len(idx) < want:
        added = None
        for i in _stretches(s, idx, bare):
            a, b = int(idx[i]), int(idx[i + 1])
            if (a, b) in failed:
                continue
            added = _split(q, s, idx, boxes, placed, i, sizes_of, radius, radii_of, area, cover,
                           gap, end_gap, clear)
            if added is not None:
                break
            failed[(a, b)] = q[(a + b) // 2]
        if added is None:
            break
        idx, boxes, placed, again = added
        jump = np.insert(jump, i + 1, False)
        on_line = np.insert(on_line, i + 1, False) & ~again
        p = q[idx[i + 1]]
        failed = {key: at for key, at in failed.items() if np.hypot(*(at - p)) > NEAR_MM}
    return idx, boxes, placed, jump, on_line


def _split(q, s, idx, boxes, placed, i, sizes_of, radius, radii_of, area, cover, gap, end_gap,
           clear):
    """A dot added between dots i and i + 1 at the first spot (nearest the stretch's middle)
    that keeps the rules, with its number placed and the renumbered ones that changed width
    placed again; (idx, boxes, placed, which were placed anew), or None."""
    a, b = int(idx[i]), int(idx[i + 1])
    ok = (s > s[a] + gap) & (s < s[b] - gap)
    ok[:a + 1] = ok[b:] = False
    spots = np.flatnonzero(ok)
    if len(spots) == 0:
        return None
    mid = 0.5 * (s[a] + s[b])
    spots = spots[np.argsort(np.abs(s[spots] - mid), kind="stable")]
    # a spot every SPOT_MM, nearest the middle first
    picked, seen = [], []
    for c in spots:
        if all(abs(s[c] - t) >= SPOT_MM for t in seen):
            picked.append(c)
            seen.append(s[c])
        if len(picked) >= SPOTS:
            break
    xy = q[idx]
    n = len(idx) + 1
    sizes, radii = sizes_of(n), radii_of(n)
    old = sizes_of(n - 1)
    # after the new dot, every number is one more: those whose width changes
    shifted = np.vstack([old[:i + 1], old[i + 1:i + 2] * np.nan, old[i + 1:]])
    changed = np.flatnonzero(np.any(shifted != sizes, axis=1))
    for c in picked:
        p = q[c]
        moved = _dot_fits(p, xy, i, gap, end_gap, clear, boxes, placed, radii)
        if moved is None or len(moved) > MOVED:
            continue
        new_xy = np.insert(xy, i + 1, p, axis=0)
        new_boxes = np.insert(boxes, i + 1, 0.0, axis=0)
        new_placed = np.insert(placed, i + 1, False)
        moved = moved + (moved > i)                 # numbered anew
        new_placed[moved] = False
        again = np.zeros(n, bool)
        for j in np.r_[i + 1, moved, changed[changed != i + 1]]:
            if j != i + 1 and not new_placed[j] and j not in moved:
                continue
            new_placed[j] = False
            done = place_number(j, new_xy, sizes, radius, radii, new_boxes, new_placed, area,
                                cover)
            if done is None:
                break
            new_boxes, new_placed = done[:2]
            again |= done[2]
        else:
            return np.insert(idx, i + 1, c), new_boxes, new_placed, again
    return None


def _place_again(which, keep, xy, boxes, placed, on_line, sizes, radius, radii, area, printed):
    """The placed numbers ``which`` (bool, per dot) placed again one by one
    (:func:`place_number`); one that finds no place keeps its box (``keep``) or is left
    unplaced. Returns the boxes, which are placed and which lie on the line."""
    boxes, placed, on_line = (np.array(a) for a in (boxes, placed, on_line))
    cover = covering(printed, area)
    for j in np.flatnonzero(which & placed):
        free = placed.copy() if keep else placed
        free[j] = False
        done = place_number(j, xy, sizes, radius, radii, boxes, free, area, cover)
        if done is not None:
            boxes, placed = done[:2]
            on_line &= ~done[2]
    return boxes, placed, on_line


def clear_numbers(xy, boxes, placed, on_line, sizes, radius, radii, area, printed):
    """The numbers on the line placed again, one by one, where they are free of it and of
    every rule (:func:`place_number`; so may two others be); those that find no such place
    stay. Returns the boxes, which are placed and which lie on the line."""
    return _place_again(np.asarray(on_line, bool), True, xy, boxes, placed, on_line, sizes,
                        radius, radii, area, printed)


def renumbered(xy, boxes, placed, on_line, old, sizes, radius, radii, area, printed):
    """The numbers placed again whose size changed (``old`` to ``sizes``, per dot) once dots
    went and the rest were numbered anew (100 to 99, the boxed last): each where it is free
    (:func:`place_number`), else left unplaced. Returns the boxes, which are placed and which
    lie on the line."""
    return _place_again(np.any(old != sizes, axis=1), False, xy, boxes, placed, on_line, sizes,
                        radius, radii, area, printed)
