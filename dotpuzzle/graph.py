"""Stage 3, graph: classified segments into one connected contour graph (paper 4.3).

1. Vertices at segment endpoints, merged when closer than ``merge_distance``, and at corners,
   where a segment turns by more than ``corner_angle`` (measured between chords of a few px).
2. V': every edge subdivided every ``h`` pixels. Delaunay triangulations T(V) and T(V') give
   candidate auxiliary edges weighted d (eq. 1) and alpha d (eq. 2); taken in ascending weight,
   a candidate becomes an auxiliary edge when its ends lie in different components.
3. Degree-one repair: candidates shorter than beta that leave a degree-one vertex within
   ``beta_angle`` of the continuation of its edge become auxiliary edges too.
4. Reduction: subdivision points that took no auxiliary edge are merged away again, so the
   edges of G run between original vertices and the subdivision points that anchor an
   auxiliary edge.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.spatial import Delaunay, QhullError, cKDTree

from .params import Params


@dataclass(frozen=True)
class Graph:
    """An undirected multigraph whose edges carry polylines.

    Attributes
    ----------
    points : ndarray, shape (V, 2)
        Vertex positions (x, y), working pixels.
    original : ndarray of bool, shape (V,)
        True for the vertices of V (endpoints, corners); False for subdivision points of V'.
    u, v : ndarray of int, shape (E,)
        Edge ends.
    polylines : tuple of ndarray, shape (k, 2)
        Each edge's course from ``points[u]`` to ``points[v]``.
    levels : ndarray of int, shape (E,)
        Detail level 1..n; 0 for auxiliary edges.
    aux : ndarray of bool, shape (E,)
    dup_of : ndarray of int, shape (E,)
        For a duplicate edge, the edge it copies; -1 otherwise.
    """

    points: np.ndarray
    original: np.ndarray
    u: np.ndarray
    v: np.ndarray
    polylines: tuple
    levels: np.ndarray
    aux: np.ndarray
    dup_of: np.ndarray
    debug: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_vertices(self) -> int:
        return len(self.points)

    @property
    def n_edges(self) -> int:
        return len(self.u)

    @cached_property
    def lengths(self) -> np.ndarray:
        """Arc length of every edge (computed once per graph)."""
        return np.array([_length(p) for p in self.polylines], dtype=float)

    @cached_property
    def end_directions(self) -> np.ndarray:
        """o at both ends of every edge, (E, 2, 2): unit vectors pointing away from the vertex,
        towards the polyline's point 8 px along (half-way on short edges)."""
        out = np.zeros((self.n_edges, 2, 2))
        for e, p in enumerate(self.polylines):
            p = np.asarray(p, float)
            if len(p) == 2:
                d = p[1] - p[0]
                n = np.hypot(*d)
                if n > 0:
                    out[e, 0], out[e, 1] = d / n, -d / n
                continue
            out[e, 0] = _direction(p, True, 8.0)
            out[e, 1] = _direction(p, False, 8.0)
        return out

    def degrees(self) -> np.ndarray:
        return (np.bincount(self.u, minlength=self.n_vertices)
                + np.bincount(self.v, minlength=self.n_vertices))

    def odd_vertices(self) -> np.ndarray:
        return np.flatnonzero(self.degrees() % 2 == 1)

    def with_edges(self, u, v, polylines, levels, aux, dup_of, keep=None) -> "Graph":
        """A copy with the edges ``keep`` (a mask, default all) plus the given new edges."""
        keep = np.ones(self.n_edges, bool) if keep is None else np.asarray(keep, bool)
        idx = np.flatnonzero(keep)
        return replace(
            self,
            u=np.concatenate([self.u[idx], np.asarray(u, np.int64)]).astype(np.int64),
            v=np.concatenate([self.v[idx], np.asarray(v, np.int64)]).astype(np.int64),
            polylines=tuple(self.polylines[i] for i in idx) + tuple(polylines),
            levels=np.concatenate([self.levels[idx], np.asarray(levels, np.int64)]).astype(np.int64),
            aux=np.concatenate([self.aux[idx], np.asarray(aux, bool)]).astype(bool),
            dup_of=np.concatenate([self.dup_of[idx], np.asarray(dup_of, np.int64)]).astype(np.int64),
        )


