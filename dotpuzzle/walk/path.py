"""Stage 4, path: the contour graph into one Eulerian path (paper 5).

Custom endpoints (5.3) snap to the nearest point of the graph, splitting an edge where a point
on it is nearer than any vertex; then the graph is semi-Eulerized (:mod:`.eulerize`) with the
fictitious edge (p, q) and walked (:mod:`.fleury`). Without custom endpoints the matching
chooses the two ends that leave the least to retrace, the upper one becoming the start.
"""
from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .eulerize import Eulerized, semi_eulerize
from .fleury import Walk, eulerian_path
from .graph import Graph
from ..params import Params
from ..timing import Timings


@dataclass(frozen=True)
class EulerPath:
    """The path stage's result: the semi-Eulerized graph, its Eulerian walk and their figures.

    Attributes
    ----------
    graph : Graph
        The semi-Eulerized graph (duplicates and direct auxiliary edges added).
    walk : Walk
        The Eulerian path over ``graph``: every edge once, from ``walk.start`` to ``walk.end``.
    eulerized : Eulerized
        How ``graph`` was made.
    stats : dict
        Counts and lengths for the report (odd vertices, duplicate and auxiliary edges, ...).
    """

    graph: Graph
    walk: Walk
    eulerized: Eulerized
    stats: dict


def snap_point(graph: Graph, xy, tolerance=1.5):
    """The vertex at the point of ``graph`` nearest ``xy``, splitting an edge if need be.

    Returns
    -------
    graph : Graph
        ``graph`` itself, or a copy with one edge split in two at the new vertex.
    vertex : int
    """
    xy = np.asarray(xy, float)
    dv = np.hypot(*(graph.points - xy).T)
    best_v = int(np.argmin(dv))
    pts = np.vstack(graph.polylines)
    owner = np.concatenate([np.full(len(p), e) for e, p in enumerate(graph.polylines)])
    index = np.concatenate([np.arange(len(p)) for p in graph.polylines])
    d, k = cKDTree(pts).query(xy)
    e, i = int(owner[k]), int(index[k])
    poly = graph.polylines[e]
    if dv[best_v] <= d + tolerance or i == 0 or i == len(poly) - 1 or graph.aux[e]:
        return graph, best_v
    new_v = graph.n_vertices
    g = Graph(points=np.vstack([graph.points, poly[i]]), original=np.append(graph.original, True),
              u=graph.u, v=graph.v, polylines=graph.polylines, levels=graph.levels,
              aux=graph.aux, dup_of=graph.dup_of, debug=graph.debug)
    keep = np.ones(graph.n_edges, bool)
    keep[e] = False
    g = g.with_edges(u=[graph.u[e], new_v], v=[new_v, graph.v[e]],
                     polylines=[poly[:i + 1], poly[i:]], levels=[graph.levels[e]] * 2,
                     aux=[False, False], dup_of=[-1, -1], keep=keep)
    return g, new_v


def find_path(graph: Graph, params: Params = Params(), start=None, end=None,
              timings: Timings | None = None) -> EulerPath:
    """Semi-Eulerize ``graph`` and find its Eulerian path.

    Parameters
    ----------
    graph : Graph
        Connected (as :func:`~dotpuzzle.walk.graph.build_graph` makes it).
    params : Params
    start, end : (x, y), optional
        Custom endpoints in working pixels; both or neither.
    timings : Timings, optional
        Adds ``eulerization`` and ``fleury``.
    """
    t = timings if timings is not None else Timings()
    p = q = None
    if start is not None and end is not None and graph.n_edges:
        graph, p = snap_point(graph, start)
        graph, q = snap_point(graph, end)
    with t("eulerization"):
        eu = semi_eulerize(graph, params, p, q)
    with t("fleury"):
        walk = eulerian_path(eu.graph, eu.start, eu.end, params.path_search)
    g = eu.graph
    lengths = g.lengths
    stats = {
        "odd_vertices": eu.odd_vertices,
        "graph_edges": int(graph.n_edges),
        "graph_vertices": int(graph.n_vertices),
        "duplicate_edges": int(np.sum(g.dup_of >= 0)),
        "auxiliary_edges": int(np.sum(g.aux)),
        # fsum: exact, so the sums do not depend on the edges' order either
        "auxiliary_length": math.fsum(lengths[g.aux]),
        "walk_length": math.fsum(lengths),
        "walk_retraced_length": math.fsum(lengths[g.dup_of >= 0]),
        "removed_edges": eu.removed_edges,
    }
    return EulerPath(graph=g, walk=walk, eulerized=eu, stats=stats)
