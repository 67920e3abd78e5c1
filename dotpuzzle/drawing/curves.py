"""Catmull-Rom splines (Catmull & Rom 1974) and their exact cubic Bezier form.

The line is drawn with centripetal Catmull-Rom splines by default (knot spacing
|P_i - P_(i-1)|^0.5, Yuksel et al. 2011), which pass through every control point and, unlike
the uniform kind of [CR74] (``spline_alpha`` 0, the paper's), neither cusp nor overshoot where
control points are unevenly spaced. Each span is a cubic,
converted exactly to a Bezier segment, which SVG, PDF and plotters draw natively.
"""
from __future__ import annotations

import numpy as np


def catmull_rom_point(p0, p1, p2, p3, s, alpha=0.5):
    """The Catmull-Rom span from p1 to p2 at s in [0, 1] (Barry-Goldman pyramid).

    ``s`` maps linearly onto the span's knot interval [t1, t2].
    """
    p = [np.asarray(q, float) for q in (p0, p1, p2, p3)]
    t = [0.0]
    for a, b in zip(p[:-1], p[1:]):
        t.append(t[-1] + max(np.linalg.norm(b - a), 1e-12) ** alpha)
    tt = t[1] + (t[2] - t[1]) * np.asarray(s, float)[..., None]

    def lerp(a, b, ta, tb):
        return (tb - tt) / (tb - ta) * a + (tt - ta) / (tb - ta) * b

    a1 = lerp(p[0], p[1], t[0], t[1])
    a2 = lerp(p[1], p[2], t[1], t[2])
    a3 = lerp(p[2], p[3], t[2], t[3])
    b1 = lerp(a1, a2, t[0], t[2])
    b2 = lerp(a2, a3, t[1], t[3])
    return lerp(b1, b2, t[1], t[2])


def catmull_rom_bezier(points, alpha=0.5, start_tangent=None, end_tangent=None, straight=None):
    """Cubic Bezier segments of the Catmull-Rom spline through ``points``.

    Parameters
    ----------
    points : ndarray, shape (k, 2)
        Control points; the spline passes through each (consecutive duplicates are dropped).
    alpha : float
        0 uniform, 0.5 centripetal, 1 chordal.
    start_tangent, end_tangent : array_like (2,), optional
        Directions the curve should leave the first / reach the last point in. Without them
        the end spans use a mirrored phantom point.
    straight : ndarray of bool, shape (k - 1,), optional
        Spans drawn as straight segments instead (a polyline inside the spline); the curved
        spans next to them still take their neighbours as Catmull-Rom control points.

    Returns
    -------
    ndarray, shape (k - 1, 4, 2)
        Segment i runs from points[i] to points[i + 1].
    """
    p = np.asarray(points, float)
    if len(p) > 1:
        keep = np.ones(len(p), bool)
        keep[1:] = np.any(np.abs(np.diff(p, axis=0)) > 1e-9, axis=1)
        if straight is not None:
            # a kept point's span is that of the last of its run of duplicates
            idx = np.flatnonzero(keep)
            last = np.append(idx[1:] - 1, len(p) - 1)
            straight = np.append(np.asarray(straight, bool), False)[last][:-1]
        p = p[keep]
    if len(p) < 2:
        return np.zeros((0, 4, 2))

    def phantom(end, nxt, tangent):
        span = np.linalg.norm(nxt - end)
        if tangent is not None:
            tng = np.asarray(tangent, float)
            n = np.linalg.norm(tng)
            if n > 0:
                return end - tng / n * span
        return 2 * end - nxt

    first = phantom(p[0], p[1], start_tangent)
    last = phantom(p[-1], p[-2], None if end_tangent is None else -np.asarray(end_tangent, float))
    q = np.vstack([first, p, last])
    p0, p1, p2, p3 = q[:-3], q[1:-2], q[2:-1], q[3:]
    d1 = np.maximum(np.linalg.norm(p1 - p0, axis=1), 1e-12) ** alpha
    d2 = np.maximum(np.linalg.norm(p2 - p1, axis=1), 1e-12) ** alpha
    d3 = np.maximum(np.linalg.norm(p3 - p2, axis=1), 1e-12) ** alpha
    d1, d2, d3 = d1[:, None], d2[:, None], d3[:, None]
    b1 = (d1 ** 2 * p2 - d2 ** 2 * p0 + (2 * d1 ** 2 + 3 * d1 * d2 + d2 ** 2) * p1) \
        / (3 * d1 * (d1 + d2))
    b2 = (d3 ** 2 * p1 - d2 ** 2 * p3 + (2 * d3 ** 2 + 3 * d3 * d2 + d2 ** 2) * p2) \
        / (3 * d3 * (d3 + d2))
    if straight is not None and np.any(straight):
        s = np.asarray(straight, bool)
        b1[s] = p1[s] + (p2[s] - p1[s]) / 3
        b2[s] = p1[s] + 2 * (p2[s] - p1[s]) / 3
    return np.stack([p1, b1, b2, p2], axis=1)


def bezier_point(seg, s):
    """Points of cubic Bezier segments (..., 4, 2) at s in [0, 1]."""
    s = np.asarray(s, float)[..., None]
    b0, b1, b2, b3 = seg[..., 0, :], seg[..., 1, :], seg[..., 2, :], seg[..., 3, :]
    u = 1 - s
    return u ** 3 * b0 + 3 * u * u * s * b1 + 3 * u * s * s * b2 + s ** 3 * b3


def flatten(beziers, step=1.0):
    """A polyline through cubic Bezier segments, consecutive points at most ``step`` apart.

    A cubic's speed never exceeds 3 times its longest control leg (the hodograph's convex
    hull), so that many samples per unit of parameter keep every step within ``step``.
    """
    bz = np.asarray(beziers, float)
    if len(bz) == 0:
        return np.zeros((0, 2))
    speed = 3 * np.linalg.norm(np.diff(bz, axis=1), axis=2).max(axis=1)
    counts = np.maximum(1, np.ceil(speed / step).astype(int))
    # every sample of every segment at once: segment index and parameter s in (0, 1]
    seg = np.repeat(np.arange(len(bz)), counts)
    first = np.cumsum(counts) - counts
    s = (np.arange(counts.sum()) - np.repeat(first, counts) + 1) / np.repeat(counts, counts)
    pts = bezier_point(bz[seg], s)
    return np.vstack([bz[0, :1, :], pts])
