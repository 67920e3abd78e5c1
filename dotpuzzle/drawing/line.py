"""Stage 5, line: an Eulerian path into the continuous line at detail level d (paper 6).

1. Level of detail (6.1): every run of the path made only of edges above level d and
   auxiliary edges is replaced by the shortest path between its ends among the run's own
   vertices, drawn as an auxiliary connection. Level n keeps every contour edge.
2. Trimming (6.2): d_trim(e) = min(lambda, gamma l_e) (eq. 4); at each vertex
   t(v_i) = min(d_trim(e_(i-1)), d_trim(e_i)) (eq. 5), with d_trim = ``trim_end`` before the
   first and after the last edge; auxiliary edges are not trimmed and take d_trim =
   ``aux_trim`` (the paper's lambda, or 0 by default so that a contour running into an
   auxiliary connection, typically at a dead end, is drawn to its tip).
3. Curves (6.3): the trimmed edges, smoothed, are knots of one centripetal Catmull-Rom spline,
   so consecutive edges are joined by Catmull-Rom connecting curves; an auxiliary run becomes
   a curve from the end of the previous edge through its vertices to the start of the next;
   the second traversal of a duplicated edge runs through its curvature-change points, each
   inner one pushed sideways by a seeded random distance.
4. Curls and cusps (6.4): an edge immediately retraced becomes a curl when
   arccos|o_(i-1) . o_(i+2)| > ``curl_angle`` (eq. 6), else a cusp: two Catmull-Rom curves
   meeting at the tip with tangents perpendicular to the edge (curl) or rotated by
   ``cusp_rotation`` towards and away from it (cusp).
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from .curves import catmull_rom_bezier, flatten
from ..walk.fleury import Walk
from ..walk.graph import Graph
from ..params import Params
from ..polyline import arclength, length as polyline_length, resample, simplify

KNOT_SPACING = 6.0   # px between the knots an edge is resampled to


@dataclass(frozen=True)
class Line:
    """The continuous line at one detail level, in working pixels.

    Attributes
    ----------
    beziers : ndarray, shape (m, 4, 2)
        Consecutive cubic Bezier segments; each starts where the previous one ends.
    points : ndarray, shape (k, 2)
        The same line flattened, consecutive points at most 1 px apart.
    level : int
    features : tuple of (kind, x, y)
        Curl and cusp tips, for the puzzle's dots (which finds the corners itself).
    stats : dict
    jumps : tuple of ndarray, shape (k, 2)
        Each auxiliary connection's knots, from the contour point it leaves to the one it
        reaches (the line passes through both): where a puzzle's pencil may be lifted.
    """

    beziers: np.ndarray
    points: np.ndarray
    level: int
    features: tuple
    stats: dict
    jumps: tuple = ()

    @property
    def start(self):
        return self.points[0]

    @property
    def end(self):
        return self.points[-1]


def _smooth(poly, sigma):
    """Gaussian smoothing of a pixel polyline, ends pinned (the edge was split at corners)."""
    p = np.asarray(poly, float)
    if sigma <= 0 or len(p) < 5:
        return p
    q = gaussian_filter1d(p, sigma, axis=0, mode="nearest")
    # blend back to the true ends over a couple of sigmas
    n = len(p)
    k = np.arange(n)
    wgt = np.minimum(1.0, np.minimum(k, n - 1 - k) / (2 * sigma))[:, None]
    return wgt * q + (1 - wgt) * p


def _cut(poly, s0, s1):
    """The part of a polyline between arc lengths s0 and s1 (interpolated ends)."""
    s = arclength(poly)
    s0, s1 = max(0.0, s0), min(s[-1], s1)
    if s1 <= s0:
        m = 0.5 * (s0 + s1)
        pt = np.array([np.interp(m, s, poly[:, 0]), np.interp(m, s, poly[:, 1])])
        return np.vstack([pt, pt])
    inner = poly[(s > s0) & (s < s1)]
    a = [np.interp(s0, s, poly[:, 0]), np.interp(s0, s, poly[:, 1])]
    b = [np.interp(s1, s, poly[:, 0]), np.interp(s1, s, poly[:, 1])]
    return np.vstack([a, inner, b])


def _normal(d):
    return np.array([-d[1], d[0]])


def _unit(d):
    n = np.linalg.norm(d)
    return d / n if n > 0 else np.zeros(2)


def significant_edges(graph: Graph, level: int, count: int) -> np.ndarray:
    """A mask of the ``count`` most significant contour edges at ``level`` (for puzzles).

    Significance is length over level: long edges of coarse levels first. Duplicates follow
    nothing: they are left out, so a puzzle's line retraces nothing it need not.
    """
    cand = np.flatnonzero(~graph.aux & (graph.levels <= level) & (graph.dup_of < 0))
    score = graph.lengths[cand] / graph.levels[cand]
    keep = np.zeros(graph.n_edges, bool)
    keep[cand[np.argsort(-score, kind="stable")[:max(0, count)]]] = True
    return keep


def kept_span(walk: Walk, keep):
    """(first, last) walk positions of the edges in the mask ``keep``."""
    pos = np.flatnonzero(np.asarray(keep, bool)[walk.edges])
    return (int(pos[0]), int(pos[-1])) if len(pos) else (0, len(walk.edges) - 1)


def level_of_detail(graph: Graph, walk: Walk, level: int, keep=None):
    """Section 6.1: the walk at ``level`` as a list of steps.

    ``keep``, a mask over the edges, hides further edges beyond the level rule (the puzzle's
    simplification to its dot budget); hidden edges are treated like those above ``level``.

    Returns
    -------
    list of tuples
        ``("edge", e, forward)`` for a drawn edge, ``("aux", [v_i, ..., v_j])`` for an
        auxiliary connection through those vertices.
    """
    verts = walk.vertices(graph)
    hidden = graph.aux[walk.edges] | (graph.levels[walk.edges] > level)
    if keep is not None:
        hidden |= ~np.asarray(keep, bool)[walk.edges]
    inc = [[] for _ in range(graph.n_vertices)]
    for e, (a, b) in enumerate(zip(graph.u, graph.v)):
        inc[a].append(e)
        inc[b].append(e)
    lengths = graph.lengths
    steps = []
    i = 0
    m = len(walk.edges)
    while i < m:
        if not hidden[i]:
            steps.append(("edge", int(walk.edges[i]), bool(walk.forward[i])))
            i += 1
            continue
        j = i
        while j < m and hidden[j]:
            j += 1
        run = verts[i:j + 1]
        steps.append(("aux", _shortest_within(graph, inc, lengths, run)))
        i = j
    return steps


def _shortest_within(graph, inc, lengths, run):
    """Shortest path from run[0] to run[-1] in the subgraph induced by the run's vertices."""
    a, b = int(run[0]), int(run[-1])
    if a == b:
        return [a]
    allowed = set(int(v) for v in run)
    dist = {a: 0.0}
    prev = {}
    heap = [(0.0, a)]
    while heap:
        d, v = heapq.heappop(heap)
        if v == b:
            break
        if d > dist.get(v, np.inf):
            continue
        for e in inc[v]:
            o = int(graph.v[e] if graph.u[e] == v else graph.u[e])
            if o not in allowed:
                continue
            nd = d + lengths[e]
            if nd < dist.get(o, np.inf):
                dist[o] = nd
                prev[o] = v
                heapq.heappush(heap, (nd, o))
    out = [b]
    while out[-1] != a:
        out.append(prev[out[-1]])
    return out[::-1]


