"""``--paper`` (issue 14, docs/paper.md): the code paths its rows 14, 15, 17 and 19 select,
valid walks with custom endpoints under the paper's path algorithms, the same bytes for the
same seed, and ``dotpuzzle serve --paper``."""
import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dotpuzzle.drawing.curves import catmull_rom_bezier
from dotpuzzle.drawing.line import draw_line
from dotpuzzle.params import Params, paper_params, paper_sets
from dotpuzzle.walk.fleury import Walk
from dotpuzzle.walk.graph import Graph, build_graph
from dotpuzzle.walk.path import find_path

from test_walk import check_walk, components, segment_sets


def _graph(points, edges, polys=None, aux=None, dup_of=None):
    pts = np.asarray(points, float)
    n = len(edges)
    if polys is None:
        polys = [np.linspace(pts[a], pts[b], 40) for a, b in edges]
    return Graph(points=pts, original=np.ones(len(pts), bool),
                 u=np.array([a for a, _ in edges]), v=np.array([b for _, b in edges]),
                 polylines=tuple(np.asarray(p, float) for p in polys),
                 levels=np.ones(n, np.int64),
                 aux=np.array(aux if aux else [False] * n),
                 dup_of=np.array(dup_of if dup_of else [-1] * n))


def _walk(edges, forward, start, end):
    return Walk(edges=np.array(edges), forward=np.array(forward), start=start, end=end)


def _with(**kw):
    return dataclasses.replace(Params(), **kw)


# -- row 14: the line's ends ------------------------------------------------------------

def _two_edges():
    # 0 -> 1 -> 2, edges of 100 px: d_trim = min(25, 0.12 x 100) = 12, so t at the ends is 10
    return _graph([[0, 0], [100, 0], [100, 100]], [(0, 1), (1, 2)]), \
        _walk([0, 1], [True, True], 0, 2)


def test_line_ends_trimmed_as_the_paper_or_carried_to_the_vertices():
    g, w = _two_edges()
    ln = draw_line(g, w, 1, Params())
    assert np.allclose(ln.start, [0, 0]) and np.allclose(ln.end, [100, 100])
    ln = draw_line(g, w, 1, _with(line_ends="trimmed"))
    assert np.allclose(ln.start, [10, 0]) and np.allclose(ln.end, [100, 90])
    assert np.allclose(ln.beziers[0, 0], [10, 0]) and np.allclose(ln.beziers[-1, 3], [100, 90])
    # trim_end is the paper's d_trim(e_0) = d_trim(e_m)
    ln = draw_line(g, w, 1, _with(line_ends="trimmed", trim_end=4.0))
    assert np.allclose(ln.start, [4, 0]) and np.allclose(ln.end, [100, 96])


def test_trimmed_line_still_leaves_from_the_vertex_through_an_auxiliary_connection():
    # an auxiliary edge is not trimmed (6.2): a line that begins with one begins at the vertex
    g = _graph([[0, 0], [100, 0], [100, 100]], [(0, 1), (1, 2)], aux=[True, False])
    ln = draw_line(g, _walk([0, 1], [True, True], 0, 2), 1, _with(line_ends="trimmed"))
    assert np.allclose(ln.start, [0, 0]) and np.allclose(ln.end, [100, 90])


# -- row 15: edges as their own polylines -----------------------------------------------

def _zigzag_case():
    # a pixel staircase 0 -> 1, then a straight edge 1 -> 2 at a right angle
    xs = np.arange(0, 61)
    stair = np.stack([xs, np.floor(xs / 3) % 2], axis=1).astype(float)
    pts = [stair[0], stair[-1], stair[-1] + [0, 60]]
    g = _graph(pts, [(0, 1), (1, 2)], polys=[stair, np.linspace(pts[1], pts[2], 61)])
    return g, _walk([0, 1], [True, True], 0, 2), stair


def _straight(bz):
    """Which Bezier segments are straight with their control points at the thirds."""
    d = bz[:, 3] - bz[:, 0]
    return np.all(np.isclose(bz[:, 1], bz[:, 0] + d / 3), axis=1) & \
        np.all(np.isclose(bz[:, 2], bz[:, 0] + 2 * d / 3), axis=1)


