"""Semi-Eulerization (paper 5.1): make every degree even but (at most) the two path ends.

Two methods, chosen by ``Params.eulerize``:

``greedy``
    The paper's: the complete graph G_o on the odd vertices, weighted by shortest-path length
    l(u, v), taken in ascending order; a pair is joined by a direct auxiliary edge when
    l > kappa d and d < epsilon (d the straight distance), otherwise the edges of its current
    shortest path are duplicated, or un-duplicated where a duplicate exists (a duplicate weighs
    minus its original, so paths tend to run over earlier duplicates and cancel them).
``matching``
    Optimal: a minimum-weight perfect matching of the odd vertices (the Chinese-postman
    T-join), each pair costing its shortest-path length, or d where the same kappa/epsilon
    rule allows a direct edge. Candidates are each odd vertex's ``matching_k`` nearest odd
    vertices by path length plus its straight-line neighbours within epsilon; two virtual
    vertices joined to every odd vertex at zero cost leave the two cheapest ends unmatched.

Both finish the same way: duplicated auxiliary edges and duplicated edges shorter than
``short_duplicate`` are dropped with their duplicates wherever the graph stays connected.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
import rustworkx as rx
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from .graph import Graph
from ..params import Params

_CHUNK = 256  # Dijkstra sources per call: bounds memory at CHUNK x V


@dataclass(frozen=True)
class Eulerized:
    """A semi-Eulerian graph and how it was made.

    Attributes
    ----------
    graph : Graph
        Every degree even except those of ``start`` and ``end`` (all even when they coincide).
    start, end : int
        The vertices the path must start and end at.
    odd_vertices : int
        Odd vertices of the input graph (before Eulerization).
    removed_edges : int
        Edges dropped with their duplicates by the final clean-up.
    """

    graph: Graph
    start: int
    end: int
    odd_vertices: int
    removed_edges: int


class UnionFind:
    """Disjoint sets of 0..n-1; a set's root is its least member."""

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


def _lightest_per_pair(a, b, w, *more):
    """Of the entries with the same (a, b), the one of least ``w`` (the first of equals);
    ``a, b, w, *more`` filtered alike and sorted by (a, b)."""
    order = np.lexsort((w, b, a))
    a, b, w, *more = (x[order] for x in (a, b, w, *more))
    first = np.ones(len(a), bool)
    first[1:] = (a[1:] != a[:-1]) | (b[1:] != b[:-1])
    return [x[first] for x in (a, b, w, *more)]


def _csr(graph: Graph, weights):
    """Symmetric sparse adjacency keeping the lightest of parallel edges, and its edge ids."""
    n = graph.n_vertices
    a = np.concatenate([graph.u, graph.v])
    b = np.concatenate([graph.v, graph.u])
    w = np.concatenate([weights, weights])
    eid = np.concatenate([np.arange(graph.n_edges)] * 2)
    keep = a != b
    a, b, w, eid = _lightest_per_pair(a[keep], b[keep], w[keep], eid[keep])
    # csgraph treats explicit zeros as missing edges: lift zero lengths a little
    m = csr_matrix((np.maximum(w, 1e-9), (a, b)), shape=(n, n))
    edge_of = {(int(x), int(y)): int(e) for x, y, e in zip(a, b, eid)}
    return m, edge_of


def _path_edges(pred_row, source, target, edge_of):
    out = []
    v = target
    while v != source:
        p = pred_row[v]
        if p < 0:
            raise RuntimeError("no path between matched vertices")
        out.append(edge_of[(int(p), int(v))])
        v = p
    return out


def _match(graph, m, odd, params, free_ends):
    """Pairs of odd vertices, and for each whether a direct edge joins it, by the matching.

    ``m`` is the graph's adjacency from :func:`_csr`.

    Returns
    -------
    pairs : list of (int, int, bool)
        Matched vertices and whether a direct edge joins them (else their shortest path).
    ends : list of int
        The vertices left for the path's ends (with ``free_ends``).
    preds : dict
        Shortest-path predecessor row of each odd vertex, where they were kept.
    """
    n = len(odd)
    i, j, l_ij, preds = _candidate_partners(graph, m, odd, params)
    xy = graph.points[odd]
    d_ij = np.hypot(*(xy[i] - xy[j]).T)
    direct = (d_ij < params.epsilon) & (l_ij > params.kappa * d_ij)
    cost = np.where(direct, d_ij, l_ij)
    a, b = np.minimum(i, j), np.maximum(i, j)
    ok = np.isfinite(cost) & (a != b)
    # one candidate per pair, the cheaper
    a, b, cost, direct = _lightest_per_pair(a[ok], b[ok], cost[ok], direct[ok])
    is_direct = {(int(x), int(y)): bool(z) for x, y, z in zip(a, b, direct)}
    pairs, ends, matched = [], [], set()
    # rustworkx gives the matching as a set, in an order (and each pair's way round) that
    # changes from call to call: sorted, the edges are added in one order every time
    matching = _max_weight_matching(n, a, b, cost, free_ends)
    for x, y in sorted((min(p), max(p)) for p in matching):
        matched |= {x, y}
        if y >= n:
            ends.append(int(odd[x]))
            continue
        pairs.append((int(odd[x]), int(odd[y]), is_direct[(x, y)]))
    # a sparse candidate graph may lack a perfect matching: pair the rest nearest-first
    rest = [x for x in range(n) if x not in matched]
    if free_ends and len(ends) < 2:
        while len(ends) < 2 and rest:
            ends.append(int(odd[rest.pop()]))
    if rest:
        pairs += _pair_nearest_first(m, odd[rest])
    return pairs, ends, preds


