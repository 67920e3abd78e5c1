"""Minimum s-t cut by the Boykov-Kolmogorov algorithm, compiled (``_maxflow.pyx``, Cython).

Y. Boykov, V. Kolmogorov, "An experimental comparison of min-cut/max-flow algorithms for
energy minimization in vision", IEEE TPAMI 26(9), 2004. Two search trees grow from the
source and the sink over arcs with residual capacity (growth); when they touch, flow is
pushed along the path found (augmentation); nodes whose arc to their parent saturated look
for a new parent in their tree, or leave it (adoption). The trees are kept from one path to
the next, which is what makes the algorithm fast on the short-path graphs of images.

Why our own: PyMaxflow, the usual binding of Kolmogorov's code, is GPL (this project is MIT),
and scipy's :func:`~scipy.sparse.csgraph.maximum_flow` (Dinic) takes 40-120 ms on a ring of
a few thousand pixels. Our earlier push-relabel (Goldberg & Tarjan) took 85-225 ms on the
full 8-connected grid of a 320 px image with GrabCut's costs, 2-4 times this one.

Capacities are integers, so that the flow is exact. The kernels (``_maxflow.pyx``, Cython) are
built with the package: numba took 3-3.6 s to compile them on every first run, for a cut that
runs in milliseconds. Node states there: ``parent`` is an arc index, or ``FREE`` (in no tree),
``TERMINAL`` (a root, linked to its terminal), ``ORPHAN``.
"""
from __future__ import annotations

import numpy as np
from ._maxflow import build, max_flow



def arcs(n: int, i: np.ndarray, j: np.ndarray, w: np.ndarray):
    """The residual graph of undirected edges, for :func:`min_cut_arcs` (built once, cut
    with several terminal capacities, as GrabCut's iterations do).

    Parameters
    ----------
    n : int
        Nodes 0..n-1.
    i, j, w : ndarray of int64, shape (m,)
        Undirected edges and their capacities (>= 0).
    """
    i, j, w = (np.ascontiguousarray(a, np.int64) for a in (i, j, w))
    return build(n, i, j, w)


def min_cut_arcs(graph, t_src: np.ndarray, t_snk: np.ndarray) -> np.ndarray:
    """The source side of a minimum s-t cut of :func:`arcs`'s ``graph`` (left unchanged)
    with these terminal capacities (int64, shape (n,)): True on the source side."""
    start, head, cap, rev = graph
    # what both terminal arcs of a node carry cancels: only the difference is residual
    tr = np.asarray(t_src, np.int64) - np.asarray(t_snk, np.int64)
    return max_flow(start, head, cap.copy(), rev, tr)


def min_cut_nodes(n: int, i: np.ndarray, j: np.ndarray, w: np.ndarray, t_src: np.ndarray,
                  t_snk: np.ndarray) -> np.ndarray:
    """The source side of a minimum s-t cut.

    Parameters
    ----------
    n : int
        Nodes 0..n-1.
    i, j, w : ndarray of int64, shape (m,)
        Undirected edges and their capacities (>= 0).
    t_src, t_snk : ndarray of int64, shape (n,)
        Capacities of the arcs source -> node and node -> sink.

    Returns
    -------
    ndarray of bool, shape (n,)
        True on the source side.
    """
    return min_cut_arcs(arcs(n, i, j, w), t_src, t_snk)
