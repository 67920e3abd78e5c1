"""Drawing the line: Catmull-Rom curves, trimming, curls and cusps, levels, SVG output."""
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dotpuzzle.drawing.curves import bezier_point, catmull_rom_bezier, catmull_rom_point, flatten
from dotpuzzle.walk.fleury import Walk
from dotpuzzle.walk.graph import Graph
from dotpuzzle.drawing.line import draw_line, level_of_detail, trim_distances
from dotpuzzle.params import Params
from dotpuzzle.polyline import arclength, resample
from dotpuzzle.drawing.render import line_svg


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_catmull_rom_passes_through_points_and_bezier_matches(alpha):
    rng = np.random.default_rng(1)
    p = np.cumsum(rng.uniform(-20, 20, (9, 2)), axis=0)
    bz = catmull_rom_bezier(p, alpha)
    assert len(bz) == len(p) - 1
    assert np.allclose(bz[:, 0], p[:-1]) and np.allclose(bz[:, 3], p[1:])
    assert np.allclose(bz[1:, 0], bz[:-1, 3])                     # continuous
    for i in range(1, len(p) - 2):
        for s in (0.1, 0.5, 0.9):
            assert np.allclose(catmull_rom_point(*p[i - 1:i + 3], s, alpha), bezier_point(bz[i], s))
    # C1: the tangents agree where two spans meet
    t_out = bz[1:, 1] - bz[1:, 0]
    t_in = bz[:-1, 3] - bz[:-1, 2]
    cos = (t_out * t_in).sum(1) / np.hypot(*t_out.T) / np.hypot(*t_in.T)
    assert np.all(cos > 1 - 1e-9)


def test_simplify_keeps_every_point_within_tolerance():
    from dotpuzzle.polyline import simplify
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = np.cumsum(rng.normal(0, 3, (80, 2)), axis=0)
        for tol in (0.5, 2.0, 5.0):
            s = simplify(p, tol)
            assert np.array_equal(s[0], p[0]) and np.array_equal(s[-1], p[-1])
            dense = flatten(np.stack([s[:-1], s[:-1], s[1:], s[1:]], axis=1), 0.05)
            d = np.min(np.hypot(*(p[:, None] - dense[None]).transpose(2, 0, 1)), axis=1)
            assert d.max() <= tol + 0.05
            assert len(simplify(p, tol * 2)) <= len(s)


def test_flatten_steps_are_short():
    bz = catmull_rom_bezier(np.array([[0, 0], [50, 80], [120, -10], [200, 40.0]]))
    pts = flatten(bz, 1.0)
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 1.0


def test_trim_distances_follow_eqs_4_and_5():
    import dataclasses
    p = dataclasses.replace(Params(), aux_trim=25.0)          # the paper: d_trim(aux) = lambda
    # edges of length 100, 500, an auxiliary connection, 50
    kl = [(False, 100.0), (False, 500.0), (True, 0.0), (False, 50.0)]
    t = trim_distances(kl, p)
    d = [min(25, 0.12 * 100), min(25, 0.12 * 500), 25, min(25, 0.12 * 50)]   # 12, 25, 25, 6
    assert t[0] == (min(10, d[0]), min(d[0], d[1]))
    assert t[1] == (min(d[0], d[1]), min(d[1], d[2]))
    assert t[3] == (min(d[2], d[3]), min(d[3], 10))
    assert t[0] == (10, 12) and t[1] == (12, 25) and t[3] == (6, 6)
    # by default an edge meeting an auxiliary connection is not trimmed there
    t = trim_distances(kl, Params())
    assert t[1] == (12, 0) and t[2] == (0, 0) and t[3] == (0, 6)