def _candidate_partners(graph, m, odd, params):
    """Candidate pairs (i, j) of indices into ``odd`` with their path lengths l_ij: each odd
    vertex's ``matching_k`` nearest by path length and its straight-line neighbours within
    epsilon. Also the predecessor rows of the searches, when they are small enough to keep."""
    n = len(odd)
    k = min(params.matching_k, n - 1)
    near = cKDTree(graph.points[odd]).query_pairs(params.epsilon, output_type="ndarray") \
        if n > 1 else np.zeros((0, 2), np.int64)
    ii, jj, ll = [], [], []
    # keep the predecessor rows when they are small, for tracing the matched pairs' paths
    keep_pred = n * graph.n_vertices <= 20_000_000
    preds = {}
    for c0 in range(0, n, _CHUNK):
        # searches stop at a radius that holds every vertex's nearest partners
        dist, pred = dijkstra(m, directed=False, indices=odd[c0:c0 + _CHUNK],
                              return_predecessors=True, limit=params.matching_radius)
        if keep_pred:
            preds.update({int(v): pred[r] for r, v in enumerate(odd[c0:c0 + _CHUNK])})
        lo = dist[:, odd]   # (c, n)
        rows = np.arange(c0, c0 + len(lo))
        lo[rows - c0, rows] = np.inf
        if k > 0:
            nn = np.argpartition(lo, k - 1, axis=1)[:, :k]
            ii.append(np.repeat(rows, k))
            jj.append(nn.ravel())
            ll.append(lo[np.repeat(rows - c0, k), nn.ravel()])
        # straight-line neighbours within epsilon, whatever their path length
        sel = (near[:, 0] >= c0) & (near[:, 0] < c0 + len(lo))
        ii.append(near[sel, 0])
        jj.append(near[sel, 1])
        ll.append(lo[near[sel, 0] - c0, near[sel, 1]])
    i = np.concatenate(ii) if ii else np.zeros(0, np.int64)
    j = np.concatenate(jj) if jj else np.zeros(0, np.int64)
    l_ij = np.concatenate(ll) if ll else np.zeros(0)
    return i, j, l_ij, preds


def _max_weight_matching(n, a, b, cost, free_ends):
    """A minimum-cost maximum matching of n nodes over the candidate edges (a, b) (as a
    maximum-weight one of big - cost, in integer hundredths); with ``free_ends``, two virtual
    nodes n and n + 1 joined to all at zero cost take the two that are best left unmatched."""
    big = 1.0 + (cost.max() if len(cost) else 1.0)
    g = rx.PyGraph()
    g.add_nodes_from(range(n + (2 if free_ends else 0)))
    w = np.round((big - cost) * 100).astype(np.int64)
    g.add_edges_from(list(zip(a.tolist(), b.tolist(), w.tolist())))
    if free_ends:
        # two virtual vertices: whichever odd vertices they take become the path's ends
        top = int(round(big * 100))
        g.add_edges_from([(x, v, top) for v in (n, n + 1) for x in range(n)])
    return rx.max_weight_matching(g, max_cardinality=True, weight_fn=lambda x: x)


def _pair_nearest_first(m, vertices):
    """The vertices paired by shortest path length, nearest pairs first (no direct edges)."""
    rows = dijkstra(m, directed=False, indices=vertices)
    sub = rows[:, vertices]
    np.fill_diagonal(sub, np.inf)
    left = set(range(len(vertices)))
    pairs = []
    for flat in np.argsort(sub, axis=None):
        p, q = np.unravel_index(flat, sub.shape)
        if p in left and q in left and p != q:
            pairs.append((int(vertices[p]), int(vertices[q]), False))
            left -= {p, q}
    return pairs


