"""Exactly K dots where the shape turns (puzzle/chords.py): known answers and optimality."""
import itertools

import numpy as np
import pytest

from dotpuzzle.puzzle.chords import optimal_dots


def dense(corners, per_side=200):
    corners = np.asarray(corners, float)
    parts = [a + (b - a) * np.linspace(0, 1, per_side, endpoint=False)[:, None]
             for a, b in zip(corners[:-1], corners[1:])]
    return np.vstack(parts + [corners[-1:]])


def test_a_square_gets_its_corners():
    square = dense([[0, 0], [100, 0], [100, 100], [0, 100], [0, 0]])
    xy, at = optimal_dots(square, 5, 3.0)
    assert np.allclose(xy, [[0, 0], [100, 0], [100, 100], [0, 100], [0, 0]], atol=1e-6)
    assert np.allclose(at, [0, 100, 200, 300, 400], atol=1e-6)


def test_an_l_shape_keeps_its_inner_corner():
    ell = dense([[0, 0], [0, 80], [60, 80], [60, 70], [10, 70], [10, 0]])
    xy, _ = optimal_dots(ell, 6, 3.0)
    assert np.allclose(xy, [[0, 0], [0, 80], [60, 80], [60, 70], [10, 70], [10, 0]], atol=1e-6)


@pytest.mark.parametrize("k", [10, 30, 75, 140])
def test_exactly_k_dots_and_the_gap(k):
    th = np.linspace(0, 2 * np.pi, 3000)
    circle = np.column_stack([80 * np.cos(th), 80 * np.sin(th)])
    xy, at = optimal_dots(circle, k, 3.0)
    assert len(xy) == k
    assert np.all(np.diff(at) > 0)
    assert np.hypot(*np.diff(xy, axis=0).T).min() >= 3.0 - 1e-9
    # on a circle the best polygon is regular, up to the candidates' spacing (0.5 mm here)
    sides = np.hypot(*np.diff(xy, axis=0).T)
    assert sides.max() - sides.min() <= 0.51


def test_forced_points_are_dots():
    line = dense([[0, 0], [200, 0]], 400)
    xy, _ = optimal_dots(line, 4, 3.0, forced=[137])
    assert any(np.allclose(p, line[137]) for p in xy)


def test_infeasible_gap_is_refused():
    line = dense([[0, 0], [20, 0]], 100)
    with pytest.raises(ValueError):
        optimal_dots(line, 10, 3.0)


def _cost(p, idx):
    total = 0.0
    for a, b in zip(idx[:-1], idx[1:]):
        v = p[b] - p[a]
        w = p[a + 1:b] - p[a]
        total += float(((w[:, 0] * v[1] - w[:, 1] * v[0]) ** 2).sum() / (v @ v))
    return total


def test_optimal_against_every_choice():
    rng = np.random.default_rng(4)
    p = np.cumsum(rng.normal(size=(14, 2)) * 10, axis=0)
    xy, at = optimal_dots(p, 5, 0.0, step=0)      # candidates: the points themselves
    s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    idx = [int(np.argmin(abs(s - a))) for a in at]
    best = min(_cost(p, (0,) + c + (13,)) for c in itertools.combinations(range(1, 13), 3))
    assert _cost(p, idx) == pytest.approx(best, rel=1e-9)


def _ref_optimal_vertices(p, k, span, min_gap, lower, pinned):
    """PV eq. 2 vertex count by vertex count, E(a, b) computed where it is needed."""
    from dotpuzzle.puzzle._chords import chord_error as _chord_error, prefix_sums as _prefix_sums
    n = len(p)
    s = _prefix_sums(p)
    cost = np.full((k, n), np.inf)
    back = np.full((k, n), -1)
    cost[0, 0] = 0.0
    for j in range(1, k):
        for b in range(j, n - (k - 1 - j)):
            best, arg = np.inf, -1
            for a in range(max(lower[b], b - span, 0), b):
                if cost[j - 1, a] == np.inf:
                    continue
                if np.sum((p[b] - p[a]) ** 2) < min_gap ** 2 and not (pinned[a] and pinned[b]):
                    continue
                c = cost[j - 1, a] + _chord_error(p, s, a, b)
                if c < best:
                    best, arg = c, a
            cost[j, b], back[j, b] = best, arg
    if cost[k - 1, n - 1] == np.inf:
        return np.zeros(0, np.int64)
    out, b = [], n - 1
    for j in range(k - 1, -1, -1):
        out.append(b)
        b = back[j, b]
    return np.array(out[::-1])