def _graph(points, edges, dup_of=None):
    pts = np.asarray(points, float)
    polys = tuple(np.linspace(pts[a], pts[b], 40) for a, b in edges)
    n = len(edges)
    return Graph(points=pts, original=np.ones(len(pts), bool), u=np.array([a for a, _ in edges]),
                 v=np.array([b for _, b in edges]), polylines=polys, levels=np.ones(n, np.int64),
                 aux=np.zeros(n, bool), dup_of=np.array(dup_of if dup_of else [-1] * n))


def _retrace_case(next_point):
    # A: 0->1, B: 1->2 then straight back over its duplicate, C: 1->3
    g = _graph([[0, 0], [100, 0], [100, 80], next_point], [(0, 1), (1, 2), (1, 2), (1, 3)],
               dup_of=[-1, -1, 1, -1])
    walk = Walk(edges=np.array([0, 1, 2, 3]), forward=np.array([True, True, False, True]),
                start=0, end=3)
    return draw_line(g, walk, 1, Params())


def test_curl_or_cusp_by_eq_6():
    # C perpendicular to A at the retraced vertex: arccos|o.o| = 90 deg > 45 -> a curl
    assert _retrace_case([100, -80]).stats["curls"] == 1
    # C straight on from A: arccos|o.o| = 0 -> a cusp
    line = _retrace_case([200, 0])
    assert line.stats["cusps"] == 1 and line.stats["curls"] == 0
    kinds = {f[0] for f in line.features}
    assert kinds == {"cusp"}


def test_duplicates_are_shifted_by_the_seed():
    g = _graph([[0, 0], [100, 0], [200, 0], [100, 100]], [(0, 1), (1, 3), (3, 1), (1, 2)],
               dup_of=[-1, -1, 1, -1])
    walk = Walk(edges=np.array([0, 1, 2, 3]), forward=np.array([True, True, True, True]),
                start=0, end=2)
    a = draw_line(g, walk, 1, Params(), seed=1)
    b = draw_line(g, walk, 1, Params(), seed=1)
    c = draw_line(g, walk, 1, Params(), seed=2)
    assert np.array_equal(a.beziers, b.beziers) and not np.array_equal(a.beziers, c.beziers)


def test_level_invariants(chelsea_drawing):
    d = chelsea_drawing
    g, walk = d.path.graph, d.path.walk
    n = d.levels
    lines = [d.line(level) for level in range(1, n + 1)]
    steps_n = level_of_detail(g, walk, n)
    drawn = {s[1] for s in steps_n if s[0] == "edge"}
    assert drawn == set(np.flatnonzero(~g.aux).tolist())          # level n keeps every edge
    steps_1 = level_of_detail(g, walk, 1)
    assert all(g.levels[s[1]] == 1 for s in steps_1 if s[0] == "edge")
    for ln in lines:                                                # same endpoints everywhere
        assert np.allclose(ln.start, lines[0].start) and np.allclose(ln.end, lines[0].end)
        assert np.hypot(*np.diff(ln.points, axis=0).T).max() <= 1.0 + 1e-9
    lengths = [ln.stats["line_length"] for ln in lines]
    assert lengths == sorted(lengths) and lengths[0] < lengths[-1]


def test_coverage_of_the_edges(chelsea_drawing):
    from scipy.spatial import cKDTree
    d = chelsea_drawing
    line = d.line(d.levels)
    pts = np.vstack(d.edges.segments)
    near = cKDTree(line.points).query(pts)[0] <= 3.0
    assert near.mean() >= 0.9


def test_svg_has_one_path_and_same_seed_same_bytes(chelsea_drawing):
    d = chelsea_drawing
    ph = d.photo
    out = []
    for seed in (5, 5, 6):
        ln = d.line(3, seed)             # level 3 retraces duplicates, which the seed shifts
        bz = d.to_source(ln.beziers.reshape(-1, 2)).reshape(-1, 4, 2)
        out.append(line_svg([bz], ph.width, ph.height))
    assert out[0] == out[1] and out[2] != out[0]
    root = ET.fromstring(out[0])
    paths = [e for e in root.iter() if e.tag.endswith("path")]
    assert len(paths) == 1
    assert root.get("viewBox") == f"0 0 {ph.width} {ph.height}"
    d_attr = paths[0].get("d")
    assert d_attr.startswith("M") and d_attr.count("M") == 1 and "C" in d_attr
    assert re.fullmatch(r"M[-\d. ]+(C[-\d. ]+)+", d_attr)


