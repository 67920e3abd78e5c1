"""Thinned edge maps into ordered pixel chains.

The pixels of a one-pixel-wide skeleton are linked to their 8-neighbours, leaving out a
diagonal link where the two pixels already touch through a common 4-neighbour (so a staircase
is a chain, not a run of false junctions). Chains run between *nodes*, the pixels with other
than two links (ends and junctions); what is left are closed loops. Every skeleton pixel lies
on a chain, in order; a junction pixel ends each chain that meets it. The tracing is compiled
with the package (``_chains.pyx``, Cython): numba took 3-4 s to compile it on a first run.
"""
from __future__ import annotations

import numpy as np

from ..polyline import length
from ._chains import links, trace


def trace_chains(skeleton):
    """Ordered pixel chains of a one-pixel-wide skeleton.

    Parameters
    ----------
    skeleton : ndarray of bool, shape (H, W)

    Returns
    -------
    chains : list of ndarray of int, shape (k, 2)
        (x, y) pixel coordinates in order. A closed loop repeats its first pixel at the end.
    closed : ndarray of bool
        Which chains are closed loops.
    """
    skel = np.ascontiguousarray(skeleton, dtype=np.bool_).view(np.uint8)
    ys, xs, starts, closed = trace(skel, links(skel))
    xy = np.stack([xs, ys], axis=1)
    chains = [xy[starts[i]:starts[i + 1]] for i in range(len(starts) - 1)]
    return chains, closed


def prune_and_join(chains, closed, min_length):
    """Drop specks and spurs shorter than ``min_length`` and join chains that meet alone.

    A chain is a spur or speck when it is short and has a free end (a pixel no other chain
    shares); short chains between two junctions are kept, they connect. Where, after that, a
    junction pixel ends exactly two chains, the two are joined into one.

    Returns
    -------
    chains : list of ndarray, shape (k, 2)
    closed : ndarray of bool
    """
    chains = [np.asarray(c) for c in chains]
    closed = list(np.asarray(closed, dtype=bool))
    chains, closed = _drop_spurs(chains, closed, min_length)
    chains, closed = _join_pairs(chains, closed)
    return chains, np.array(closed, dtype=bool)


def _ends_count(chains, closed):
    """How many open chains end at each pixel (x, y)."""
    count = {}
    for c, is_closed in zip(chains, closed):
        if is_closed:
            continue
        for p in (tuple(c[0]), tuple(c[-1])):
            count[p] = count.get(p, 0) + 1
    return count


def _drop_spurs(chains, closed, min_length):
    """The chains without the short ones that are closed, a point, or have a free end."""
    count = _ends_count(chains, closed)
    keep_c, keep_cl = [], []
    for c, is_closed in zip(chains, closed):
        if length(c) < min_length:
            if is_closed or len(c) < 2:
                continue
            if count[tuple(c[0])] == 1 or count[tuple(c[-1])] == 1:
                continue
        keep_c.append(c)
        keep_cl.append(is_closed)
    return keep_c, keep_cl


def _join_pairs(chains, closed):
    """Join pairs of chains meeting at a pixel that no other chain touches (a join that
    closes a chain makes it a loop)."""
    count = _ends_count(chains, closed)
    at = {}
    for i, (c, is_closed) in enumerate(zip(chains, closed)):
        if not is_closed:
            for p in {tuple(c[0]), tuple(c[-1])}:
                at.setdefault(p, []).append(i)
    alive = [True] * len(chains)
    for p, ids in at.items():
        ids = [i for i in ids if alive[i]]
        if count.get(p) != 2 or len(ids) != 2:
            continue
        i, j = ids
        a, b = chains[i], chains[j]
        if i == j:
            continue
        if tuple(a[-1]) != p:
            a = a[::-1]
        if tuple(b[0]) != p:
            b = b[::-1]
        merged = np.vstack([a, b[1:]])
        # the far ends' entries now point to the merged chain
        chains[i] = merged
        alive[j] = False
        for q in (tuple(merged[0]), tuple(merged[-1])):
            at[q] = [i if k == j else k for k in at.get(q, [])]
        if tuple(merged[0]) == tuple(merged[-1]):
            closed[i] = True
    chains = [c for c, a in zip(chains, alive) if a]
    closed = [c for c, a in zip(closed, alive) if a]
    return chains, closed