def test_polyline_edges_are_drawn_as_detected_and_only_the_joins_are_curves():
    g, w, stair = _zigzag_case()
    p = _with(edge_curves="polyline", smooth_sigma=0.0)
    ln = draw_line(g, w, 1, p)
    bz = ln.beziers
    straight = _straight(bz)
    # every corner of the staircase between the trims is a knot of the line
    inner = stair[(stair[:, 0] > 8) & (stair[:, 0] < 52)]
    corners = inner[np.r_[True, np.any(np.diff(np.diff(inner, axis=0), axis=0) != 0, axis=1),
                          True]]
    ends = bz[:, 0]
    for c in corners:
        assert np.min(np.hypot(*(ends - c).T)) < 1e-9
    # straight spans inside the edges, one Catmull-Rom connecting curve at the turn
    assert straight.sum() >= len(corners) - 1 and (~straight).sum() >= 1
    turn = np.flatnonzero(~straight)
    assert np.all(bz[turn, 0, 0] <= 60) and np.all(bz[turn, 3, 1] >= 0)
    # the default spline goes through none of the staircase's corners but its ends
    d = draw_line(g, w, 1, _with(smooth_sigma=0.0)).beziers
    assert not _straight(d).all() and len(d) < len(bz)


def test_catmull_rom_straight_spans_survive_duplicate_points():
    p = np.array([[0, 0], [10, 0], [10, 0], [20, 5], [30, 0], [40, 0.0]])
    s = np.array([True, False, False, False, True])
    bz = catmull_rom_bezier(p, 0.5, straight=s)
    plain = catmull_rom_bezier(p, 0.5)
    assert len(bz) == 4 and _straight(bz)[[0, 3]].all()
    assert np.allclose(bz[1:3], plain[1:3])                      # the curved spans unchanged
    assert not _straight(plain)[[0, 3]].all()


# -- row 17: uniform Catmull-Rom --------------------------------------------------------

def test_spline_alpha_zero_draws_uniform_catmull_rom():
    # unevenly spaced knots: a long edge then a short one
    g = _graph([[0, 0], [200, 0], [210, 30]], [(0, 1), (1, 2)])
    w = _walk([0, 1], [True, True], 0, 2)
    for alpha in (0.0, 0.5):
        bz = draw_line(g, w, 1, _with(spline_alpha=alpha)).beziers
        # inner spans: b1 = p1 + (p2 - p0) / 6 exactly when uniform
        p0, p1, p2 = bz[:-2, 0], bz[1:-1, 0], bz[1:-1, 3]
        uniform = np.allclose(bz[1:-1, 1], p1 + (p2 - p0) / 6)
        assert uniform == (alpha == 0.0)


# -- row 19: eq. 6 with the connection's own direction ----------------------------------

def _retrace_then_aux(aux_to):
    # A: 0 -> 1; B: 1 -> 2 and straight back over its duplicate; an auxiliary connection
    # 1 -> 3; C: 3 -> 4
    to = np.asarray(aux_to, float)
    g = _graph([[0, 0], [100, 0], [100, 80], to, to + [0, 100]],
               [(0, 1), (1, 2), (1, 2), (1, 3), (3, 4)],
               aux=[False, False, False, True, False], dup_of=[-1, -1, 1, -1, -1])
    return g, _walk([0, 1, 2, 3, 4], [True, True, False, True, True], 0, 4)


def test_curl_or_cusp_with_an_auxiliary_neighbour_takes_its_direction():
    conn = _with(curl_neighbour="connection")
    # the connection goes straight on from A: arccos|o.o| = 0 -> a cusp (the paper); the
    # default counts a connection as 90 degrees -> a curl
    g, w = _retrace_then_aux([200, 0])
    assert draw_line(g, w, 1, conn).stats["cusps"] == 1
    assert draw_line(g, w, 1, Params()).stats["curls"] == 1
    # the connection at a right angle to A: a curl either way
    g, w = _retrace_then_aux([100, -100])
    assert draw_line(g, w, 1, conn).stats["curls"] == 1
    # a connection that passes vertices: towards the first of them
    g = _graph([[0, 0], [100, 0], [100, 80], [200, 0], [200, 200], [200, 300]],
               [(0, 1), (1, 2), (1, 2), (1, 3), (3, 4), (4, 5)],
               aux=[False, False, False, True, True, False], dup_of=[-1, -1, 1, -1, -1, -1])
    w = _walk([0, 1, 2, 3, 4, 5], [True, True, False, True, True, True], 0, 5)
    assert draw_line(g, w, 1, _with(curl_neighbour="connection",
                                    aux_tolerance=0.0)).stats["cusps"] == 1


def test_curl_neighbour_before_the_pair():
    # the connection comes before the retraced pair: 3 -> 1 (aux), B out and back, A: 1 -> 0
    g = _graph([[0, 0], [100, 0], [100, 80], [200, 0], [200, -100]],
               [(0, 1), (1, 2), (1, 2), (1, 3), (4, 3)],
               aux=[False, False, False, True, False], dup_of=[-1, -1, 1, -1, -1])
    w = _walk([4, 3, 1, 2, 0], [True, False, True, False, False], 4, 0)
    assert draw_line(g, w, 1, _with(curl_neighbour="connection")).stats["cusps"] == 1
    assert draw_line(g, w, 1, Params()).stats["curls"] == 1