def _dijkstra_signed(adj, source, target):
    """Shortest path allowing the negative weights of duplicates (label-setting, as the paper
    notes, only an approximation then). adj[v] = list of (w, edge, other)."""
    dist = {source: 0.0}
    prev = {}
    done = set()
    heap = [(0.0, source)]
    while heap:
        dv, v = heapq.heappop(heap)
        if v in done:
            continue
        done.add(v)
        if v == target:
            break
        for w, e, o in adj[v]:
            if o in done:
                continue
            nd = dv + w()
            if nd < dist.get(o, np.inf) and np.isfinite(nd):
                dist[o] = nd
                prev[o] = (v, e)
                heapq.heappush(heap, (nd, o))
    if target not in prev and target != source:
        return None
    out, v = [], target
    while v != source:
        v, e = prev[v]
        out.append(e)
    return out


def _greedy(graph, odd, lengths, params, free_ends, dup):
    """The paper's greedy pairing; updates ``dup`` in place, returns direct edges and ends."""
    m, _ = _csr(graph, lengths)
    lmat = np.vstack([dijkstra(m, directed=False, indices=odd[c:c + _CHUNK])[:, odd]
                      for c in range(0, len(odd), _CHUNK)]) if len(odd) else np.zeros((0, 0))
    iu, ju = np.triu_indices(len(odd), 1)
    lw = lmat[iu, ju]
    order = np.argsort(lw, kind="stable")
    adj = [[] for _ in range(graph.n_vertices)]
    for e, (a, b) in enumerate(zip(graph.u, graph.v)):
        # a duplicated edge weighs minus its length, so later paths cancel it
        w = (lambda e=e: -lengths[e] if dup[e] else lengths[e])
        adj[a].append((w, e, int(b)))
        adj[b].append((w, e, int(a)))
    done = np.zeros(len(odd), bool)
    left = len(odd)
    stop = 2 if free_ends else 0
    direct, live = [], []
    for k in order:
        if left <= stop:
            break
        i, j = iu[k], ju[k]
        if done[i] or done[j]:
            continue
        a, b = int(odd[i]), int(odd[j])
        d = float(np.hypot(*(graph.points[a] - graph.points[b])))
        if lw[k] > params.kappa * d and d < params.epsilon:
            # a direct edge, with id -1 - index; a later path over it would duplicate it,
            # and an edge with its duplicate is as good as none, so it then goes (its
            # weight becomes infinite, a gone edge)
            idx = len(direct)
            direct.append((a, b))
            live.append(True)
            w = (lambda d=d, idx=idx: d if live[idx] else np.inf)
            adj[a].append((w, -1 - idx, b))
            adj[b].append((w, -1 - idx, a))
        else:
            p = _dijkstra_signed(adj, a, b)
            if p is None:
                continue
            for e in p:
                if e >= 0:
                    dup[e] ^= True
                else:
                    live[-1 - e] = False
        done[i] = done[j] = True
        left -= 2
    direct = [pair for pair, alive in zip(direct, live) if alive]
    ends = [int(v) for v in odd[~done]]
    return direct, ends


def semi_eulerize(graph: Graph, params: Params = Params(), start=None, end=None) -> Eulerized:
    """Make ``graph`` semi-Eulerian (section 5.1, with the custom endpoints of 5.3).

    Parameters
    ----------
    graph : Graph
        Connected.
    params : Params
        ``eulerize`` picks the method; kappa, epsilon, short_duplicate and matching_k apply.
    start, end : int, optional
        Vertices the path must start and end at. Given, a fictitious edge (start, end) joins
        them during Eulerization so that every other degree becomes even.

    Returns
    -------
    Eulerized
    """
    lengths = graph.lengths
    deg = graph.degrees()
    odd_before = int(np.sum(deg % 2 == 1))
    parity = deg % 2 == 1
    custom = start is not None and end is not None
    if custom and start != end:
        parity[[start, end]] ^= True   # the fictitious edge (p, q)
    odd = np.flatnonzero(parity)
    free_ends = not custom
    dup = np.zeros(graph.n_edges, bool)
    direct, ends = [], []
    if len(odd) > (2 if free_ends else 0):
        if params.eulerize == "greedy":
            direct, ends = _greedy(graph, odd, lengths, params, free_ends, dup)
        else:
            direct, ends = _matching(graph, odd, lengths, params, free_ends, dup)
    elif free_ends:
        ends = [int(v) for v in odd]
    keep = _cleanup(graph, dup, direct, lengths, params.short_duplicate)
    dup &= keep
    out = _with_duplicates(graph, dup, direct, keep)
    if custom:
        s, t = int(start), int(end)
    else:
        s, t = _free_ends(graph, out, ends)
    out = _fix_parity(out, s, t)
    return Eulerized(graph=out, start=s, end=t, odd_vertices=odd_before,
                     removed_edges=int((~keep).sum()))


