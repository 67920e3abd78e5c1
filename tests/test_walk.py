"""Graph, semi-Eulerization and Eulerian path: properties on random segment sets and known
answers on small graphs."""
import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dotpuzzle.walk.eulerize import semi_eulerize
from dotpuzzle.walk.fleury import eulerian_path, mean_turning_angle
from dotpuzzle.walk.graph import Graph, _delaunay_edges, build_graph, corner_indices
from dotpuzzle.params import Params
from dotpuzzle.polyline import length
from dotpuzzle.walk.path import find_path


def components(g):
    parent = list(range(g.n_vertices))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    for a, b in zip(g.u, g.v):
        parent[find(a)] = find(b)
    used = set(g.u.tolist()) | set(g.v.tolist())
    return len({find(v) for v in used})


def check_walk(g, walk, start=None, end=None):
    assert sorted(walk.edges.tolist()) == list(range(g.n_edges))      # every edge once
    verts = walk.vertices(g)
    for i, (e, f) in enumerate(zip(walk.edges, walk.forward)):
        a, b = (g.u[e], g.v[e]) if f else (g.v[e], g.u[e])
        assert verts[i] == a and verts[i + 1] == b                      # consecutive, joined
    if start is not None:
        assert verts[0] == start and verts[-1] == end


def polyline(points):
    return np.asarray(points, float)


def make_graph(points, edges):
    """A Graph of straight edges between the given points."""
    pts = np.asarray(points, float)
    u = np.array([a for a, _ in edges])
    v = np.array([b for _, b in edges])
    polys = tuple(np.linspace(pts[a], pts[b], 8) for a, b in edges)
    return Graph(points=pts, original=np.ones(len(pts), bool), u=u, v=v, polylines=polys,
                 levels=np.ones(len(u), np.int64), aux=np.zeros(len(u), bool),
                 dup_of=np.full(len(u), -1))


def ladder(rungs=6):
    """Two rails 40 apart, rungs every 30: the inner rail vertices have degree 3."""
    pts, edges = [], []
    for i in range(rungs):
        pts += [[0, i * 30.0], [40, i * 30.0]]
        edges.append((2 * i, 2 * i + 1))
        if i:
            edges += [(2 * i - 2, 2 * i), (2 * i - 1, 2 * i + 1)]
    return make_graph(pts, edges)


def must_survive(segment, is_closed, params):
    """Whether build_graph keeps ``segment`` whatever else is there: an open segment of three
    or more points with no corner is one piece, and a piece that long (3 merge distances)
    stays an edge even when its ends merge."""
    seg = np.asarray(segment, float)
    return (not is_closed and len(seg) >= 3
            and length(seg) >= 3 * max(params.merge_distance, 1.0)
            and not corner_indices(seg, params.corner_tolerance, params.corner_angle))


coord = st.floats(0, 200, allow_nan=False, allow_infinity=False)


