"""Thinned edge maps into ordered pixel chains.

The pixels of a one-pixel-wide skeleton are linked to their 8-neighbours, leaving out a
diagonal link where the two pixels already touch through a common 4-neighbour (so a staircase
is a chain, not a run of false junctions). Chains run between *nodes*, the pixels with other
than two links (ends and junctions); what is left are closed loops. Every skeleton pixel lies
on a chain, in order; a junction pixel ends each chain that meets it.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..polyline import length

_DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)


@njit(cache=True, nogil=True)
def _links(skel, dy, dx, links):
    # links (zeros, uint8) comes from the caller: an array made in a kernel costs numba a
    # compilation per dtype and shape on the first run; bit k: linked to neighbour k
    h, w = skel.shape
    for y in range(h):
        for x in range(w):
            if not skel[y, x]:
                continue
            m = 0
            for k in range(8):
                yy = y + dy[k]
                xx = x + dx[k]
                if yy < 0 or xx < 0 or yy >= h or xx >= w or not skel[yy, xx]:
                    continue
                if dy[k] != 0 and dx[k] != 0 and (skel[yy, x] or skel[y, xx]):
                    continue  # the diagonal is already joined through a 4-neighbour
                m |= 1 << k
            links[y, x] = m
    return links


@njit(cache=True, nogil=True)
def _popcount(m):
    c = 0
    while m:
        c += m & 1
        m >>= 1
    return c


@njit(cache=True, nogil=True)
def _trace(skel, links, dy, dx, deg, visited, out_y, out_x, starts, closed):
    """All chains into ``out_y``, ``out_x`` (pixels), ``starts`` (where each chain starts in
    them) and ``closed`` (which are loops); returns (pixels written, chains written). The
    caller makes the arrays (``deg`` and ``visited`` zeros of the image's shape)."""
    h, w = skel.shape
    for y in range(h):
        for x in range(w):
            deg[y, x] = _popcount(links[y, x])
    n_out, n_chain = _trace_from_nodes(skel, links, deg, visited, dy, dx, out_y, out_x, starts)
    # what is left are closed loops of two-link pixels
    n_out, n_chain = _trace_loops(skel, links, deg, visited, dy, dx, out_y, out_x, starts,
                                  closed, n_out, n_chain)
    starts[n_chain] = n_out
    return n_out, n_chain


@njit(cache=True, nogil=True, inline="always")
def _put(out_y, out_x, n_out, y, x):
    """Append pixel (y, x) to the output; returns the new count."""
    out_y[n_out] = y
    out_x[n_out] = x
    return n_out + 1


@njit(cache=True, nogil=True, inline="always")
def _next_pixel(links, cy, cx, py, px, dy, dx, visited, unvisited_only):
    """The first pixel linked to (cy, cx) other than (py, px) (and, if asked, not visited);
    (-1, -1) if none."""
    for j in range(8):
        if (links[cy, cx] >> j) & 1:
            qy = cy + dy[j]
            qx = cx + dx[j]
            if (qy != py or qx != px) and not (unvisited_only and visited[qy, qx]):
                return qy, qx
    return -1, -1


@njit(cache=True, nogil=True)
def _trace_from_nodes(skel, links, deg, visited, dy, dx, out_y, out_x, starts):
    """The chains that start at a node (a pixel with other than two links), each once; an
    isolated pixel is a chain of one. Returns (pixels written, chains written)."""
    h, w = skel.shape
    n_out = 0
    n_chain = 0
    for y in range(h):
        for x in range(w):
            if not skel[y, x] or deg[y, x] == 2:
                continue
            if deg[y, x] == 0:
                starts[n_chain] = n_out
                n_out = _put(out_y, out_x, n_out, y, x)
                n_chain += 1
                continue
            for k in range(8):
                if not (links[y, x] >> k) & 1:
                    continue
                cy = y + dy[k]
                cx = x + dx[k]
                if deg[cy, cx] != 2:
                    # two adjacent nodes: one chain of two pixels, traced from the first
                    if cy * w + cx < y * w + x:
                        continue
                elif visited[cy, cx]:
                    continue
                starts[n_chain] = n_out
                n_out = _follow_chain(links, deg, visited, y, x, cy, cx, dy, dx, out_y, out_x,
                                      n_out)
                n_chain += 1
    return n_out, n_chain


@njit(cache=True, nogil=True, inline="always")
def _follow_chain(links, deg, visited, y, x, cy, cx, dy, dx, out_y, out_x, n_out):
    """Write the chain from node (y, x) through its neighbour (cy, cx) to the next node."""
    n_out = _put(out_y, out_x, n_out, y, x)
    py, px = y, x
    while True:
        n_out = _put(out_y, out_x, n_out, cy, cx)
        if deg[cy, cx] != 2:
            break
        visited[cy, cx] = True
        ny, nx = _next_pixel(links, cy, cx, py, px, dy, dx, visited, False)
        py, px = cy, cx
        cy, cx = ny, nx
    return n_out


@njit(cache=True, nogil=True)
def _trace_loops(skel, links, deg, visited, dy, dx, out_y, out_x, starts, closed, n_out,
                 n_chain):
    """The closed loops among the two-link pixels no chain visited, each ending on its first
    pixel. Returns (pixels written, chains written) in all."""
    h, w = skel.shape
    for y in range(h):
        for x in range(w):
            if not skel[y, x] or deg[y, x] != 2 or visited[y, x]:
                continue
            starts[n_chain] = n_out
            closed[n_chain] = True
            py, px = -1, -1
            cy, cx = y, x
            while True:
                visited[cy, cx] = True
                n_out = _put(out_y, out_x, n_out, cy, cx)
                ny, nx = _next_pixel(links, cy, cx, py, px, dy, dx, visited, True)
                if ny < 0:
                    break
                py, px = cy, cx
                cy, cx = ny, nx
            # close the loop on its first pixel
            n_out = _put(out_y, out_x, n_out, y, x)
            n_chain += 1
    return n_out, n_chain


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
    skel = np.ascontiguousarray(skeleton, dtype=np.bool_)
    links = _links(skel, _DY, _DX, np.zeros(skel.shape, np.uint8))
    cap = 3 * int(np.count_nonzero(skel)) + 16
    ys, xs = np.empty(cap, np.int64), np.empty(cap, np.int64)
    starts, closed = np.empty(cap + 1, np.int64), np.zeros(cap, np.bool_)
    n_out, n_chain = _trace(skel, links, _DY, _DX, np.zeros(skel.shape, np.int64),
                            np.zeros(skel.shape, np.bool_), ys, xs, starts, closed)
    ys, xs, starts, closed = ys[:n_out], xs[:n_out], starts[:n_chain + 1], closed[:n_chain]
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