# -- the paper's path algorithms with custom endpoints ----------------------------------

@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segment_sets(), st.booleans())
def test_paper_path_is_an_euler_walk_with_custom_endpoints(data, custom):
    segs, levels, closed = data
    params = paper_params()
    assert (params.eulerize, params.path_search) == ("greedy", "classic")
    g = build_graph(segs, levels, closed, params)
    if g.n_edges == 0:
        return
    assert components(g) == 1
    start = end = None
    if custom:
        longest = g.polylines[int(np.argmax(g.lengths))]
        start, end = longest[len(longest) // 2], g.points.max(0)
    path = find_path(g, params, start, end)
    check_walk(path.graph, path.walk, path.walk.start, path.walk.end)
    if custom:
        pts = np.vstack(g.polylines)
        for asked, v in ((start, path.walk.start), (end, path.walk.end)):
            best = np.min(np.hypot(*(pts - asked).T))
            assert np.hypot(*(path.graph.points[v] - asked)) <= best + 1.5 + 1e-6
    # the paper's line over it: every knot finite, ends within trim_end of the walk's ends
    ln = draw_line(path.graph, path.walk, params.levels, params, seed=1)
    assert np.isfinite(ln.beziers).all()


@pytest.fixture(scope="module")
def paper_drawing():
    import dotpuzzle as dp
    from conftest import SAMPLES
    photo = dp.load_photo(SAMPLES / "chelsea.jpg", work_size=320)
    return dp.trace(photo, paper_params(), start=(40, 40), end=(400, 250))


def test_paper_drawing_of_a_photo_with_custom_endpoints(paper_drawing):
    d = paper_drawing
    g, w = d.path.graph, d.path.walk
    check_walk(g, w, w.start, w.end)
    ends = d.ends
    for asked, v in zip(ends, (w.start, w.end)):
        pts = np.vstack(d.contour_graph.polylines)
        assert np.hypot(*(g.points[v] - asked)) <= np.min(np.hypot(*(pts - asked).T)) + 1.5
    ln = d.line(2, seed=3)
    # the paper trims the line's ends: within trim_end of the end vertices, not on them
    for xy, v in ((ln.start, w.start), (ln.end, w.end)):
        assert np.hypot(*(xy - g.points[v])) <= d.params.trim_end + 1e-6
    again = d.line(2, seed=3)
    assert np.array_equal(ln.beziers, again.beziers)


def test_paper_make_is_the_same_bytes_for_the_same_seed(tmp_path):
    from dotpuzzle.cli.main import main
    from conftest import SAMPLES
    outs = []
    for k, seed in enumerate((5, 5, 6)):
        out = tmp_path / f"p{k}.svg"
        argv = ["make", str(SAMPLES / "chelsea.jpg"), "-o", str(tmp_path / f"p{k}.pdf"),
                "--svg", str(out), "--work-size", "400", "--seed", str(seed), "--paper",
                "--subject", "all", "--start", "40,40", "--end", "400,250"]
        assert main(argv) == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert (tmp_path / "p0.pdf").read_bytes() == (tmp_path / "p1.pdf").read_bytes()


# -- dotpuzzle serve --paper ------------------------------------------------------------

def test_serve_paper_gives_the_engine_the_papers_params(monkeypatch):
    pytest.importorskip("starlette")
    import dotpuzzle.web as web
    from dotpuzzle.cli.main import main
    from dotpuzzle.web import options as opt
    seen = {}
    monkeypatch.setattr(web, "serve", lambda *a, **kw: seen.update(kw) or 0)
    assert main(["serve", "--paper", "--set", "tau=0.5"]) == 0
    assert seen["paper"] is True and seen["sets"] == ("tau=0.5",)
    assert main(["serve"]) == 0 and seen["paper"] is False
    app = web.create_app(workers=1, warm=False, paper=True, sets=("tau=0.5",))
    opts = opt.parse({}, sets=app.state.sets)
    assert opt.params(opts) == dataclasses.replace(paper_params(), tau=0.5)
    assert opt.make_kwargs(opts)["params"] == opt.params(opts)
    assert app.state.sets[:len(paper_sets())] == paper_sets()
    plain = web.create_app(workers=1, warm=False)
    assert opt.params(opt.parse({}, sets=plain.state.sets)) == Params()


def test_paper_aux_trim_follows_lambda_unless_set():
    from dotpuzzle.api import params_from
    assert params_from(["lam=30"], paper=True).aux_trim == 30.0       # the paper: = lambda
    assert params_from(["lam=30", "aux_trim=5"], paper=True).aux_trim == 5.0
    assert params_from(["lam=30"]).aux_trim == params_from([]).aux_trim   # defaults: its own