def trim_distances(kinds_lengths, params: Params):
    """Eqs. 4-5: (t at the start, t at the end) of every step.

    Parameters
    ----------
    kinds_lengths : list of (is_aux, length)
    """
    def d_trim(k):
        if k < 0 or k >= len(kinds_lengths):
            return params.trim_end
        aux, length = kinds_lengths[k]
        return params.aux_trim if aux else min(params.lam, params.gamma * length)

    out = []
    for k in range(len(kinds_lengths)):
        t0 = min(d_trim(k - 1), d_trim(k))
        t1 = min(d_trim(k), d_trim(k + 1))
        out.append((t0, t1))
    return out


def draw_line(graph: Graph, walk: Walk, level: int, params: Params = Params(),
              seed: int = 0, keep=None, span=None) -> Line:
    """The continuous line of ``walk`` at detail level ``level``.

    Parameters
    ----------
    graph : Graph
        The semi-Eulerized graph the walk runs on.
    walk : Walk
    level : int
        1..n; n draws every contour edge.
    params : Params
    seed : int
        Seeds the sideways shifts of duplicate edges.
    keep : ndarray of bool, optional
        Only these edges may be drawn (see :func:`significant_edges`).
    span : (i0, i1), optional
        Draw only the walk's steps i0..i1 (a puzzle leaves out the parts before its first and
        after its last kept edge). The line begins and ends exactly on the vertices where that
        stretch does, at every level.
    """
    rng = np.random.default_rng(seed)
    if span is not None:
        walk = _walk_span(graph, walk, span)
    steps = level_of_detail(graph, walk, level, keep)
    # trimming (eqs. 4-5) over the steps, auxiliary connections counting as auxiliary edges
    trims = trim_distances([(s[0] == "aux", 0.0 if s[0] == "aux" else graph.lengths[s[1]])
                            for s in steps], params)
    # the line begins and ends exactly on the walk's end vertices, at every level; or, the
    # paper's way, where its first and last edges are trimmed (an auxiliary connection is
    # not trimmed: it still leaves from or reaches the vertex)
    trimmed = params.line_ends == "trimmed"
    open_start = trimmed and bool(steps) and steps[0][0] == "edge"
    open_end = trimmed and bool(steps) and steps[-1][0] == "edge"
    pen = _Pen([] if open_start else [np.asarray(graph.points[walk.start], float)])
    _draw_steps(pen, graph, steps, trims, params, rng)
    if not open_end:
        pen.knots.append(np.asarray(graph.points[walk.end], float))
    if pen.jump is not None:
        pen.land(pen.knots[-1])
    pen.end_run(None, None)
    bz = _join_runs(pen.runs, graph, walk, params.spline_alpha)
    points = flatten(bz, 1.0)
    stats = {
        "line_length": polyline_length(points),
        "retraced_length": float(pen.retraced),
        "curls": pen.curls,
        "cusps": pen.cusps,
        "drawn_edges": sum(1 for s in steps if s[0] == "edge"),
        "auxiliary_runs": sum(1 for s in steps if s[0] == "aux"),
        "auxiliary_length": float(sum(polyline_length(np.array(j)) for j in pen.jumps)),
    }
    jumps = tuple(np.array(j, float) for j in pen.jumps)
    return Line(beziers=bz, points=points, level=level, features=tuple(pen.features), stats=stats,
                jumps=jumps)


