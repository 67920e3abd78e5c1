"""Exactly K dots where the shape turns: an optimal polygonal approximation of the line.

Not in the paper, which spaces dots along the arc (7.2). A solver draws straight chords between
consecutive dots, so the picture that appears is the polygon through the dots; the K dots that
draw the line best are the K vertices of the polygon closest to it. That is the min-#/min-e
problem of polygonal approximation, solved exactly by dynamic programming (Perez & Vidal 1994,
"Optimum polygonal approximation of digitized curves", Pattern Recognition Letters 15):

    D[j, b] = min over a < b of D[j - 1, a] + E(a, b),                         (PV eq. 2)

over candidate points p_0..p_{n-1} sampled along the line, with D[1, 0] = 0, where E(a, b) is
the integral square error of the points between a and b from the line through p_a and p_b
(PV eq. 1); the
answer is D[K, n-1] with its back pointers. Two puzzle rules constrain the chords: consecutive
dots lie at least ``min_gap`` apart (room for a dot and its number), and some points must be
dots (the ends of a jump, where the pencil is lifted): no chord may pass over one.

The loops are compiled with the package (``_chords.pyx``, Cython): numba took 3-4 s to compile
them on every first run, for some 20 ms of work at the medium difficulty.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ._chords import chords_near, first_fit, gap_peaks, optimal_vertices, spot


def _optimal_vertices(p, k, span, min_gap, lower, pinned):
    """PV eq. 2 for exactly ``k`` vertices (``_chords.pyx``); the indices, or empty."""
    return optimal_vertices(np.ascontiguousarray(p, np.float64), k, span, min_gap,
                            np.ascontiguousarray(lower, np.int64),
                            np.ascontiguousarray(pinned, np.bool_).view(np.uint8))


def _corners(path, angle_deg=25.0):
    """Indices of the path's points where it turns by more than ``angle_deg``."""
    if len(path) < 3:
        return np.zeros(0, int)
    d = np.diff(path, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)
    return np.flatnonzero(turn > np.radians(angle_deg)) + 1


