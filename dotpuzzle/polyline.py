"""Point chains and polylines: the few measurements every stage takes of them.

Kept apart so that the edge, graph, line and puzzle stages share one definition instead of
each keeping its own (and none reaching into another's internals). ``concat`` lays many chains
end to end with their bounds, so that a measurement of all of them is one array pass.
"""
from __future__ import annotations

import math

import numpy as np


def length(p) -> float:
    """Arc length of a polyline, shape (k, 2)."""
    p = np.asarray(p, float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def arclength(p) -> np.ndarray:
    """Cumulative arc length at every point of a polyline, 0 at the first."""
    p = np.asarray(p, float)
    if len(p) < 2:
        return np.zeros(len(p))
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


def concat(chains):
    """Chains end to end: (points (N, 2), sizes, start of each chain, chain of each point)."""
    sizes = np.array([len(c) for c in chains], np.int64)
    pts = (np.concatenate([np.asarray(c, float).reshape(-1, 2) for c in chains])
           if len(chains) else np.zeros((0, 2)))
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    return pts, sizes, start, np.repeat(np.arange(len(chains)), sizes)


def lengths(chains) -> np.ndarray:
    """Arc length of each chain, in one array pass."""
    pts, sizes, _, owner = concat(chains)
    if len(pts) < 2:
        return np.zeros(len(sizes))
    step = np.hypot(*np.diff(pts, axis=0).T)
    inside = owner[1:] == owner[:-1]                   # steps between two chains count 0
    return np.bincount(owner[1:][inside], weights=step[inside], minlength=len(sizes))


def resample(p, step):
    """A polyline resampled evenly, consecutive points at most ``step`` apart along it.

    The first and last points are kept; there are at least two.

    Returns
    -------
    points : ndarray, shape (n, 2)
    at : ndarray, shape (n,)
        The arc length of each new point along ``p``.
    """
    p = np.asarray(p, float)
    s = arclength(p)
    n = max(2, int(math.ceil(s[-1] / step)) + 1)
    t = np.linspace(0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=1), t


def turn_angles(p, at, w):
    """The turn (degrees, 0 straight on, 180 straight back) at points ``at`` of a polyline.

    It is the angle between the chords from point i - w to i and from i to i + w, so that the
    scale ``w`` (in points) decides which wiggles count; every i - w and i + w must exist. A
    chord of length 0 counts as no turn.
    """
    a = p[at] - p[at - w]
    b = p[at + w] - p[at]
    na, nb = np.hypot(*a.T), np.hypot(*b.T)
    ok = (na > 0) & (nb > 0)
    cos = np.ones(len(at))
    cos[ok] = (a[ok] * b[ok]).sum(1) / (na[ok] * nb[ok])
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def simplify(points, tolerance):
    """Douglas-Peucker simplification: the points that keep a polyline within ``tolerance``.

    Every point ends up within ``tolerance`` of the simplified polyline (distances to its
    segments). ``skimage.measure.approximate_polygon`` does the same job, but importing it
    costs 0.6-1.3 s (it pulls in scipy.signal and scipy.stats) on every run of the command.
    """
    p = np.asarray(points, float)
    n = len(p)
    if n < 3:
        return p.copy()
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = p[a + 1:b]
        ab = p[b] - p[a]
        L = np.hypot(*ab)
        rel = seg - p[a]
        t = np.clip(rel @ ab / (L * L), 0, 1) if L > 0 else np.zeros(len(rel))
        d = np.hypot(*(rel - t[:, None] * ab).T)
        i = int(np.argmax(d))
        if d[i] > tolerance:
            m = a + 1 + i
            keep[m] = True
            stack += [(a, m), (m, b)]
    return p[keep]