@pytest.mark.parametrize("seed", range(4))
def test_optimal_vertices_kernel_against_the_count_by_count_search(seed):
    from dotpuzzle.puzzle.chords import _optimal_vertices
    rng = np.random.default_rng(seed)
    n, k = 120, [5, 12, 30, 60][seed]
    p = np.cumsum(rng.normal(0, 1.0, (n, 2)), axis=0)
    lower = np.zeros(n, np.int64)
    pinned = np.zeros(n, bool)
    pinned[[0, n - 1, 50]] = True
    lower[51:] = 50
    span, gap = max(16, 10 * n // (k - 1)), 0.8
    got = _optimal_vertices(p, k, span, gap, lower, pinned)
    want = _ref_optimal_vertices(p, k, span, gap, lower, pinned)
    assert len(got) == k and np.array_equal(got, want)


@pytest.mark.parametrize("seed", range(6))
def test_optimal_vertices_kernel_keeps_the_first_least_where_chords_tie_or_cannot_be_drawn(seed):
    # points on a lattice (equal errors: the first least chord must be kept, as the count by
    # count search keeps it), short spans and wide gaps (points no path reaches, chords too
    # short): the kernel visits only the chords that can win, and must find the same vertices
    from dotpuzzle.puzzle.chords import _optimal_vertices
    rng = np.random.default_rng(100 + seed)
    n, k = 90, [18, 13, 20, 30, 12, 25][seed]
    p = np.round(np.cumsum(rng.normal(0, 1.5, (n, 2)), axis=0))
    lower = np.zeros(n, np.int64)
    pinned = np.zeros(n, bool)
    pinned[[0, n - 1, 40]] = True
    lower[41:] = 40
    span, gap = [6, 8, 10, 12, 30, 7][seed], [0.0, 1.0, 2.5, 1.5, 4.0, 2.0][seed]
    got = _optimal_vertices(p, k, span, gap, lower, pinned)
    want = _ref_optimal_vertices(p, k, span, gap, lower, pinned)
    assert np.array_equal(got, want)
    assert len(want) == k


def _every_offender(xy, gap, clear):
    """:func:`chords._offenders` from the K x K distances and every chord."""
    from dotpuzzle.puzzle import chords
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    want = {(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(d < gap)))}
    for i in range(len(xy) - 1):
        dist = chords._to_segment(xy, xy[i], xy[i + 1])
        dist[[i, i + 1]] = np.inf
        for j in np.flatnonzero(dist < clear):
            end = i if d[j, i] <= d[j, i + 1] else i + 1
            want.add((min(int(j), end), max(int(j), end)))
    return sorted(want)


@pytest.mark.parametrize("seed", range(3))
def test_offenders_against_every_chord(seed):
    """Only the chords a dot comes near are measured in numpy: the same pairs as all."""
    from dotpuzzle.puzzle import chords
    rng = np.random.default_rng(seed)
    xy = np.cumsum(rng.normal(0, 1.5, (150, 2)), axis=0)
    gap, clear = 0.8, 0.6
    got = chords._offenders(xy, gap, clear)
    assert got == _every_offender(xy, gap, clear) and len(got) > 5


@pytest.mark.parametrize("gap", [0.75, 1.25])
def test_offenders_leave_dots_exactly_the_gap_apart(gap):
    """Dots on a grid of quarter millimetres, many pairs exactly ``gap`` apart (0.75 along
    an axis, 1.25 as 0.75 by 1): closer than the gap offends, exactly the gap does not."""
    from dotpuzzle.puzzle import chords
    rng = np.random.default_rng(7)
    xy = np.round(np.cumsum(rng.normal(0, 1.5, (200, 2)), axis=0) * 4) / 4
    clear = 0.2
    got = chords._offenders(xy, gap, clear)
    assert got == _every_offender(xy, gap, clear)
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    ties = {(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(d == gap, 1)))}
    assert len(ties - set(got)) >= 5 and any(d[i, j] < gap for i, j in got)