@st.composite
def segment_sets(draw):
    kind = draw(st.sampled_from(["walks", "grid", "blobs", "one", "point", "collinear", "dupes"]))
    segs = []
    if kind == "walks":
        for _ in range(draw(st.integers(1, 12))):
            n = draw(st.integers(2, 30))
            start = np.array([draw(coord), draw(coord)])
            steps = np.array(draw(st.lists(st.tuples(st.integers(-1, 1), st.integers(-1, 1)),
                                           min_size=n, max_size=n)))
            segs.append(start + np.cumsum(steps, axis=0))
    elif kind == "grid":
        k = draw(st.integers(2, 6))
        for i in range(k):
            segs.append(np.array([[i * 20, y] for y in range(0, 20 * (k - 1) + 1)], float))
            segs.append(np.array([[x, i * 20] for x in range(0, 20 * (k - 1) + 1)], float))
    elif kind == "blobs":
        for _ in range(draw(st.integers(2, 8))):
            c = np.array([draw(coord), draw(coord)])
            t = np.linspace(0, 2 * np.pi, 40)
            r = draw(st.floats(3, 25))
            loop = c + r * np.stack([np.cos(t), np.sin(t)], 1)
            loop[-1] = loop[0]
            segs.append(loop)
    elif kind == "one":
        segs.append(np.array([[0, 0], [draw(coord) + 1, draw(coord)]], float))
    elif kind == "point":
        p = [draw(coord), draw(coord)]
        segs.append(np.array([p, p], float))
    elif kind == "collinear":
        for i in range(draw(st.integers(1, 8))):
            segs.append(np.array([[i * 30.0, 5.0], [i * 30.0 + 10, 5.0]]))
    else:
        s = np.array([[0, 0], [30, 10], [60, 0]], float)
        segs += [s, s.copy(), s[::-1].copy()]
    levels = [draw(st.integers(1, 3)) for _ in segs]
    closed = [bool(np.all(s[0] == s[-1])) and len(s) > 3 for s in segs]
    return segs, levels, closed


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segment_sets(), st.sampled_from(["matching", "greedy"]), st.booleans())
def test_random_segment_sets(data, method, custom):
    segs, levels, closed = data
    params = dataclasses.replace(Params(), eulerize=method)
    g = build_graph(segs, levels, closed, params)
    if g.n_edges == 0:
        # an empty graph is empty through and through, and only specks vanish
        assert g.n_vertices == 0 and g.polylines == ()
        assert not [s for s, c in zip(segs, closed) if must_survive(s, c, params)]
        return
    assert components(g) == 1
    start = end = None
    if custom:
        # one end on the longest edge, between its vertices (so it splits the edge), the
        # other at the corner of the vertices' bounding box
        longest = g.polylines[int(np.argmax(g.lengths))]
        start, end = longest[len(longest) // 2], g.points.max(0)
    path = find_path(g, params, start, end)
    eg = path.graph
    odd = eg.odd_vertices()
    assert len(odd) <= 2
    check_walk(eg, path.walk, path.walk.start, path.walk.end)
    if custom:
        # the ends are the graph points nearest the asked ones
        pts = np.vstack(g.polylines)
        for asked, v in ((start, path.walk.start), (end, path.walk.end)):
            best = np.min(np.hypot(*(pts - asked).T))
            assert np.hypot(*(eg.points[v] - asked)) <= best + 1.5 + 1e-6


@pytest.mark.parametrize("method", ["matching", "greedy"])
def test_star_pairs_the_two_shortest_arms(method):
    # four arms of lengths 10, 20, 40, 80: the optimal semi-Eulerization retraces 10 + 20
    pts = [[100, 100], [110, 100], [100, 120], [60, 100], [100, 20]]
    g = make_graph(pts, [(0, 1), (0, 2), (0, 3), (0, 4)])
    p = dataclasses.replace(Params(), eulerize=method, short_duplicate=0.0)
    eu = semi_eulerize(g, p)
    lengths = eu.graph.lengths
    assert eu.odd_vertices == 4
    assert lengths[eu.graph.dup_of >= 0].sum() == pytest.approx(30.0)
    assert {eu.start, eu.end} == {3, 4}
    check_walk(eu.graph, eulerian_path(eu.graph, eu.start, eu.end), eu.start, eu.end)


def test_matching_beats_greedy_on_a_ladder():
    # a ladder: greedy pairs rung ends by nearest first; the optimum is never worse
    g = ladder()
    out = {}
    for m in ("matching", "greedy"):
        p = dataclasses.replace(Params(), eulerize=m, short_duplicate=0.0, epsilon=0.0)
        eu = semi_eulerize(g, p)
        out[m] = eu.graph.lengths[eu.graph.dup_of >= 0].sum()
        check_walk(eu.graph, eulerian_path(eu.graph, eu.start, eu.end), eu.start, eu.end)
    assert out["matching"] <= out["greedy"] + 1e-9
    # 8 odd vertices (the inner rail ends), 2 left as the ends, 3 pairs of rail neighbours
    assert out["matching"] == pytest.approx(3 * 30.0)


def test_a_cycle_needs_nothing_and_a_direct_edge_bridges_a_gap():
    g = make_graph([[0, 0], [50, 0], [50, 50], [0, 50]], [(0, 1), (1, 2), (2, 3), (3, 0)])
    eu = semi_eulerize(g, Params())
    assert eu.graph.n_edges == 4 and eu.start == eu.end
    # a long U: its two tips are 20 apart but 220 along the path -> a direct edge (kappa rule)
    g = make_graph([[0, 0], [0, 100], [20, 100], [20, 0]], [(0, 1), (1, 2), (2, 3)])
    eu = semi_eulerize(g, Params(), start=1, end=1)
    assert eu.graph.aux.sum() == 1 and (eu.graph.dup_of >= 0).sum() == 0


def test_custom_endpoints_split_an_edge():
    g = make_graph([[0, 0], [100, 0]], [(0, 1)])
    path = find_path(g, Params(), start=(30.0, 1.0), end=(100.0, 0.0))
    assert np.allclose(path.graph.points[path.walk.start], [100 * 2 / 7, 0], atol=100 / 7)
    check_walk(path.graph, path.walk, path.walk.start, path.walk.end)


@pytest.mark.parametrize("method", ["splice", "classic", "hierholzer"])
def test_all_path_methods_are_eulerian(method):
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 300, (40, 2))
    segs = [np.linspace(pts[i], pts[(i * 7 + 3) % 40], 12) for i in range(40)]
    g = build_graph(segs, [1] * 40)
    eu = semi_eulerize(g, Params())
    walk = eulerian_path(eu.graph, eu.start, eu.end, method)
    check_walk(eu.graph, walk, eu.start, eu.end)


