"""Placing the dots' numbers: point-feature label placement.

Every dot gets candidate boxes all around it on five rings (16 directions each, the nearest
ring preferred). A candidate is *allowed* when it stays inside the picture area and clear of
every dot; its *cost* is its ring and direction, plus a heavy charge for each bit of the
hidden line it covers (the solver's pencil goes there). Then, as in Christensen, Marks &
Shieber (1995): a greedy start, most constrained dots first, then simulated annealing over
single-label moves minimising cost plus a penalty far above any cost for each pair of labels
that overlap. Dots whose numbers still cannot be placed without overlap are reported so that
the caller can drop them.

Every number must also read as its own (:func:`misattached`, :func:`merged_pairs`, the
contract's rules): nearer its own dot than any other, and never side by side with another so
close that the two read as one number ("11" beside "13" reads "1113"). Where the line runs back
beside itself the search above can leave such numbers; they are repaired (:func:`repair`):
the candidates nearer another dot are struck out, a pair that would read as one counts as an
overlap, and the labels in and around the trouble are searched again, the others kept. From
300 dots on, the contract lets 1% of the numbers misread (:func:`misread_allowed`): the numbers
the repair left without room take places that misread, within it (:func:`admit_misread`),
rather than their dots going.

:func:`place_labels` runs these steps, each a function of its own: the candidates
(:func:`candidate_boxes`, :func:`allowed_boxes`), their costs (:func:`line_cover`), the
overlaps between them (:func:`conflicts`), and the search (:func:`greedy_start`,
:func:`anneal`, :func:`settle`) over a :class:`Choice`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._labels import (_anneal, _choose, _dot_hits, _greedy, _misattached, _overlaps,
                      _settle)
from .draws import raw_block, settle_state

RINGS_MM = (0.3, 0.9, 1.6, 2.5, 3.5)  # gap between a dot's edge and its label's box
DIRECTIONS = 16
OVERLAP_PENALTY = 1e4
LINE_COST = 60.0                    # per mm of hidden line under a label
#: The contract's reading rules: a number nearer another dot than its own by more than this
#: is misattached (mm) ...
MISATTACH_MM = 0.05
#: ... and two numbers overlapping vertically by at least this share of the lower one's
#: height, less than ``MERGE_GAP`` of it apart side by side, read as one number
MERGE_OVERLAP = 0.5
MERGE_GAP = 0.25
#: The placement keeps this much clear of both rules (mm): the JSON rounds to the micrometre
READ_SLACK_MM = 0.005


def candidate_boxes(xy, sizes, radius):
    """(K, C, 4) boxes [x0, y0, x1, y1] around each dot; and (C,) base costs."""
    xy = np.asarray(xy, float)
    w = sizes[:, 0][:, None]
    h = sizes[:, 1][:, None]
    boxes, costs = [], []
    for ring, gap in enumerate(RINGS_MM):
        for k in range(DIRECTIONS):
            ang = -math.pi / 4 + k * 2 * math.pi / DIRECTIONS   # starts at the upper right
            # prefer the upper right, as printed puzzles do, the lower left least
            pref = 0.4 * (1 - math.cos(ang + math.pi / 4))
            c, s = math.cos(ang), math.sin(ang)
            # box centre so that the box edge nearest the dot is r + gap away along the ray
            dx = c * (radius + gap) + np.sign(round(c, 6)) * w / 2
            dy = s * (radius + gap) + np.sign(round(s, 6)) * h / 2
            cx = xy[:, 0][:, None] + dx
            cy = xy[:, 1][:, None] + dy
            boxes.append(np.concatenate([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1))
            costs.append(ring * 3.0 + pref)
    return np.stack(boxes, axis=1), np.array(costs)


#: Where numbers do not read as their own, more places close to their dots (gaps in mm):
#: between the directions above, and sliding along the dot's sides (a box above or below at
#: these shares of its width off centre, beside at these of its height), as printed puzzles
#: set them
CLOSE_GAPS_MM = (0.3, 0.6)
SLIDE_ABOVE = (-0.375, -0.25, -0.125, 0.125, 0.25, 0.375)
SLIDE_BESIDE = (-0.25, 0.25)


def close_boxes(xy, sizes, radius):
    """(K, E, 4) more candidate boxes near each dot, for :func:`repair`; and (E,) base costs
    on :func:`candidate_boxes`' scale (its ring cost read between its rings). ``radius``:
    each dot's, (K,) (a marker's is larger), or one for all."""
    xy = np.asarray(xy, float)
    w, h = sizes[:, 0][:, None], sizes[:, 1][:, None]
    radius = np.broadcast_to(np.asarray(radius, float), (len(xy),))[:, None]
    ways = []             # (ax, ay, fx, fy): centre at a (r + gap) + f (w, h)
    for k in range(DIRECTIONS):
        ang = -math.pi / 4 + (k + 0.5) * 2 * math.pi / DIRECTIONS
        c, s = math.cos(ang), math.sin(ang)
        ways.append((c, s, math.copysign(0.5, c), math.copysign(0.5, s)))
    for t in SLIDE_ABOVE:
        ways += [(0.0, -1.0, t, -0.5), (0.0, 1.0, t, 0.5)]
    for t in SLIDE_BESIDE:
        ways += [(1.0, 0.0, 0.5, t), (-1.0, 0.0, -0.5, t)]
    boxes, costs = [], []
    r, hm, wm = float(radius.mean()), float(h.mean()), float(w.mean())
    for gap in CLOSE_GAPS_MM:
        for ax, ay, fx, fy in ways:
            cx = xy[:, 0][:, None] + ax * (radius + gap) + fx * w
            cy = xy[:, 1][:, None] + ay * (radius + gap) + fy * h
            boxes.append(np.concatenate([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1))
            ang = math.atan2(ay * (r + gap) + fy * hm, ax * (r + gap) + fx * wm)
            ring = float(np.interp(gap, RINGS_MM, np.arange(len(RINGS_MM))))
            costs.append(ring * 3.0 + 0.4 * (1 - math.cos(ang + math.pi / 4)))
    return np.stack(boxes, axis=1), np.array(costs)


def box_distance(boxes, pts):
    """Distance from each point to its box (0 inside): ``boxes`` (..., 4), ``pts`` (..., 2)."""
    dx = np.maximum(np.maximum(boxes[..., 0] - pts[..., 0], 0.0), pts[..., 0] - boxes[..., 2])
    dy = np.maximum(np.maximum(boxes[..., 1] - pts[..., 1], 0.0), pts[..., 1] - boxes[..., 3])
    return np.hypot(dx, dy)


def misattached(cand, xy, slack=0.0):
    """Which boxes lie nearer another dot than their own, by more than :data:`MISATTACH_MM`
    less ``slack`` (the contract's rule at ``slack=0``).

    Parameters
    ----------
    cand : ndarray, shape (K, C, 4) or (K, 4)
        Boxes of each dot: its candidates, or its one label.
    xy : ndarray, shape (K, 2)
        The dots.

    Returns
    -------
    ndarray of bool, shape (K, C) or (K,)

    Raises
    ------
    ValueError
        Where ``xy`` is not (K, 2) for the K dots of ``cand``, or a box is not 4 numbers.
    """
    cand = np.asarray(cand, float)
    xy = np.asarray(xy, float)
    one = cand.ndim == 2
    if cand.ndim not in (2, 3) or cand.shape[-1] != 4 \
            or xy.shape != (len(cand), 2) and not (len(cand) == 0 and xy.size == 0):
        raise ValueError(f"misattached: xy {xy.shape} must be (K, 2) for the K dots of cand "
                         f"{cand.shape}, (K, C, 4) or (K, 4)")
    cand = np.ascontiguousarray(cand[:, None, :] if one else cand, np.float64)
    k, C = cand.shape[:2]
    bad = np.zeros((k, C), bool)
    if k > 0:
        own = box_distance(cand, xy[:, None, :])
        centre = 0.5 * (cand[..., :2] + cand[..., 2:])
        half = 0.5 * np.hypot(cand[..., 2] - cand[..., 0], cand[..., 3] - cand[..., 1])
        # a dot m that counts lies nearer the box than own - MISATTACH_MM + slack, so within
        # that and half the box's diagonal of its centre, and by the triangle inequality
        # within reach (+ the slack beyond MISATTACH_MM) of the box's own dot: the kernel
        # looks only at the dots that near, each tested exactly, so it finds all that count
        reach = np.hypot(*(centre - xy[:, None, :]).transpose(2, 0, 1)) + half + own
        reach = float(reach.max()) + max(float(slack) - MISATTACH_MM, 0.0)
        bad = _misattached(cand, np.ascontiguousarray(xy, np.float64), reach, MISATTACH_MM,
                           float(slack))
    return bad[:, 0] if one else bad


def _merging(a, b, slack=0.0):
    """Whether boxes ``a`` and ``b`` (broadcast, (..., 4)) sit side by side so close that
    they read as one number (the contract's rule at ``slack=0``; a larger ``slack`` finds
    more)."""
    hmin = np.minimum(a[..., 3] - a[..., 1], b[..., 3] - b[..., 1])
    vover = np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1])
    gap = np.maximum(b[..., 0] - a[..., 2], a[..., 0] - b[..., 2])
    return (vover >= MERGE_OVERLAP * hmin - slack) & (gap >= -slack) \
        & (gap < MERGE_GAP * hmin + slack)


def reads_as_one(a, b, slack=0.0):
    """Whether numbers in boxes ``a`` and ``b`` (broadcast, (..., 4)) read as one number
    (the contract's rule at ``slack=0``, stricter for a larger ``slack``)."""
    return _merging(a, b, slack)


def merged_pairs(boxes, slack=0.0):
    """The pairs (a, b), a < b, of labels ``boxes`` (K, 4) that read as one number.

    Returns
    -------
    ndarray of int, shape (n, 2)
    """
    boxes = np.asarray(boxes, float)
    if len(boxes) < 2:
        return np.zeros((0, 2), np.int64)
    centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    size = np.max(boxes[:, 2:] - boxes[:, :2], axis=0)
    # two such boxes' centres lie less than a width and a gap apart in x, a height in y
    reach = math.hypot(size[0] + MERGE_GAP * size[1] + slack, size[1])
    pairs = cKDTree(centre).query_pairs(reach * 1.001 + 1e-9, output_type="ndarray")
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs
    return pairs[_merging(boxes[pairs[:, 0]], boxes[pairs[:, 1]], slack)]


def _circle_hits_box(box, c, r):
    x = np.clip(c[..., 0], box[..., 0], box[..., 2])
    y = np.clip(c[..., 1], box[..., 1], box[..., 3])
    return (x - c[..., 0]) ** 2 + (y - c[..., 1]) ** 2 < r * r


def dot_radii(k, radius, marker_radius=None):
    """The radius each dot keeps clear of labels: its own plus 0.25 mm."""
    radii = np.full(k, radius + 0.25)
    for i, r in (marker_radius or {}).items():
        radii[i] = r + 0.25
    return radii


def allowed_boxes(flat, xy, radii, area):
    """Which boxes ``flat`` (n, 4) lie inside ``area`` and clear of every dot (its own too).

    Each box is tested against the dots near its centre, within its half diagonal plus the
    largest radius (:func:`_dot_hits`); where more than :data:`NEAREST` dots lie that near,
    only the nearest of them, as the placement always has.

    Returns
    -------
    allowed : ndarray of bool, shape (n,)
    """
    x0, y0, x1, y1 = area
    allowed = (flat[:, 0] >= x0) & (flat[:, 1] >= y0) & (flat[:, 2] <= x1) & (flat[:, 3] <= y1)
    if len(xy) == 0:
        return allowed
    flat = np.ascontiguousarray(flat, np.float64)
    half_diag = 0.5 * np.hypot(flat[:, 2] - flat[:, 0], flat[:, 3] - flat[:, 1])
    reach = float(half_diag.max() + radii.max())
    hits, near = _dot_hits(flat, np.ascontiguousarray(xy, np.float64),
                           np.asarray(radii, np.float64), reach)
    crowded = near > NEAREST
    if crowded.any():
        hits[crowded] = _nearest_hits(flat[crowded], xy, radii, reach)
    return allowed & ~hits


NEAREST = 48     # dots tested per box where more lie near it


def _nearest_hits(flat, xy, radii, reach):
    """Whether each box meets one of the :data:`NEAREST` dots nearest its centre."""
    k = len(xy)
    nk = min(k, NEAREST)
    centers = 0.5 * (flat[:, :2] + flat[:, 2:])
    _, ids = cKDTree(xy).query(centers, nk, distance_upper_bound=reach)
    ids = np.asarray(ids).reshape(len(flat), nk)
    valid = ids < k
    ids_c = np.where(valid, ids, 0)
    return (_circle_hits_box(flat[:, None, :], xy[ids_c], radii[ids_c]) & valid).any(axis=1)


def line_cover(flat, line_pts, line_step):
    """How many samples of the hidden line fall under each box (n, 4), grown by a step.

    Counted on a grid of the line's samples with a summed-area table. The boxes grow by a
    sampling step because the line runs on between its samples, and a number the line grazes
    by a hair still reads as on it.
    """
    cell = 0.25
    # the boxes' extent column by column: a strided (n, 2) reduction along axis 0 took 1.3 ms
    # of an expert's 35 000 boxes, a column's 0.03 (the same minima)
    lo = np.minimum(line_pts.min(axis=0), [flat[:, 0].min(), flat[:, 1].min()]) - 1.0 - line_step
    hi = np.maximum(line_pts.max(axis=0), [flat[:, 2].max(), flat[:, 3].max()]) + 1.0 + line_step
    shape = np.ceil((hi - lo) / cell).astype(int) + 2
    gi = ((line_pts - lo) / cell).astype(int)
    # exact in 32 bits: each sum of the table counts some of the line's samples, of which
    # there are fewer than 2^31; bincount gives each cell its number of samples, as adding
    # one per sample does
    grid = np.bincount(gi[:, 1] * shape[0] + gi[:, 0], minlength=shape[0] * shape[1])
    sat = np.zeros((shape[1] + 1, shape[0] + 1), np.int32)
    np.cumsum(grid.reshape(shape[1], shape[0]), axis=0, dtype=np.int32, out=sat[1:, 1:])
    np.cumsum(sat[1:, 1:], axis=1, dtype=np.int32, out=sat[1:, 1:])
    pad = line_step
    bx0 = np.floor((flat[:, 0] - pad - lo[0]) / cell).astype(int)
    by0 = np.floor((flat[:, 1] - pad - lo[1]) / cell).astype(int)
    bx1 = np.floor((flat[:, 2] + pad - lo[0]) / cell).astype(int) + 1
    by1 = np.floor((flat[:, 3] + pad - lo[1]) / cell).astype(int) + 1
    return (sat[by1, bx1] - sat[by0, bx1] - sat[by1, bx0] + sat[by0, bx0]).astype(np.int64)


def label_costs(base, flat, allowed, line_pts, line_step):
    """Each box's cost: its ring and direction ``base``, plus a heavy charge for the hidden
    line under it; inf where not allowed.

    Returns
    -------
    cost : ndarray, shape (n,)
    covers : ndarray of bool, shape (n,)
        True where the box covers part of the hidden line.
    """
    cost = np.tile(base, len(flat) // len(base)).astype(float)
    covers = np.zeros(len(flat), bool)
    if len(line_pts):
        count = line_cover(flat, line_pts, line_step)
        covers = count > 0
        cost += LINE_COST * line_step * count + np.where(covers, 10.0, 0.0)
    cost[~allowed] = np.inf
    return cost, covers


def conflicts(flat, owner, allowed, merging=False):
    """For every box, the allowed boxes of other dots it overlaps, as CSR lists; with
    ``merging``, also those it would read as one number with (:func:`merged_pairs`'s rule,
    :data:`READ_SLACK_MM` the stricter).

    Returns
    -------
    ptr : ndarray of int, shape (n + 1,)
    nbr : ndarray of int
        Box j overlaps the boxes ``nbr[ptr[j]:ptr[j + 1]]``.
    """
    return _overlaps(np.ascontiguousarray(flat, np.float64), np.asarray(owner, np.int64),
                     np.flatnonzero(allowed), READ_SLACK_MM if merging else -1.0)


@dataclass
class Choice:
    """The search's state: a candidate for every dot, and the overlaps that makes.

    Attributes
    ----------
    cost : ndarray, shape (K, C)
        Each candidate's cost, inf where not allowed.
    ptr, nbr : ndarray of int
        Per flat candidate f = i * C + c, the candidates it overlaps, ``nbr[ptr[f]:ptr[f + 1]]``
        (:func:`conflicts`).
    choice : ndarray of int, shape (K,)
        Each dot's candidate, -1 for none.
    overlap : ndarray of int, shape (K * C,)
        How many current choices each candidate overlaps.
    """

    cost: np.ndarray
    ptr: np.ndarray
    nbr: np.ndarray
    choice: np.ndarray
    overlap: np.ndarray


# The search makes some 10^5 single-label moves per placement, and a placement runs several
# times per puzzle (smaller type, fewer dots): its loops are compiled kernels (_labels.pyx)
# over the Choice's arrays, one move at a time as in Python, drawing from the same Generator
# in the same order.

def greedy_start(ch, n_ok):
    """The dots with fewest allowed candidates first, each at its best place given those
    before it; dots with none stay without."""
    _greedy(ch.cost, ch.ptr, ch.nbr, ch.choice, ch.overlap,
            np.argsort(n_ok, kind="stable"), np.asarray(n_ok, np.int64))


def anneal(ch, movable, rng, steps):
    """Simulated annealing on single-label moves of the dots ``movable``: a random dot, a
    random allowed candidate for it, taken if the energy falls, else with probability
    exp(-rise / T), T falling geometrically from 20 to 0.05. ``rng`` (PCG64) makes the draws
    and ends where a Generator drawn from inside the loop would."""
    ok = np.isfinite(ch.cost)
    opt_ptr = np.concatenate([[0], np.cumsum(ok.sum(axis=1))])
    args = (np.asarray(movable, np.int64), opt_ptr, np.nonzero(ok)[1].astype(np.int64))
    words = 2 * int(steps) + 1024      # a step reads at most two words but for rejections
    while True:
        raw, st = raw_block(rng, words)
        choice, overlap = ch.choice.copy(), ch.overlap.copy()
        _anneal(ch.cost, ch.ptr, ch.nbr, choice, overlap, *args, raw, st, int(steps))
        if not st[3]:
            break
        words *= 2                      # the block ran out: again from the start, longer
    ch.choice[:], ch.overlap[:] = choice, overlap
    settle_state(rng, st)


def settle(ch, movable, sweeps=3):
    """Greedy sweeps that move every label to its best place, until none moves."""
    _settle(ch.cost, ch.ptr, ch.nbr, ch.choice, ch.overlap, np.asarray(movable, np.int64),
            int(sweeps))


def place_labels(xy, sizes, radius, area, line_pts, line_step, marker_radius=None,
                 seed=0, iterations=None, readable=True, unread=False):
    """Choose a box for every dot's number.

    Parameters
    ----------
    xy : ndarray, shape (K, 2)
        Dot centres (mm).
    sizes : ndarray, shape (K, 2)
        Width and height of each number's box (mm).
    radius : float
        Dot radius; boxes keep 0.25 mm clear of every dot.
    area : (x0, y0, x1, y1)
        Boxes must lie inside it.
    line_pts : ndarray, shape (m, 2)
        The hidden line sampled every ``line_step`` mm.
    marker_radius : dict, optional
        {dot index: radius} for dots drawn larger (the start and end markers).
    seed : int
        Seeds the annealing.
    iterations : int, optional
        Annealing moves; by default 15 per dot that has a choice, plus 1000.
    readable : bool
        Every number reads as its own (:func:`repair` where it does not); False leaves the
        search's places as they are, misattached or merged numbers too.
    unread : bool
        Also return which labels are unplaced only for want of a place that reads as its
        own (the search had found them one free of overlaps).

    Returns
    -------
    boxes : ndarray, shape (K, 4)
    placed : ndarray of bool
        False where no overlap-free place was found (with ``readable``, none that reads as
        its own either).
    on_line : ndarray of bool
        True where the chosen place covers part of the hidden line.
    unread : ndarray of bool
        With ``unread``.
    """
    xy = np.asarray(xy, float)
    k = len(xy)
    if k == 0:
        return (np.zeros((0, 4)), np.zeros(0, bool), np.zeros(0, bool)) + \
            ((np.zeros(0, bool),) if unread else ())
    radii = dot_radii(k, radius, marker_radius)
    cand, base = candidate_boxes(xy, sizes, radius)
    C = cand.shape[1]
    flat = cand.reshape(-1, 4)
    owner = np.repeat(np.arange(k), C)
    allowed = allowed_boxes(flat, xy, radii, area)
    cost, covers = label_costs(base, flat, allowed, line_pts, line_step)
    ch = Choice(cost.reshape(k, C), *conflicts(flat, owner, allowed), np.full(k, -1),
                np.zeros(k * C, np.int64))
    n_ok = np.isfinite(ch.cost).sum(axis=1)
    greedy_start(ch, n_ok)
    # annealing focused on labels in trouble, then a settling sweep
    rng = np.random.default_rng(seed)
    movable = np.flatnonzero(n_ok > 1)
    if len(movable):
        anneal(ch, movable, rng,
               iterations if iterations is not None else 15 * len(movable) + 1000)
        settle(ch, movable)
    out = _chosen(cand, ch, covers)
    free = out[1]
    if readable:
        trouble = misread(out[0], xy, ch.choice >= 0, READ_SLACK_MM)
        if trouble.any():
            # close to each dot as drawn: the start and end markers are larger
            more = close_boxes(xy, sizes, radii - 0.25)
            joined, new, covers, cost, far = _repaired(ch, cand, (allowed, covers), more, xy,
                                                       radii, area, (line_pts, line_step),
                                                       trouble, rng)
            out = _chosen(joined, new, covers)
            if misread_allowed(k) and not out[1].all():
                out = admit_misread(out, joined, cost, covers, xy, misread_allowed(k), far)
    return out + ((free & ~out[1],) if unread else ())


def _repaired(ch, cand, known, more, xy, radii, area, line, trouble, rng):
    """:func:`repair` with the ``more`` candidates (boxes, base costs) after ``cand``, whose
    allowed boxes and line covers are ``known``: the joined candidates, the new state, the
    joined covers, the joined costs (inf where not allowed) and which joined candidates are
    misattached (:func:`misattached`, :data:`READ_SLACK_MM`: what :func:`admit_misread`
    would ask again)."""
    k = len(xy)
    flat = more[0].reshape(-1, 4)
    ok = allowed_boxes(flat, xy, radii, area)
    cost, covers = label_costs(more[1], flat, ok, *line)

    def joined(a, b):
        return np.concatenate([a.reshape(k, -1), b.reshape(k, -1)], axis=1)
    cand = np.concatenate([cand, more[0]], axis=1)
    cost = joined(ch.cost, cost)
    far = misattached(cand, xy, READ_SLACK_MM)
    new = repair(ch, cand, xy, joined(known[0], ok).reshape(-1), cost, trouble, rng, far=far)
    return cand, new, joined(known[1], covers).reshape(-1), cost, far


#: From this many dots on, the contract lets :data:`MISREAD_SHARE` of the numbers (rounded
#: down) be misattached, and as many pairs merged, each rule counted on its own
MISREAD_FROM = 300
MISREAD_SHARE = 0.01


def misread_allowed(k):
    """How many of ``k`` dots' numbers may be misattached (and how many pairs merged): none
    below :data:`MISREAD_FROM` dots, else :data:`MISREAD_SHARE` of them, as the contract's
    checker rounds it."""
    return 0 if k < MISREAD_FROM else int(MISREAD_SHARE * k)


def admit_misread(out, cand, cost, covers, xy, allow, far=None):
    """The labels left unplaced by :func:`repair` placed where they overlap no placed label
    nor the line but may misread, while at most ``allow`` labels are misattached and ``allow`` pairs
    merged (:data:`READ_SLACK_MM` the stricter), each at its cheapest such candidate, one
    that reads as its own first; one by one, in dot order.

    Parameters
    ----------
    out : tuple
        :func:`_chosen`'s boxes, placed and on_line (K,) after the repair.
    cand : ndarray, shape (K, C, 4)
    cost : ndarray, shape (K, C)
        Inf where a candidate is not allowed (outside the area, over a dot).
    covers : ndarray of bool, shape (K * C,)
    far : ndarray of bool, shape (K, C), optional
        ``misattached(cand, xy, READ_SLACK_MM)`` if known.

    Returns
    -------
    The boxes, placed and on_line, updated.
    """
    boxes, placed, on_line = (a.copy() for a in out)
    C = cost.shape[1]
    far = misattached(cand, xy, READ_SLACK_MM) if far is None else far
    n_far = int((misattached(boxes, xy, READ_SLACK_MM) & placed).sum())
    n_merged = len(merged_pairs(boxes[placed], READ_SLACK_MM))
    for i in np.flatnonzero(~placed):
        # clear of the line too: a number that misreads is not also printed over it
        ok = np.flatnonzero(np.isfinite(cost[i]) & ~covers[i * C:(i + 1) * C])
        mine, others = cand[i, ok][:, None, :], _near(boxes[placed], cand[i, ok])[None, :, :]
        hit = ((mine[..., 0] < others[..., 2]) & (others[..., 0] < mine[..., 2])
               & (mine[..., 1] < others[..., 3]) & (others[..., 1] < mine[..., 3])).any(axis=1)
        merges = _merging(mine, others, READ_SLACK_MM).sum(axis=1)
        fit = ~hit & (n_far + far[i, ok] <= allow) & (n_merged + merges <= allow)
        if not fit.any():
            continue
        ok, merges = ok[fit], merges[fit]
        j = np.lexsort((cost[i, ok], far[i, ok] | (merges > 0)))[0]
        c = ok[j]
        boxes[i], placed[i], on_line[i] = cand[i, c], True, covers[i * C + c]
        n_far += int(far[i, c])
        n_merged += int(merges[j])
    return boxes, placed, on_line


def _near(boxes, mine):
    """Those of ``boxes`` that may overlap or read as one with one of ``mine``, so that
    :func:`admit_misread` tests a few hundred boxes fewer for each label.

    A box that overlaps one of ``mine`` meets their extent; one that reads as one with it
    (:func:`_merging` at :data:`READ_SLACK_MM`) lies less than :data:`MERGE_GAP` times the
    lower box's height plus the slack beside it. So every such box lies within that gap, at
    the tallest of ``mine``, the slack and a micrometre for rounding, of their extent.

    Parameters
    ----------
    boxes : ndarray, shape (n, 4)
        The placed labels.
    mine : ndarray, shape (m, 4)
        One label's candidates.

    Returns
    -------
    ndarray, shape (n', 4)
        The boxes within that margin of ``mine``'s extent, in their order (all of
        ``boxes`` when either is empty).
    """
    if len(mine) == 0 or len(boxes) == 0:
        return boxes
    m = MERGE_GAP * float((mine[:, 3] - mine[:, 1]).max()) + READ_SLACK_MM + 1e-3
    return boxes[(boxes[:, 0] < mine[:, 2].max() + m) & (boxes[:, 2] > mine[:, 0].min() - m)
                 & (boxes[:, 1] < mine[:, 3].max() + m) & (boxes[:, 3] > mine[:, 1].min() - m)]


def misread(boxes, xy, chosen=None, slack=0.0):
    """Which of the labels ``boxes`` (K, 4) of the dots ``xy`` do not read as their own:
    nearer another dot (:func:`misattached`) or read as one number with another
    (:func:`merged_pairs`). Only the ``chosen`` ones count (default all)."""
    chosen = np.ones(len(xy), bool) if chosen is None else np.asarray(chosen, bool)
    bad = np.zeros(len(xy), bool)
    ids = np.flatnonzero(chosen)
    if len(ids) == 0:
        return bad
    bad[ids] = misattached(boxes[ids], xy[ids], slack)
    bad[ids[merged_pairs(boxes[ids], slack).reshape(-1)]] = True
    return bad


def repair(ch, cand, xy, allowed, cost, trouble, rng, steps=None, far=None):
    """The search again where labels do not read as their own (``trouble``, per dot): no
    candidate nearer another dot, a pair that would read as one counted as an overlap, the
    labels of the dots around the trouble searched again (a greedy start for those that lost
    their place, annealing, settling), the others kept where they are.

    Parameters
    ----------
    ch : Choice
        The search's state; its candidates are the first of ``cand``'s.
    cand : ndarray, shape (K, C, 4)
    allowed : ndarray of bool, shape (K * C,)
    cost : ndarray, shape (K, C)
    far : ndarray of bool, shape (K, C), optional
        ``misattached(cand, xy, READ_SLACK_MM)`` if known.

    Returns
    -------
    Choice
        A new search state over ``cand``; where a label still has no place, it overlaps (or
        reads as one with) another, and :func:`place_labels` reports it unplaced.
    """
    k, C = cost.shape
    flat = cand.reshape(-1, 4)
    far = misattached(cand, xy, READ_SLACK_MM) if far is None else far
    cost = np.where(far, np.inf, cost)
    new = Choice(cost, *conflicts(flat, np.repeat(np.arange(k), C), allowed & ~far.reshape(-1),
                                  merging=True), np.full(k, -1), np.zeros(k * C, np.int64))
    for i in np.flatnonzero(ch.choice >= 0):
        if not far[i, ch.choice[i]]:
            _choose(new.ptr, new.nbr, new.choice, new.overlap, C, i, ch.choice[i])
    # every label that one of the trouble's could meet: their dots lie within twice the
    # reach of a candidate from its dot
    corner = np.maximum(np.abs(cand[..., [0, 2]] - xy[:, None, 0:1]).max(axis=2),
                        np.abs(cand[..., [1, 3]] - xy[:, None, 1:2]).max(axis=2))
    reach = 2 * math.sqrt(2) * float(corner.max())
    region = np.zeros(k, bool)
    for near in cKDTree(xy).query_ball_point(xy[trouble], reach):
        region[near] = True
    n_ok = np.isfinite(cost).sum(axis=1)
    lost = np.flatnonzero(region & (new.choice < 0))
    _greedy(cost, new.ptr, new.nbr, new.choice, new.overlap,
            lost[np.argsort(n_ok[lost], kind="stable")], np.asarray(n_ok, np.int64))
    movable = np.flatnonzero(region & (n_ok > 1))
    if len(movable):
        anneal(new, movable, rng, steps if steps is not None else 15 * len(movable) + 1000)
        settle(new, movable)
    return new


def _chosen(cand, ch, covers):
    """The chosen boxes, whether each is free of overlaps, and whether it covers the line."""
    k, C = ch.cost.shape
    boxes = np.zeros((k, 4))
    placed = np.zeros(k, bool)
    on_line = np.zeros(k, bool)
    for i in range(k):
        if ch.choice[i] >= 0:
            boxes[i] = cand[i, ch.choice[i]]
            placed[i] = ch.overlap[i * C + ch.choice[i]] == 0
            on_line[i] = covers[i * C + ch.choice[i]]
    return boxes, placed, on_line