def _draw_steps(pen, graph, steps, trims, params, rng):
    """Every step of the walk onto ``pen``, in order: auxiliary connections, curls and cusps
    (an edge and its immediate retrace), and drawn edges."""
    base = np.where(graph.dup_of >= 0, graph.dup_of, np.arange(graph.n_edges))
    pair_at = _retrace_pairs(steps, base)
    k = 0
    while k < len(steps):
        if steps[k][0] == "aux":
            pen.lift(_aux_knots(graph, steps[k][1], params))
            k += 1
            continue
        n0, runs0 = len(pen.knots), len(pen.runs)
        if k in pair_at:
            _draw_retrace(pen, graph, steps, trims, base, k, pair_at[k], params)
            k = pair_at[k] + 1
        else:
            _draw_edge(pen, graph, steps, trims, base, k, pair_at, params, rng)
            k += 1
        if pen.jump is not None:
            pen.land(_knot_at(pen, runs0, n0))


def _knot_at(pen, runs0, n0):
    """The knot a step drew first: ``n0`` knots into the run that was open before it."""
    knots = pen.runs[runs0][0] if len(pen.runs) > runs0 else pen.knots
    return np.array(knots[min(n0, len(knots) - 1)], float)


@dataclass
class _Pen:
    """The line while it is drawn: the knots of the current run of the spline, the runs done.

    A run ends at each curl or cusp tip, where the curve's tangent is set rather than smooth.
    """

    knots: list
    runs: list = field(default_factory=list)  # [knots (k, 2), start tangent, end tangent, straight]
    straight: list = field(default_factory=list)  # i: the current run's span i..i+1 is straight
    start_tangent: object = None                  # of the current run
    features: list = field(default_factory=list)  # (kind, x, y) of curl and cusp tips
    jumps: list = field(default_factory=list)     # knots of each auxiliary connection
    jump: object = None       # (knot it leaves, [knots]) of one waiting for the knot it reaches
    seen: set = field(default_factory=set)        # base edges drawn once already
    retraced: float = 0.0
    curls: int = 0
    cusps: int = 0

    def end_run(self, tangent_in, tangent_out):
        """Close the current run, reaching its last knot along ``tangent_in``; the next one
        leaves along ``tangent_out``."""
        self.runs.append([np.array(self.knots), self.start_tangent, tangent_in, self.straight])
        self.start_tangent = tangent_out
        self.straight = []

    def trace(self, points):
        """Draw ``points`` as a polyline of their own: straight spans between them (6.3)."""
        i0 = len(self.knots)
        self.knots.extend(points)
        self.straight.extend(range(i0, len(self.knots) - 1))

    def lift(self, via):
        """Draw through the knots ``via`` of an auxiliary connection, where the pencil may be
        lifted: a jump from the last knot drawn, until :meth:`land`."""
        if self.jump is None:
            self.jump = (np.array(self.knots[-1], float), [])
        self.jump[1].extend(via)
        self.knots.extend(via)

    def land(self, knot):
        """The waiting auxiliary connection reaches ``knot``."""
        self.jumps.append((self.jump[0], *self.jump[1], knot))
        self.jump = None