def test_modified_fleury_goes_straight_through_a_cross():
    # two straight strokes crossing at the centre: the matched walk crosses straight over
    pts = [[50, 50], [0, 50], [100, 50], [50, 0], [50, 100]]
    g = make_graph(pts, [(0, 1), (0, 2), (0, 3), (0, 4)])
    p = dataclasses.replace(Params(), short_duplicate=0.0)
    eu = semi_eulerize(g, p, start=1, end=3)
    walk = eulerian_path(eu.graph, eu.start, eu.end, "splice")
    assert mean_turning_angle(eu.graph, walk) < mean_turning_angle(
        eu.graph, eulerian_path(eu.graph, eu.start, eu.end, "hierholzer")) + 1e-9
    verts = walk.vertices(eu.graph)
    # it arrives at the centre from 1 and leaves towards 2 (straight on)
    i = list(verts).index(0)
    assert verts[i - 1] == 1 and verts[i + 1] == 2


def test_degenerate_inputs():
    assert build_graph([], []).n_edges == 0
    g = build_graph([np.array([[5.0, 5.0], [5.0, 5.0]])], [1])
    assert g.n_edges == 0
    # collinear and duplicate points in the triangulation
    assert len(_delaunay_edges(np.array([[0, 0], [1, 0], [2, 0], [3, 0.0]]))) == 3
    assert len(_delaunay_edges(np.array([[0, 0], [0, 0], [1, 1.0]]))) >= 2
    ell = np.array([[x, 0] for x in range(21)] + [[20, y] for y in range(1, 21)], float)
    assert corner_indices(ell, 2.0, 60) == [20]                       # an L's corner
    arc = 100 * np.stack([np.cos(np.linspace(0, 1, 80)), np.sin(np.linspace(0, 1, 80))], 1)
    assert corner_indices(arc, 2.0, 60) == []                         # a smooth arc has none


def test_pairs_beyond_the_search_radius_still_get_their_paths():
    # a ladder whose odd vertices are all further apart than the matching's search radius
    g = ladder()
    p = dataclasses.replace(Params(), matching_radius=10.0, short_duplicate=0.0, epsilon=0.0)
    eu = semi_eulerize(g, p)
    assert len(eu.graph.odd_vertices()) == 2
    check_walk(eu.graph, eulerian_path(eu.graph, eu.start, eu.end), eu.start, eu.end)


def test_subdivision_points_every_h_and_lengths():
    from dotpuzzle.walk.graph import _subdivide
    from dotpuzzle.polyline import lengths as polyline_lengths
    straight = np.stack([np.arange(101.0), np.zeros(101)], axis=1)     # 100 px long
    short = np.array([[0.0, 0], [30, 0], [40, 0]])                       # 40 px, three points
    stub = np.array([[0.0, 0], [5, 0]])
    piece, at, xy = _subdivide([stub, straight, short], 25.0)
    # marks h, 2h, ... below the length minus h/2: 25, 50, 75 on the line; 25 -> vertex 1
    assert piece.tolist() == [1, 1, 1, 2] and at.tolist() == [25, 50, 75, 1]
    assert xy.tolist() == [[25, 0], [50, 0], [75, 0], [30, 0]]
    rng = np.random.default_rng(5)
    polys = [rng.random((int(k), 2)) * 40 for k in rng.integers(0, 9, 300)]
    expect = [np.hypot(*np.diff(p, axis=0).T).sum() if len(p) > 1 else 0.0 for p in polys]
    assert np.allclose(polyline_lengths(polys), expect)


def test_path_search_is_still_accepted_by_its_old_name():
    assert Params().replace_from_strings({"fleury": "classic"}).path_search == "classic"
    assert Params().replace_from_strings({"path_search": "hierholzer"}).path_search == "hierholzer"


def test_repeated_walks_of_one_graph_are_the_same_edges_in_the_same_order(chelsea_drawing):
    # rustworkx's matching comes as a set whose order changes from call to call: the
    # auxiliary edges were added in another order each time (the same walk, but edge ids,
    # and numpy's sums of the lengths, differed)
    from dotpuzzle.timing import Timings
    paths = [find_path(chelsea_drawing.contour_graph, chelsea_drawing.params, None, None,
                       Timings()) for _ in range(5)]
    for p in paths[1:]:
        assert p.stats == paths[0].stats
        for name in ("u", "v", "lengths"):
            assert getattr(p.graph, name).tobytes() == getattr(paths[0].graph, name).tobytes()