def test_resample_keeps_the_ends_and_spaces_evenly():
    rng = np.random.default_rng(4)
    p = np.cumsum(rng.normal(0, 3, (30, 2)), axis=0)
    for step in (0.25, 1.0, 7.0, 1e6):
        q, at = resample(p, step)
        assert len(q) >= 2 and np.array_equal(q[0], p[0]) and np.allclose(q[-1], p[-1])
        gaps = np.diff(at)
        assert np.all(gaps <= step + 1e-9) and np.allclose(gaps, gaps[0])
        assert np.isclose(at[-1], arclength(p)[-1])
        # every new point lies on the polyline, at its arc length
        seg = np.searchsorted(arclength(p), at, side="right").clip(1, len(p) - 1) - 1
        s = arclength(p)
        frac = ((at - s[seg]) / np.maximum(s[seg + 1] - s[seg], 1e-12))[:, None]
        assert np.allclose(q, p[seg] + frac * (p[seg + 1] - p[seg]))


def _read_only(a):
    a = np.array(a)
    a.flags.writeable = False
    return a


def test_drawing_writes_nothing_into_the_graph_or_walk(chelsea_drawing):
    # the stages hand on frozen dataclasses of arrays: drawing must not edit them in place
    from dataclasses import replace
    g, walk = chelsea_drawing.path.graph, chelsea_drawing.path.walk
    ro = replace(g, points=_read_only(g.points), original=_read_only(g.original),
                 u=_read_only(g.u), v=_read_only(g.v), levels=_read_only(g.levels),
                 aux=_read_only(g.aux), dup_of=_read_only(g.dup_of),
                 polylines=tuple(_read_only(p) for p in g.polylines))
    ro.__dict__.update(lengths=_read_only(g.lengths), end_directions=_read_only(g.end_directions))
    ro_walk = Walk(_read_only(walk.edges), _read_only(walk.forward), walk.start, walk.end)
    for level in (1, chelsea_drawing.levels):
        a = draw_line(ro, ro_walk, level, Params(), seed=2)
        b = draw_line(g, walk, level, Params(), seed=2)
        assert np.array_equal(a.beziers, b.beziers)
    assert a.stats["curls"] + a.stats["cusps"] > 0 and a.stats["retraced_length"] > 0


def test_jumps_are_the_auxiliary_connections_and_the_line_passes_their_ends():
    # two separate squares: the walk joins them by one auxiliary connection
    from dotpuzzle.walk.graph import build_graph
    from dotpuzzle.walk.path import find_path
    sq = np.array([[0, 0], [40, 0], [40, 40], [0, 40], [0, 0]], float)
    segs = [np.vstack([a + (b - a) * np.linspace(0, 1, 40, endpoint=False)[:, None]
                       for a, b in zip(s[:-1], s[1:])] + [s[-1:]]) for s in (sq, sq + [100, 0])]
    params = Params()
    g = build_graph(segs, np.ones(2, int), np.ones(2, bool), params)
    path = find_path(g, params)
    line = draw_line(path.graph, path.walk, 3, params)
    assert len(line.jumps) == line.stats["auxiliary_runs"] >= 1
    for j in line.jumps:
        for end in (j[0], j[-1]):
            assert np.hypot(*(line.points - end).T).min() < 0.5
    gap = sum(np.hypot(*np.diff(j, axis=0).T).sum() for j in line.jumps)
    assert gap == pytest.approx(line.stats["auxiliary_length"])
    assert 50 <= gap <= 120          # the squares lie 60 px apart