def test_first_fit_and_spot_against_every_distance():
    """The box tests only skip distances that cannot count: the same spots as measuring all."""
    from dotpuzzle.puzzle import chords
    rng = np.random.default_rng(7)
    turn = np.cumsum(rng.normal(0, 0.12, 900))
    q = np.cumsum(0.25 * np.column_stack([np.cos(turn), np.sin(turn)]), axis=0)
    idx = np.arange(0, 900, 15)
    xy = q[idx]
    gap, clear = 1.2, 0.9
    found = []

    def seg(px, py, ax, ay, bx, by):    # the kernels' distance to a segment, in Python
        abx, aby = bx - ax, by - ay
        t = min(max(((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-12),
                    0.0), 1.0)
        return np.hypot(ax + t * abx - px, ay + t * aby - py)

    def crowds(px, py, skip, a, b):
        return any(m != skip and np.hypot(*(xy[m] - (px, py))) < gap for m in range(len(xy))) \
            or any(m not in (skip, a, b) and (seg(*xy[m], *xy[a], px, py) < clear
                                              or seg(*xy[m], px, py, *xy[b]) < clear)
                   for m in range(len(xy)))

    def near(px, py, s0, s1):
        return any(m not in (s0, s1) and seg(px, py, *xy[m], *xy[m + 1]) < clear
                   for m in range(len(xy) - 1))

    at = rng.integers(1, 890, 300)
    spots, after = q[at], np.searchsorted(idx, at) - 1     # a spot between its chord's ends
    want = next((s for s in range(300) if not crowds(*spots[s], -1, after[s], after[s] + 1)
                 and not near(*spots[s], after[s], -1)), -1)
    assert chords._first_fit(spots, after, xy, gap, clear) == want
    found.append(want)
    for j in range(1, len(idx) - 1, 5):
        if j % 2:                 # dot j too near the one before: it has to move
            idx = idx.copy()
            idx[j] = idx[j - 1] + 3
            xy = q[idx]
        lo, hi = idx[j - 1] + 1, idx[j + 1] - 1
        order = sorted(range(lo, hi + 1), key=lambda c: (abs(c - idx[j]), c))
        want = next((c for c in order if not crowds(*q[c], j, j - 1, j + 1)
                     and not near(*q[c], j - 1, j)), idx[j])
        assert chords._spot(q, idx, j, lo, hi, gap, clear) == want
        found.append(want != idx[j])
    assert found[0] >= 0 and any(found[1:]) and not all(found[1:])


def test_drop_offenders_leaves_no_two_dots_too_close_and_keeps_the_ends():
    from dotpuzzle.puzzle.chords import drop_offenders
    # a hairpin: out along y = 0 and back along y = 2, dots every 2.5 mm on both runs, so the
    # dots of the two runs face each other 2 mm apart, under the 2.3 mm the rule asks
    out = np.column_stack([np.linspace(0, 40, 161), np.zeros(161)])
    back = np.column_stack([np.linspace(40, 10, 121), np.full(121, 2.0)])
    q = np.vstack([out, back])
    idx = np.arange(0, len(q), 10)               # 2.5 mm along each run
    idx[-1] = len(q) - 1
    tags = np.zeros(len(idx), np.int64)
    tags[5] = 1                                   # a jump's dot goes only if it must
    def too_close(ix):
        d = np.hypot(*(q[ix][:, None] - q[ix][None]).transpose(2, 0, 1))
        return (d[np.triu_indices(len(ix), 1)] < 2.3).sum()
    assert too_close(idx) > 0
    kept, kept_tags = drop_offenders(q, idx, 2.3, tags)
    assert too_close(kept) == 0
    assert kept[0] == idx[0] and kept[-1] == idx[-1]
    assert set(kept) <= set(idx) and np.all(np.diff(kept) > 0)
    assert 2 < len(kept) < len(idx)
    assert 1 in kept_tags


def _hairpin_and_tail():
    # out along y = 0, back along y = 2 (the two runs too close for dots facing each other),
    # then down a free tail of 60 mm where there is room
    out = np.column_stack([np.linspace(0, 40, 161), np.zeros(161)])
    back = np.column_stack([np.linspace(40, 10, 121), np.full(121, 2.0)])
    tail = np.column_stack([np.full(241, 10.0), np.linspace(2, 62, 241)])
    return np.vstack([out, back[1:], tail[1:]])


def test_refill_puts_the_dropped_dots_where_there_is_room_and_keeps_every_rule():
    from dotpuzzle.puzzle.chords import _offenders, drop_offenders, refill_dots, spread_dots
    q = _hairpin_and_tail()
    idx = np.concatenate([np.arange(0, 281, 10), np.arange(300, len(q), 20)])
    idx[-1] = len(q) - 1
    k, gap, clear = len(idx), 2.3, 1.0
    # as _shape_dots has it: spread, the dots that cannot be parted dropped
    spread, spread_tags = spread_dots(q, idx, gap, clear)
    kept, tags = drop_offenders(q, spread, gap, spread_tags)
    assert _offenders(q[kept], gap, clear) == []
    # and a few more gone from the tail, as if its dots had been dropped too
    kept, tags = np.delete(kept, [-3, -5, -7]), np.delete(tags, [-3, -5, -7])
    # the widest gap left is a jump (the dot before it leaves, the one after it is reached):
    # no dot goes inside it
    jump = int(np.argmax(np.diff(kept)))
    tags[jump], tags[jump + 1] = -1, 1
    full, full_tags = refill_dots(q, kept, k, gap, clear, tags)
    assert len(full) == k and np.all(np.diff(full) > 0)
    assert set(kept) <= set(full) and full[0] == idx[0] and full[-1] == idx[-1]
    assert not np.any(full_tags[~np.isin(full, kept)])
    assert np.array_equal(full_tags[np.isin(full, kept)], tags)
    assert not np.any((full > kept[jump]) & (full < kept[jump + 1]))
    assert _offenders(q[full], gap, clear) == []
    # asked for more than the line has room for: as many as fit, the rules still kept
    more, _ = refill_dots(q, kept, 10 ** 4, gap, clear)
    assert k < len(more) < 10 ** 4 and _offenders(q[more], gap, clear) == []


def test_trim_takes_out_the_dots_least_needed_and_keeps_ends_and_jumps():
    from dotpuzzle.puzzle.chords import trim_dots
    square = dense([[0, 0], [100, 0], [100, 100], [0, 100]], per_side=400)
    idx = np.arange(0, len(square), 40)
    idx[-1] = len(square) - 1
    corners = [0, 400, 800, 1200]
    assert set(corners) <= set(idx)
    tags = np.zeros(len(idx), np.int64)
    tags[2], tags[3] = -1, 1                    # a jump from dot 2 to dot 3
    cut, cut_tags = trim_dots(square, idx, 6, 1.0, tags)
    # down to the ends, the two corners, and the jump's two dots: dots along a side cost
    # nothing
    assert list(cut) == [0, idx[2], idx[3], 400, 800, 1200]
    assert list(cut_tags) == [0, -1, 1, 0, 0, 0]
    assert len(trim_dots(square, idx, len(idx) + 3, 1.0)[0]) == len(idx)


def test_trim_keeps_a_dot_whose_chords_keep_another_dot_clear():
    from dotpuzzle.puzzle.chords import trim_dots
    # a shallow V (its dot 1 mm off the straight) on the way out; the line comes back to end
    # 0.3 mm above the V's straight: dropping the V's dot, the cheapest of the dots not on a
    # straight stretch, would put its chord 0.3 mm from the last dot
    v = dense([[0, 0], [5, 0], [10, -1], [15, 0], [20, 0], [20, 5], [10, 5], [10, 0.3]], 40)
    idx = np.arange(0, len(v), 40)
    cut, _ = trim_dots(v, idx, len(idx) - 3, 1.0)
    assert len(cut) == len(idx) - 3
    assert 80 in cut                           # the V's dot stays
    assert 40 not in cut and 120 not in cut    # its neighbours, cheaper, go


def test_dots_shrink_where_two_runs_of_the_line_are_too_close_for_them():
    # a hairpin: 60 mm out along y = 0 and back along y = 1.6. At the classroom's 0.9 mm dots
    # (2.3 mm apart) the two runs' dots cannot face each other, so 40 do not fit; at 0.45 mm
    # (1.4 mm apart) they do. A straight line as long keeps the template's dots.
    from types import SimpleNamespace
    from dotpuzzle.puzzle.layout import DOT_GAP_MM, MIN_DOT_RADIUS_MM, _Geometry, _sized
    from dotpuzzle.puzzle.template import load_template
    tpl = load_template("classroom")
    g = _Geometry.of(tpl)
    out = np.column_stack([np.linspace(0, 60, 241), np.zeros(241)])
    back = np.column_stack([np.linspace(60, 0, 241), np.full(241, 1.6)])
    hairpin = np.vstack([out, back[1:]])
    line, same = SimpleNamespace(jumps=()), (lambda xy: xy)
    small, (_, q, idx, _, _) = _sized(hairpin, 40, line, same, g, tpl, False)
    assert MIN_DOT_RADIUS_MM <= small.radius < g.radius and len(idx) == 40
    xy = q[idx]
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert d[np.triu_indices(len(xy), 1)].min() >= 2 * small.radius + DOT_GAP_MM
    straight = np.column_stack([np.linspace(0, 120, 481), np.zeros(481)])
    kept, (_, _, idx, _, _) = _sized(straight, 40, line, same, g, tpl, False)
    assert kept == g and len(idx) == 40
    # the hairpin with a free tail of 100 mm: the dots its two runs cannot carry go on the
    # tail, at the template's size
    tail = np.column_stack([np.zeros(400), np.linspace(1.85, 101.6, 400)])
    kept, (_, q, idx, _, _) = _sized(np.vstack([hairpin, tail]), 60, line, same, g, tpl, False)
    assert kept == g and len(idx) == 60
    xy = q[idx]
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert d[np.triu_indices(len(xy), 1)].min() >= 2 * g.radius + DOT_GAP_MM