def _walk_span(graph, walk, span):
    """The walk's steps i0..i1 as a walk of their own."""
    i0, i1 = int(span[0]), int(span[1])
    verts = walk.vertices(graph)
    return Walk(walk.edges[i0:i1 + 1], walk.forward[i0:i1 + 1], int(verts[i0]),
                int(verts[i1 + 1]))


def _course(graph, e, fwd):
    """Edge e's polyline in the direction of travel."""
    p = np.asarray(graph.polylines[e], float)
    return p if fwd else p[::-1]


def _direction_at(graph, step, at_start):
    """o of a step's edge at its start or end vertex, pointing away from that vertex."""
    if step is None or step[0] != "edge":
        return None
    e, fwd = step[1], step[2]
    end = 0 if (fwd == at_start) else 1
    return graph.end_directions[e, end]


def _retrace_pairs(steps, base):
    """{k: k + 1} for each edge step followed at once by its retrace (same base edge, back
    again): a curl or a cusp (6.4)."""
    pair_at = {}
    for k in range(len(steps) - 1):
        a, b = steps[k], steps[k + 1]
        if a[0] == b[0] == "edge" and base[a[1]] == base[b[1]] and a[2] != b[2] \
                and k - 1 not in pair_at and (k - 1) not in pair_at.values():
            pair_at[k] = k + 1
    return pair_at


def _aux_knots(graph, run, params):
    """The knots of an auxiliary connection through the vertices ``run``.

    "A new curve from the last point of the previous edge to the first point of the next one"
    (6.3): through the run's vertices only where its course bends far from that direct curve,
    so hidden detail does not come back as wobbles.
    """
    via = graph.points[run]
    if len(via) > 2:
        via = simplify(via, params.aux_tolerance)
    return via[1:-1]