def _length(p) -> float:
    p = np.asarray(p, float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def _arclength(p):
    p = np.asarray(p, float)
    if len(p) < 2:
        return np.zeros(len(p))
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


class _UnionFind:
    def __init__(self, n):
        self.parent = np.arange(n)

    def find(self, a):
        parent = self.parent
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root

    def union(self, a, b) -> bool:
        ra, rb = self.find(a), self.find(b)
        if ra == rb:
            return False
        self.parent[max(ra, rb)] = min(ra, rb)
        return True


def corner_indices(points, tolerance=2.0, angle=60.0):
    """Indices of the interior points where a chain turns sharply (its curvature corners).

    The turn at point i is the angle between the chords from i - w to i and from i to i + w,
    with w = 2 tolerance + 1 px (a scale that ignores the pixel staircase); corners are its
    local maxima above ``angle`` degrees, at least w from the ends and from each other.
    """
    pts = np.asarray(points, float)
    w = max(2, int(round(2 * tolerance + 1)))
    if len(pts) < 2 * w + 1:
        return []
    a = pts[w:-w] - pts[:-2 * w]
    b = pts[2 * w:] - pts[w:-w]
    na, nb = np.hypot(*a.T), np.hypot(*b.T)
    ok = (na > 0) & (nb > 0)
    cos = np.ones(len(a))
    cos[ok] = (a[ok] * b[ok]).sum(1) / (na[ok] * nb[ok])
    turn = np.full(len(pts), -1.0)
    turn[w:-w] = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    cand = np.flatnonzero(turn > angle)
    out = []
    for i in cand[np.argsort(-turn[cand], kind="stable")]:
        if all(abs(i - j) > w for j in out):
            out.append(int(i))
    return sorted(out)


def _split_segments(segments, levels, closed, params):
    """Segments into pieces at corners; closed loops also at their start and far point."""
    pieces, piece_levels = [], []
    for seg, lev, is_closed in zip(segments, levels, closed):
        pts = np.asarray(seg, float)
        if len(pts) < 2:
            continue
        cuts = corner_indices(pts, params.corner_tolerance, params.corner_angle)
        if is_closed:
            if not cuts:
                # a loop needs two vertices to be a pair of edges rather than a self-loop
                far = int(np.argmax(np.hypot(*(pts - pts[0]).T)))
                cuts = [far] if 0 < far < len(pts) - 1 else [len(pts) // 2]
        bounds = [0] + sorted(set(cuts)) + [len(pts) - 1]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b > a:
                pieces.append(pts[a:b + 1])
                piece_levels.append(int(lev))
    return pieces, piece_levels


def _merge_ends(pieces, distance):
    """Vertex ids of the two ends of every piece, ends closer than ``distance`` merged."""
    ends = np.array([[p[0], p[-1]] for p in pieces], float).reshape(-1, 2)
    uf = _UnionFind(len(ends))
    # the same pixel is always the same vertex; nearby ones merge when asked
    pairs = cKDTree(ends).query_pairs(max(distance, 1e-9), output_type="ndarray")
    for a, b in pairs:
        uf.union(a, b)
    roots = np.array([uf.find(i) for i in range(len(ends))])
    uniq, vid = np.unique(roots, return_inverse=True)
    pos = np.zeros((len(uniq), 2))
    np.add.at(pos, vid, ends)
    pos /= np.bincount(vid, minlength=len(uniq))[:, None]
    return vid.reshape(-1, 2), pos


def _delaunay_edges(xy):
    """Unique undirected edges of the Delaunay triangulation of the points ``xy``.

    Duplicate points are joined to their first copy with a zero-length edge; fewer than three
    distinct points, or collinear ones, give the chain of points sorted along their line.
    """
    xy = np.asarray(xy, float)
    n = len(xy)
    if n < 2:
        return np.zeros((0, 2), np.int64)
    uniq, first, inv = np.unique(np.round(xy, 6), axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    extra = [(first[inv[i]], i) for i in range(n) if first[inv[i]] != i]
    pairs = np.zeros((0, 2), np.int64)
    if len(uniq) >= 3:
        try:
            tri = Delaunay(uniq)
            s = tri.simplices
            e = np.vstack([s[:, [0, 1]], s[:, [1, 2]], s[:, [0, 2]]])
            e.sort(axis=1)
            pairs = np.unique(e, axis=0)
        except QhullError:
            pairs = None
    if len(uniq) < 3 or pairs is None:
        if len(uniq) >= 2:
            c = uniq - uniq.mean(axis=0)
            axis = np.linalg.svd(c, full_matrices=False)[2][0]
            order = np.argsort(c @ axis, kind="stable")
            pairs = np.stack([order[:-1], order[1:]], axis=1)
        else:
            pairs = np.zeros((0, 2), np.int64)
    out = first[pairs] if len(pairs) else np.zeros((0, 2), np.int64)
    if extra:
        out = np.vstack([out, np.array(extra, np.int64)])
    return out.astype(np.int64)


def _direction(poly, from_start=True, reach=6.0):
    """Unit direction from one end of a polyline into it, measured ``reach`` px along."""
    p = poly if from_start else poly[::-1]
    s = _arclength(p)
    k = int(np.searchsorted(s, min(reach, s[-1] * 0.5)))
    k = min(max(k, 1), len(p) - 1)
    d = p[k] - p[0]
    n = np.hypot(*d)
    if n == 0:
        d = p[-1] - p[0]
        n = np.hypot(*d)
    return d / n if n > 0 else np.zeros(2)


def build_graph(segments, levels, closed=None, params: Params = Params(),
                timings=None) -> Graph:
    """The connected contour graph G of section 4.3.

    Parameters
    ----------
    segments : sequence of ndarray, shape (k, 2)
        Ordered (x, y) chains (working pixels).
    levels : sequence of int
        Detail level of each segment.
    closed : sequence of bool, optional
        Which segments are closed loops (their last point repeats the first).
    params : Params
    timings : Timings, optional
        Adds Table 1's ``graph`` (vertices), ``delaunay`` (triangulations and auxiliary edges)
        and ``merging`` (the reduction).

    Returns
    -------
    Graph
        Connected whenever there is at least one segment; with none, an empty graph.
    """
    from .timing import Timings
    t = timings if timings is not None else Timings()
    t0 = time.perf_counter()
    segments = [np.asarray(s, float) for s in segments]
    closed = np.zeros(len(segments), bool) if closed is None else np.asarray(closed, bool)
    pieces, piece_levels = _split_segments(segments, levels, closed, params)
    empty = Graph(points=np.zeros((0, 2)), original=np.zeros(0, bool), u=np.zeros(0, np.int64),
                  v=np.zeros(0, np.int64), polylines=(), levels=np.zeros(0, np.int64),
                  aux=np.zeros(0, bool), dup_of=np.zeros(0, np.int64))
    if not pieces:
        return empty
    ends, vpos = _merge_ends(pieces, params.merge_distance)

    # pieces whose ends merged: drop short ones, split long ones (no self-loops)
    base_poly, base_uv, base_lev = [], [], []
    vpos = list(map(np.asarray, vpos))
    for poly, (a, b), lev in zip(pieces, ends, piece_levels):
        poly = poly.copy()
        poly[0], poly[-1] = vpos[a], vpos[b]
        if a == b:
            if _length(poly) < 3 * max(params.merge_distance, 1.0) or len(poly) < 3:
                continue
            s = _arclength(poly)
            mid = int(np.clip(np.searchsorted(s, s[-1] / 2), 1, len(poly) - 2))
            vpos.append(poly[mid].copy())
            m = len(vpos) - 1
            base_poly += [poly[:mid + 1], poly[mid:]]
            base_uv += [(a, m), (m, b)]
            base_lev += [lev, lev]
        else:
            base_poly.append(poly)
            base_uv.append((a, b))
            base_lev.append(lev)
    if not base_poly:
        return empty
    vpos = np.array(vpos, float)
    nv = len(vpos)
    base_uv = np.array(base_uv, np.int64)
    deg = np.bincount(base_uv.ravel(), minlength=nv)
    used_vertex = deg > 0

    t1 = time.perf_counter()
    t["graph"] = t.get("graph", 0.0) + t1 - t0
    # V': subdivision points every h along each base edge
    sub_piece, sub_index, sub_xy = [], [], []
    for e, poly in enumerate(base_poly):
        s = _arclength(poly)
        marks = np.arange(params.h, s[-1] - 0.5 * params.h + 1e-9, params.h)
        idx = np.unique(np.clip(np.searchsorted(s, marks), 1, len(poly) - 2)) if len(poly) > 2 \
            else np.zeros(0, np.int64)
        for i in idx:
            sub_piece.append(e)
            sub_index.append(int(i))
            sub_xy.append(poly[i])
    sub_piece = np.array(sub_piece, np.int64)
    sub_index = np.array(sub_index, np.int64)
    sub_xy = np.array(sub_xy, float).reshape(-1, 2)
    vids = np.flatnonzero(used_vertex)
    all_xy = np.vstack([vpos[vids], sub_xy])          # V' = V + subdivision points
    n_v = len(vids)

    def owner(k):  # a V' index -> a vertex of V in the same component
        return vids[k] if k < n_v else base_uv[sub_piece[k - n_v], 0]

    uf = _UnionFind(nv)
    for a, b in base_uv:
        uf.union(a, b)

    # candidates: T(V) weighted d (eq. 1), T(V') weighted alpha d (eq. 2)
    tv = _delaunay_edges(vpos[vids])
    tvp = _delaunay_edges(all_xy)
    cand = np.vstack([tv, tvp])
    d = np.hypot(*(all_xy[cand[:, 0]] - all_xy[cand[:, 1]]).T)
    w = np.concatenate([d[:len(tv)], params.alpha * d[len(tv):]])
    order = np.argsort(w, kind="stable")
    aux_pairs = []
    n_comp = len({uf.find(a) for a in vids})
    for k in order:
        if n_comp == 1:
            break
        a, b = cand[k]
        if uf.union(owner(a), owner(b)):
            aux_pairs.append((a, b))
            n_comp -= 1

    # degree-one repair: continue dead ends towards nearby contours
    deg_p = np.concatenate([deg[vids], np.full(len(sub_xy), 2)])
    for a, b in aux_pairs:
        deg_p[a] += 1
        deg_p[b] += 1
    incident = {}
    for e, (a, b) in enumerate(base_uv):
        incident.setdefault(a, []).append((e, True))
        incident.setdefault(b, []).append((e, False))
    cos_lim = math.cos(math.radians(params.beta_angle))
    have = {tuple(sorted(p)) for p in aux_pairs}
    for k in np.argsort(d, kind="stable"):
        if d[k] >= params.beta:
            break
        for a, b in (cand[k], cand[k][::-1]):
            if a >= n_v or deg_p[a] != 1:
                continue
            e, at_start = incident[vids[a]][0]
            b_piece = sub_piece[b - n_v] if b >= n_v else -1
            if b_piece == e or (b < n_v and vids[b] in base_uv[e]):
                continue
            if tuple(sorted((a, b))) in have or d[k] == 0:
                continue
            into = _direction(base_poly[e], at_start)
            go = (all_xy[b] - all_xy[a]) / d[k]
            if go @ (-into) >= cos_lim:
                aux_pairs.append((a, b))
                have.add(tuple(sorted((a, b))))
                deg_p[a] += 1
                deg_p[b] += 1
                break

    t2 = time.perf_counter()
    t["delaunay"] = t.get("delaunay", 0.0) + t2 - t1
    # reduction: only subdivision points that anchor an auxiliary edge stay vertices
    anchors = sorted({k for pair in aux_pairs for k in pair if k >= n_v})
    points = list(vpos)
    original = [True] * nv
    sub_vertex = {}
    for k in anchors:
        sub_vertex[k] = len(points)
        points.append(sub_xy[k - n_v])
        original.append(False)
    cuts = {}
    for k in anchors:
        cuts.setdefault(sub_piece[k - n_v], []).append((sub_index[k - n_v], sub_vertex[k]))
    u, v, polys, levs = [], [], [], []
    for e, poly in enumerate(base_poly):
        marks = sorted(cuts.get(e, []))
        idx = [0] + [m[0] for m in marks] + [len(poly) - 1]
        ids = [base_uv[e, 0]] + [m[1] for m in marks] + [base_uv[e, 1]]
        for (i0, i1), (a, b) in zip(zip(idx[:-1], idx[1:]), zip(ids[:-1], ids[1:])):
            u.append(a)
            v.append(b)
            polys.append(poly[i0:i1 + 1])
            levs.append(base_lev[e])
    aux_flags = [False] * len(u)
    for a, b in aux_pairs:
        va = vids[a] if a < n_v else sub_vertex[a]
        vb = vids[b] if b < n_v else sub_vertex[b]
        u.append(va)
        v.append(vb)
        polys.append(np.array([points[va], points[vb]], float))
        levs.append(0)
        aux_flags.append(True)
    points = np.array(points, float)
    # vertices whose pieces were all dropped go, and the rest are numbered afresh
    u, v = np.array(u, np.int64), np.array(v, np.int64)
    live = np.zeros(len(points), bool)
    live[u] = live[v] = True
    renum = np.cumsum(live) - 1
    debug = {
        "vertices_V": vpos[vids],
        "subdivision": sub_xy,
        "T_V": vpos[vids][tv] if len(tv) else np.zeros((0, 2, 2)),
        "T_Vp": all_xy[tvp] if len(tvp) else np.zeros((0, 2, 2)),
    }
    t["merging"] = t.get("merging", 0.0) + time.perf_counter() - t2
    return Graph(points=points[live], original=np.array(original, bool)[live], u=renum[u],
                 v=renum[v], polylines=tuple(polys), levels=np.array(levs, np.int64),
                 aux=np.array(aux_flags, bool), dup_of=np.full(len(u), -1, np.int64),
                 debug=debug)


def graph_from_edges(edges, params: Params = Params(), timings=None) -> Graph:
    """:func:`build_graph` of an :class:`~dotpuzzle.edges.Edges` result."""
    return build_graph(edges.segments, edges.levels, edges.closed, params, timings)
