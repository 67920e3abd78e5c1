"""Point chains and polylines: the few measurements every stage takes of them.

Kept apart so that the edge, graph and line stages share one definition instead of each
keeping its own (and none reaching into another's internals). ``concat`` lays many chains end
to end with their bounds, so that a measurement of all of them is one array pass.
"""
from __future__ import annotations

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