def _connection_directions(pen, graph, steps, trims, k, k2, params):
    """o_(i-1) and o_(i+2) of eq. 6 where a neighbour of the retraced pair k..k2 is an
    auxiliary connection: the connection's own direction at the pair's base vertex, towards
    the point it comes from (the last knot drawn) or goes to (its first knot: a vertex it
    passes, or the first point of the edge after it). None at the line's ends."""
    e, fwd = steps[k][1], steps[k][2]
    base_pt = np.asarray(_course(graph, e, fwd)[0], float)
    prev_o = next_o = None
    if k > 0 and steps[k - 1][0] == "aux" and len(pen.knots):
        prev_o = _unit(np.asarray(pen.knots[-1], float) - base_pt)
    if k2 + 1 < len(steps) and steps[k2 + 1][0] == "aux":
        via = _aux_knots(graph, steps[k2 + 1][1], params)
        if len(via):
            to = via[0]
        elif k2 + 2 < len(steps):
            nxt = steps[k2 + 2]
            p = _smooth(_course(graph, nxt[1], nxt[2]), params.smooth_sigma)
            to = _cut(p, trims[k2 + 2][0], polyline_length(p))[0]
        else:
            to = graph.points[steps[k2 + 1][1][-1]]
        next_o = _unit(np.asarray(to, float) - base_pt)
    # a connection that starts where the pair does has no direction
    return tuple(None if o is None or not o.any() else o for o in (prev_o, next_o))


def _retrace_turn(pen, graph, steps, trims, k, k2, fwd_dir, params):
    """Eq. 6 at the edge of steps k..k2 retraced: whether it is a curl, the side it loops
    to, and the tangents in and out of its tip."""
    nrm = _normal(fwd_dir)
    prev_o = _direction_at(graph, steps[k - 1], False) if k > 0 else None
    next_o = _direction_at(graph, steps[k2 + 1], True) if k2 + 1 < len(steps) else None
    if params.curl_neighbour == "connection":
        aux_prev, aux_next = _connection_directions(pen, graph, steps, trims, k, k2, params)
        prev_o = aux_prev if prev_o is None else prev_o
        next_o = aux_next if next_o is None else next_o
    if prev_o is not None and next_o is not None:
        dot = abs(float(prev_o @ next_o))
        ang = math.degrees(math.acos(min(1.0, dot)))
    else:
        ang = 90.0
    side = prev_o if prev_o is not None else (next_o if next_o is not None else nrm)
    if nrm @ side > 0:
        nrm = -nrm          # loop away from the neighbouring edges
    curl = ang > params.curl_angle
    if curl:
        return True, nrm, nrm, nrm
    r = math.radians(params.cusp_rotation)
    return (False, nrm, math.cos(r) * nrm + math.sin(r) * fwd_dir,
            math.cos(r) * nrm - math.sin(r) * fwd_dir)


def _draw_retrace(pen, graph, steps, trims, base, k, k2, params):
    """Steps k and k2 = k + 1, an edge out to its tip and straight back: a curl or a cusp."""
    e, fwd = steps[k][1], steps[k][2]
    t0, t_end = trims[k][0], trims[k2][1]
    p = _smooth(_course(graph, e, fwd), params.smooth_sigma)
    out_leg = _cut(p, t0, polyline_length(p))
    back_leg = _cut(p[::-1], 0.0, polyline_length(p) - t_end)
    tip = p[-1]
    fwd_dir = _unit(p[-1] - _cut(p, max(0.0, polyline_length(p) - 8.0), polyline_length(p))[0])
    curl, nrm, tan_in, tan_out = _retrace_turn(pen, graph, steps, trims, k, k2, fwd_dir,
                                               params)
    length = polyline_length(p)
    width = min(params.curl_width * length, params.lam) if curl \
        else min(0.5 * params.curl_width * length, params.lam)
    if curl:
        pen.curls += 1
    else:
        pen.cusps += 1
    pen.features.append(("curl" if curl else "cusp", float(tip[0]), float(tip[1])))
    pen.knots.extend(resample(out_leg, KNOT_SPACING)[0][:-1])
    pen.knots.append(tip)
    pen.end_run(tan_in, tan_out)
    # the way back, pushed to the loop's side, fading out towards the base
    back = resample(back_leg, KNOT_SPACING)[0]
    s = arclength(back)
    fade = np.sin(np.clip(s / max(s[-1], 1e-9), 0, 1) * math.pi) ** 0.7
    fade[0] = 0.0
    back = back + np.outer(fade * width, nrm)
    pen.knots = list(back)
    pen.seen.add(base[e])
    pen.retraced += graph.lengths[e]