def optimal_dots(path, k, min_gap, forced=(), step=None, max_candidates=1600, bare=()):
    """The ``k`` points of ``path`` whose polygon is nearest the path, in path order.

    Parameters
    ----------
    path : ndarray, shape (m, 2)
        The line, densely sampled (page millimetres).
    k : int
        Number of dots, at least 2 + the number of forced points.
    min_gap : float
        Least distance between consecutive dots.
    forced : sequence of int
        Indices into ``path`` that must be dots (jump ends); the path's ends always are.
    bare : sequence of (int, int)
        Index ranges of ``path`` with no dot strictly inside (a jump: one straight chord).
    step : float, optional
        Candidate spacing along the path; default the path's length / ``max_candidates``,
        at least 0.5, and at most a quarter of the mean spacing of the dots. The path's
        corners are candidates too; 0: the path's own points are the candidates.
    max_candidates : int
        Bounds the work: the table is candidates x span, the search k x candidates x span.

    Returns
    -------
    xy : ndarray, shape (k, 2)
        The dots.
    at : ndarray of float, shape (k,)
        Each dot's arclength along ``path``.

    Raises
    ------
    ValueError
        No ``k`` dots fit the path under ``min_gap`` (the caller relaxes it).
    """
    path = np.asarray(path, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    total = float(s[-1])
    if step is None:       # about four candidates a dot at least, fewer than max_candidates
        step = min(max(0.5, total / max_candidates), total / (4 * k))
    if step == 0:
        marks = s
    else:
        grid = np.linspace(0.0, total, max(int(np.ceil(total / step)) + 1, 2))
        marks = np.unique(np.concatenate([grid, s[_corners(path)], s[np.asarray(forced, int)]]))
    for i0, i1 in bare:
        marks = marks[(marks <= s[i0]) | (marks >= s[i1])]
    cand = np.column_stack([np.interp(marks, s, path[:, 0]), np.interp(marks, s, path[:, 1])])
    n = len(cand)
    forced_c = np.searchsorted(marks, s[np.asarray(forced, int)]) if len(forced) else []
    lower = np.zeros(n, np.int64)
    pinned = np.zeros(n, np.bool_)
    pinned[[0, n - 1]] = True
    for f in sorted(set(int(v) for v in forced_c)):
        lower[f + 1:] = f
        pinned[f] = True
    # a chord spans at most ten times the mean spacing (the polygon's long sides lie on
    # straight stretches): the search is then k x n x span = 10 n^2 steps at the most
    span = int(min(n - 1, max(16, 10 * n // max(k - 1, 1))))
    cand0 = cand - cand.mean(axis=0)          # centred: the running sums stay well-conditioned
    idx = _optimal_vertices(cand0, int(k), span, float(min_gap), lower, pinned)
    if len(idx) == 0:
        raise ValueError(f"no {k} dots fit the line {min_gap:g} apart")
    return cand[idx], marks[idx]



def chord_deviation(q, idx, jumps=None, step=0.1):
    """How far the line strays from the chords a solver draws: a distance (mm) per point of
    ``q``, to the nearest chord. A dot in ``jumps`` is reached with the pencil lifted: neither
    the chord into it nor the line between it and the dot before counts."""
    from scipy.spatial import cKDTree
    dots = q[idx]
    if len(dots) < 2:
        return np.zeros(1)
    jumps = np.zeros(len(idx), bool) if jumps is None or not len(jumps) else np.asarray(jumps)
    pts, keep = [], np.ones(len(q), bool)
    for i in range(1, len(idx)):
        if jumps[i]:
            keep[idx[i - 1] + 1:idx[i]] = False
            continue
        a, b = dots[i - 1], dots[i]
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        pts.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    return cKDTree(np.vstack(pts)).query(q[keep])[0]


def spread_dots(q, idx, gap, clear, tags=None, rounds=10):
    """Move dots along the line until no two are closer than ``gap`` and none lies within
    ``clear`` of a chord between two others (the order stays unambiguous).

    The dynamic programme keeps only consecutive dots apart; where the line passes a place
    twice (a junction walked through twice, a contour next to another) two dots of different
    passes may meet. Each offending dot moves to the nearest point of the line between its
    neighbours where the rules hold; where neither of a pair can, one is taken out and put
    where the chords stray furthest from the line. K does not change; the ends stay.

    Parameters
    ----------
    q : ndarray, shape (n, 2)
        The line, densely sampled.
    idx : ndarray of int
        Dot indices into ``q``, increasing.
    gap, clear : float
    tags : ndarray of int, optional
        Per dot: 1 a dot a jump reaches (it moves on along the line, first), -1 one a jump
        leaves (it moves back), 0 any other; so a jump stays one chord between two contours.

    Returns
    -------
    idx, tags : ndarray of int
        The new indices, increasing, and the tags that went with them.
    """
    idx, tags = _own(idx, tags)
    for _ in range(rounds):
        pairs = _offenders(q[idx], gap, clear)
        if not pairs:
            break
        before = idx.copy()
        for pair in pairs:
            if max(pair) >= len(idx) or not _moved(q, idx, tags, pair, gap, clear):
                idx, tags = _reseat(q, idx, tags, pair, gap, clear)
        if np.array_equal(idx, before):      # nothing moved: the next round would do the same
            break
    return idx, tags


def _own(idx, tags):
    """Copies of the dots' indices and jump tags (all 0 if None) that a function may change."""
    idx = np.array(idx, np.int64)
    return idx, np.zeros(len(idx), np.int64) if tags is None else np.array(tags, np.int64)


def drop_offenders(q, idx, gap, tags=None):
    """``idx`` without the dots that :func:`spread_dots` could not part: while two dots are
    still closer than ``gap`` (the contract's spacing), one of them goes: never a line's end,
    a jump's dot (``tags`` nonzero) only when the other cannot go; its tag then passes to its
    neighbour away from the jump (a jump's end moves along its contour). The spacing comes
    before exactly K; a dot left near a chord it is not on stays (``stats.ambiguous`` counts
    it).

    Returns
    -------
    idx, tags : ndarray of int
    """
    idx, tags = _own(idx, tags)
    while len(idx) > 2:
        xy = q[idx]
        last = len(idx) - 1
        drop = set()
        for i, j in sorted(cKDTree(xy).query_pairs(gap)):
            if drop & {i, j} or np.hypot(*(xy[i] - xy[j])) >= gap:
                continue
            inner = sorted((d for d in (i, j) if 0 < d < last), key=lambda d: (abs(tags[d]), -d))
            if inner:
                drop.add(inner[0])
        if not drop:
            break
        for d in sorted(drop):
            n = d + int(tags[d])              # +1: the dot after a landing, -1: before a take-off
            if tags[d] and 0 < n < last and n not in drop and not tags[n]:
                tags[n] = tags[d]
        keep = np.setdiff1d(np.arange(len(idx)), sorted(drop))
        idx, tags = idx[keep], tags[keep]
    return idx, tags


def _moved(q, idx, tags, pair, gap, clear):
    """Move one dot of ``pair`` (the later first) to the nearest spot that keeps the rules."""
    last = len(idx) - 1
    for j in sorted(pair, reverse=True):
        if j in (0, last):
            continue
        new = _best_spot(q, idx, j, gap, clear, int(tags[j]))
        if new != idx[j]:
            idx[j] = new
            return True
    return False


def _reseat(q, idx, tags, pair, gap, clear):
    """Neither dot of ``pair`` can move: one is taken out (an untagged one before a jump's
    end, never a line's end) and a dot put instead where the chords stray furthest from the
    line and the rules hold."""
    for _, j in sorted((abs(int(tags[j])), -j) for j in pair if 0 < j < len(idx) - 1):
        found = _reseated(q, idx, tags, -j, gap, clear)
        if found is not None:
            return found
    return idx, tags


def refill_dots(q, idx, k, gap, clear, tags=None):
    """``idx`` with dots added, up to ``k``, each where the chords stray furthest from the line
    and a dot keeps every rule: what :func:`drop_offenders` took from where the line passes a
    place twice goes where the line has room (the elk's hard puzzle, 38082: 147 -> 150 dots).

    Parameters
    ----------
    q : ndarray, shape (n, 2)
        The line, densely sampled.
    idx : ndarray of int
        Dot indices into ``q``, increasing.
    k : int
        The dots wanted.
    gap, clear : float
        An added dot lies at least ``gap`` from every dot, at least ``clear`` from every chord
        it is not on, and its two chords pass no other dot within ``clear``.
    tags : ndarray of int, optional
        The dots' jump tags, as :func:`spread_dots` takes them: no dot goes inside a jump.

    Returns
    -------
    idx, tags : ndarray of int
        As many dots as found room, at most ``k``; tags 0 for the added ones.
    """
    idx, tags = _own(idx, tags)
    while len(idx) < k:
        dev, at, gaps = _gap_peaks(q, idx, tags)
        # the peak of a gap on a gentle curve lies near one of its dots: the gap's middle
        # along the line is a spot too, as far as can be from both
        mid = (idx[gaps] + idx[gaps + 1]) // 2
        at, gaps, dev = np.r_[at, mid], np.r_[gaps, gaps], np.r_[dev, dev]
        order = np.lexsort((-gaps, -at, -dev))
        i = _first_fit(q[at[order]], gaps[order], q[idx], gap, clear)
        if i < 0:
            break
        c, g = at[order[i]], gaps[order[i]]
        idx, tags = np.insert(idx, g + 1, c), np.insert(tags, g + 1, 0)
    return idx, tags


def trim_dots(q, idx, k, clear, tags=None):
    """``idx`` with dots taken out, down to ``k``: each time the one whose two chords the line
    follows best as one.

    Parameters
    ----------
    q : ndarray, shape (n, 2)
        The line, densely sampled.
    idx : ndarray of int
        Dot indices into ``q``, increasing.
    k : int
        The dots wanted.
    clear : float
        A dot goes only where the chord that replaces its two passes no other dot within
        ``clear`` (the order stays unambiguous).
    tags : ndarray of int, optional
        The dots' jump tags: a jump's two dots and a line's ends never go.

    Returns
    -------
    idx, tags : ndarray of int
        At least ``k`` dots: fewer cannot be had where every dot left is needed.
    """
    idx, tags = _own(idx, tags)
    cost = np.array([_skip_cost(q, idx, tags, j) for j in range(len(idx))])
    while len(idx) > k:
        xy = q[idx]
        for j in np.argsort(cost, kind="stable"):
            if not np.isfinite(cost[j]):
                return idx, tags
            near = _to_segment(xy, xy[j - 1], xy[j + 1])
            near[j - 1:j + 2] = np.inf
            if near.min() >= clear:
                break
        else:
            return idx, tags
        idx, tags, cost = np.delete(idx, j), np.delete(tags, j), np.delete(cost, j)
        # only the two chords beside the one taken out changed
        cost[j - 1], cost[j] = _skip_cost(q, idx, tags, j - 1), _skip_cost(q, idx, tags, j)
    return idx, tags


def _skip_cost(q, idx, tags, j):
    """How far the line strays from the chord that would replace dot j's two; inf for a
    line's end and a jump's two dots (tag 1 the one it reaches, -1 the one it leaves; a
    neighbour's tag is read too, in case a tag was lost with a dropped dot)."""
    if j <= 0 or j >= len(idx) - 1 or tags[j] or tags[j + 1] > 0 or tags[j - 1] < 0:
        return np.inf
    a, b = idx[j - 1], idx[j + 1]
    return float(_to_segment(q[a:b + 1], q[a], q[b]).max())


def _reseated(q, idx, tags, out, gap, clear):
    return _inserted(q, np.delete(idx, out), np.delete(tags, out), gap, clear)


def _inserted(q, rest, rest_tags, gap, clear):
    """A dot added where the chords stray furthest and it keeps the rules, or None."""
    dev, at, gaps = _gap_peaks(q, rest, rest_tags)
    # furthest first; ties by the later point, then the later gap
    order = np.lexsort((-gaps, -at, -dev))
    i = _first_fit(q[at[order]], gaps[order], q[rest], gap, clear)
    if i < 0:
        return None
    c, g = at[order[i]], gaps[order[i]]
    return np.insert(rest, g + 1, c), np.insert(rest_tags, g + 1, 0)


def _offenders(xy, gap, clear):
    """Pairs of dots that break a rule: closer than ``gap`` (not neighbours), or a dot within
    ``clear`` of a chord it is not on (with the chord's nearer end).

    The distances are taken in float64, whatever ``xy``'s dtype (its callers pass float64,
    so the pairs are those of their own arithmetic)."""
    xy = np.asarray(xy, np.float64)
    # the pairs a k-d tree finds near (a bound with room for rounding), kept by the same
    # hypot the K x K distances took: the same pairs, without the matrix
    near = cKDTree(xy).query_pairs(gap * (1 + 1e-9) + 1e-12, output_type="ndarray")
    near = near[np.hypot(*(xy[near[:, 0]] - xy[near[:, 1]]).T) < gap] if len(near) else near
    out = {(int(i), int(j)) for i, j in near}

    def apart(j, i):
        """Dot j's distance to dot i, as the K x K matrix's hypot took it."""
        return np.hypot(xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1])
    # the exact distances only for the chords some dot comes near (a bound with room for
    # rounding picks them), so that the pairs stay those of the numpy arithmetic
    for i in np.flatnonzero(_chords_near(xy, clear + 1e-6)):
        dist = _to_segment(xy, xy[i], xy[i + 1])
        dist[[i, i + 1]] = np.inf
        for j in np.flatnonzero(dist < clear):
            end = i if apart(j, i) <= apart(j, i + 1) else i + 1
            out.add((min(int(j), end), max(int(j), end)))
    return sorted(out)


def _to_segment(p, a, b):
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
    return np.hypot(*(a + t[:, None] * ab - p).T)


# The spreading tests every candidate spot against every dot and chord: compiled loops
# (_chords.pyx), as the same arithmetic in numpy calls per spot cost a minute at the expert's
# 500 dots.

def _f64(a):
    return np.ascontiguousarray(a, np.float64)


def _i64(a):
    return np.ascontiguousarray(a, np.int64)


def _chords_near(xy, bound):
    """Per chord xy[i]..xy[i+1], whether a dot other than its ends lies within ``bound``."""
    return chords_near(_f64(xy), float(bound))


def _first_fit(spots, after, xy, gap, clear):
    """The first of ``spots`` where a new dot between dots after[s] and after[s] + 1 of
    ``xy`` keeps every rule, or -1."""
    return first_fit(_f64(spots), _i64(after), _f64(xy), float(gap), float(clear))


def _gap_peaks(q, rest, rest_tags):
    """Per gap between consecutive dots (not inside a jump): where the line strays furthest
    from the chord, how far, and the gap's number."""
    return gap_peaks(_f64(q), _i64(rest), _i64(rest_tags))


def _spot(q, idx, j, lo, hi, gap, clear):
    """The index in lo..hi nearest idx[j] (the earlier of two as near) where dot j keeps
    every rule, or idx[j]."""
    return spot(_f64(q), _i64(idx), int(j), int(lo), int(hi), float(gap), float(clear))


def _best_spot(q, idx, j, gap, clear, way=0):
    """The index nearest ``idx[j]`` between its neighbours where dot j keeps every rule
    (only on along the line for ``way`` 1, only back for -1)."""
    lo, hi = int(idx[j - 1]) + 1, int(idx[j + 1]) - 1
    if way > 0:
        lo = int(idx[j])
    elif way < 0:
        hi = int(idx[j])
    return int(_spot(q, np.asarray(idx, np.int64), j, lo, hi, float(gap), float(clear)))