def _matching(graph, odd, lengths, params, free_ends, dup):
    """The optimal pairing; updates ``dup`` in place, returns direct edges and ends."""
    m, edge_of = _csr(graph, lengths)
    pairs, ends, preds = _match(graph, m, odd, params, free_ends)
    direct = [(a, b) for a, b, is_direct in pairs if is_direct]
    walks = [(a, b) for a, b, is_direct in pairs if not is_direct]
    by_source = {}
    for a, b in walks:
        by_source.setdefault(a, []).append(b)
    # pairs within the candidate search's radius reuse its predecessors; the rest
    # (those the nearest-first fallback paired) get a search of their own
    far = {}
    for a in sorted(by_source):
        for b in by_source[a]:
            if a in preds and preds[a][b] >= 0:
                for e in _path_edges(preds[a], a, b, edge_of):
                    dup[e] ^= True
            else:
                far.setdefault(a, []).append(b)
    sources = np.array(sorted(far), np.int64)
    for c in range(0, len(sources), _CHUNK):
        _, pred = dijkstra(m, directed=False, indices=sources[c:c + _CHUNK],
                           return_predecessors=True)
        for r, a in enumerate(sources[c:c + _CHUNK]):
            for b in far[int(a)]:
                for e in _path_edges(pred[r], int(a), b, edge_of):
                    dup[e] ^= True
    return direct, ends


def _cleanup(graph, dup, direct, lengths, short_duplicate):
    """The edges to keep: duplicated auxiliary edges and duplicated edges shorter than
    ``short_duplicate`` go with their copies; taken shortest first, one whose loss would
    disconnect what is left stays."""
    drop_ok = dup & (graph.aux | (lengths < short_duplicate))
    uf = UnionFind(graph.n_vertices)
    for e in np.flatnonzero(~drop_ok):
        uf.union(graph.u[e], graph.v[e])
    for a, b in direct:
        uf.union(a, b)
    keep = ~drop_ok
    for e in np.flatnonzero(drop_ok)[np.argsort(lengths[drop_ok], kind="stable")]:
        if uf.union(graph.u[e], graph.v[e]):
            keep[e] = True   # a bridge of what is left: it stays, with its duplicate
    return keep


def _with_duplicates(graph, dup, direct, keep) -> Graph:
    """``graph``'s edges ``keep``, a copy of each edge ``dup`` and the ``direct`` edges."""
    new_index = np.cumsum(keep) - 1
    dups = np.flatnonzero(dup)
    return graph.with_edges(
        u=np.concatenate([graph.u[dups], [a for a, _ in direct]]),
        v=np.concatenate([graph.v[dups], [b for _, b in direct]]),
        polylines=[graph.polylines[e] for e in dups]
        + [np.array([graph.points[a], graph.points[b]]) for a, b in direct],
        levels=np.concatenate([graph.levels[dups], np.zeros(len(direct), np.int64)]),
        aux=np.concatenate([graph.aux[dups], np.ones(len(direct), bool)]),
        dup_of=np.concatenate([new_index[dups], np.full(len(direct), -1)]),
        keep=keep,
    )


def _free_ends(graph, out, ends):
    """(start, end) without custom endpoints: the upper of the two ends left by the pairing
    first; a closed line starts and ends at the top-left-most vertex of ``out``."""
    if len(ends) >= 2:
        s, t = sorted(ends[:2], key=lambda v: (graph.points[v][1], graph.points[v][0]))
        return s, t
    # an Eulerian graph: a closed line
    cand = np.flatnonzero(out.degrees() > 0)
    s = int(cand[np.argmin(graph.points[cand, 0] + graph.points[cand, 1])]) if len(cand) else 0
    return s, s


def _fix_parity(g: Graph, s: int, t: int) -> Graph:
    """A safety net: pair any odd vertex other than the ends along shortest paths.

    Both methods leave none in theory; the greedy's shortest paths over negative weights are
    an approximation (as the paper says), so this keeps the result valid whatever happens.
    """
    odd = set(int(v) for v in g.odd_vertices())
    want = {s, t} if s != t else set()
    extra = sorted(odd ^ want)
    if not extra:
        return g
    m, edge_of = _csr(g, g.lengths)
    _, pred = dijkstra(m, directed=False, indices=extra, return_predecessors=True)
    left = set(range(len(extra)))
    add = []
    while len(left) >= 2:
        a = min(left)
        left.discard(a)
        b = min(left, key=lambda k: np.hypot(*(g.points[extra[a]] - g.points[extra[k]])))
        left.discard(b)
        add += _path_edges(pred[a], extra[a], extra[b], edge_of)
    return g.with_edges(u=g.u[add], v=g.v[add], polylines=[g.polylines[e] for e in add],
                        levels=g.levels[add], aux=g.aux[add],
                        dup_of=np.where(g.dup_of[add] >= 0, g.dup_of[add], add))