def _draw_edge(pen, graph, steps, trims, base, k, pair_at, params, rng):
    """Step k, a drawn edge: trimmed, through its corner with the previous edge if sharp, and
    shifted sideways if it is a duplicate's second traversal."""
    st = steps[k]
    e, fwd = st[1], st[2]
    t0, t1 = trims[k]
    p = _smooth(_course(graph, e, fwd), params.smooth_sigma)
    seg = _cut(p, t0, polyline_length(p) - t1)
    if k > 0 and steps[k - 1][0] == "edge" and (k - 1) not in pair_at.values():
        # a sharp turn between two drawn edges: the connecting curve goes through the
        # vertex itself, so the corner is drawn rather than cut
        o_prev, o_cur = _direction_at(graph, steps[k - 1], False), _direction_at(graph, st, True)
        turn = math.degrees(math.acos(float(np.clip(-(o_prev @ o_cur), -1, 1))))
        if turn > params.corner_keep:
            pen.knots.append(np.asarray(_course(graph, e, fwd)[0], float))
    if base[e] in pen.seen:
        pen.knots.extend(_duplicate_knots(seg, params, rng))
        pen.retraced += graph.lengths[e]
    elif params.edge_curves == "polyline":
        pen.trace(simplify(seg, 1e-6))    # as detected: only collinear points dropped
    else:
        pen.knots.extend(resample(seg, KNOT_SPACING)[0])
    pen.seen.add(base[e])


def _duplicate_knots(seg, params, rng):
    """A duplicate edge's knots: its curvature-change points, the inner ones each pushed
    sideways by a seeded random distance."""
    ctrl = simplify(seg, params.duplicate_tolerance)
    if len(ctrl) < 3 and polyline_length(seg) > 4 * KNOT_SPACING:
        ctrl = resample(seg, polyline_length(seg) / 3)[0]
    if len(ctrl) > 2:
        tang = np.gradient(ctrl, axis=0)
        nn = np.array([_normal(_unit(t)) for t in tang])
        shift = rng.uniform(-params.duplicate_offset, params.duplicate_offset, len(ctrl))
        shift[0] = shift[-1] = 0.0
        ctrl = ctrl + nn * shift[:, None]
    return ctrl


def _join_runs(runs, graph, walk, alpha=0.5):
    """The runs' Catmull-Rom splines (``alpha``: 0 uniform, 0.5 centripetal) as one sequence
    of Bezier segments, each run continuing from where the previous one ended (a shared tip
    knot); spans marked straight (edges traced as polylines) are straight segments."""
    beziers = []
    for i, (kn, t_start, t_end, straight) in enumerate(runs):
        if i > 0:
            kn = np.vstack([runs[i - 1][0][-1:], kn])
            straight = [j + 1 for j in straight]
        mask = None
        if straight:
            mask = np.zeros(max(len(kn) - 1, 0), bool)
            mask[straight] = True
        bz = catmull_rom_bezier(kn, alpha, t_start, t_end, straight=mask)
        if len(bz):
            beziers.append(bz)
    if beziers:
        return np.concatenate(beziers)
    # a single point of a line (nothing drawable): a zero-length segment at the start vertex
    v = graph.points[walk.start] if graph.n_vertices else np.zeros(2)
    return np.repeat(np.asarray(v, float)[None, None, :], 4, axis=1)
