"""The label search's compiled kernels (_labels.pyx) against the straightforward numpy/Python computation they
replaced: same overlaps, same allowed boxes, and the same moves from the same random numbers."""
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dotpuzzle.puzzle import labels as L


def _case(seed, k=60, side=40.0):
    """k dots on a random walk in a small square, numbers of 1-3 digits at 7 pt."""
    rng = np.random.default_rng(seed)
    xy = np.cumsum(rng.normal(0, 2.0, (k, 2)), axis=0)
    xy = (xy - xy.min(0)) / np.ptp(xy, 0).max() * side + 10
    sizes = np.column_stack([rng.choice([1.3, 2.6, 3.9], k), np.full(k, 1.8)])
    line = np.vstack([np.linspace(a, b, 8) for a, b in zip(xy[:-1], xy[1:])])
    return xy, sizes, 0.6, (8.0, 8.0, side + 12, side + 12), line


def _ref_allowed(flat, xy, radii, area):
    """Every box against every dot."""
    x0, y0, x1, y1 = area
    ok = (flat[:, 0] >= x0) & (flat[:, 1] >= y0) & (flat[:, 2] <= x1) & (flat[:, 3] <= y1)
    hits = L._circle_hits_box(flat[:, None, :], xy[None], radii[None])
    return ok & ~hits.any(axis=1)


def _ref_conflicts(flat, owner, allowed):
    """Every pair of allowed boxes of different dots."""
    a, b = np.nonzero(np.triu(np.ones((len(flat),) * 2, bool), 1)
                      & allowed[:, None] & allowed[None])
    A, B = flat[a], flat[b]
    hit = (owner[a] != owner[b]) & (A[:, 0] < B[:, 2]) & (B[:, 0] < A[:, 2]) \
        & (A[:, 1] < B[:, 3]) & (B[:, 1] < A[:, 3])
    out = [set() for _ in range(len(flat))]
    for i, j in zip(a[hit], b[hit]):
        out[i].add(j)
        out[j].add(i)
    return out


def _ref_search(cost, conf, n_ok, seed, steps):
    """The greedy start, annealing and settling, one numpy call per move."""
    k, C = cost.shape
    choice, overlap = np.full(k, -1), np.zeros(k * C, np.int64)

    def choose(i, c):
        if choice[i] >= 0:
            overlap[conf[i * C + choice[i]]] -= 1
        choice[i] = c
        if c >= 0:
            overlap[conf[i * C + c]] += 1

    def energies(i):
        return cost[i] + L.OVERLAP_PENALTY * overlap[i * C:(i + 1) * C]

    for i in np.argsort(n_ok, kind="stable"):
        if n_ok[i]:
            choose(i, int(np.argmin(energies(i))))
    rng = np.random.default_rng(seed)
    movable = np.flatnonzero(n_ok > 1)
    for t in range(steps):
        temp = 20.0 * (0.05 / 20.0) ** (t / max(steps - 1, 1))
        i = int(movable[rng.integers(len(movable))])
        opts = np.flatnonzero(np.isfinite(cost[i]))
        c = int(opts[rng.integers(len(opts))])
        cur = choice[i]
        if c == cur:
            continue
        choose(i, -1)
        d = energies(i)[c] - energies(i)[cur]
        choose(i, c if d <= 0 or rng.random() < math.exp(-d / temp) else cur)
    for _ in range(3):
        changed = False
        for i in movable:
            cur = choice[i]
            choose(i, -1)
            c = int(np.argmin(energies(i)))
            choose(i, c)
            changed |= c != cur
        if not changed:
            break
    return choice, overlap, rng.bit_generator.state


def _setup(seed):
    xy, sizes, radius, area, line = _case(seed)
    cand, base = L.candidate_boxes(xy, sizes, radius)
    k, C = cand.shape[:2]
    flat = cand.reshape(-1, 4)
    owner = np.repeat(np.arange(k), C)
    radii = L.dot_radii(k, radius, {0: 1.2})
    allowed = L.allowed_boxes(flat, xy, radii, area)
    cost, _ = L.label_costs(base, flat, allowed, line, 0.25)
    return xy, radii, area, flat, owner, allowed, cost.reshape(k, C)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_allowed_and_conflicts_match_brute_force(seed):
    xy, radii, area, flat, owner, allowed, _ = _setup(seed)
    assert np.array_equal(allowed, _ref_allowed(flat, xy, radii, area))
    assert 0 < allowed.sum() < len(allowed)
    ptr, nbr = L.conflicts(flat, owner, allowed)
    ref = _ref_conflicts(flat, owner, allowed)
    got = [set(nbr[ptr[j]:ptr[j + 1]].tolist()) for j in range(len(flat))]
    assert all(len(nbr[ptr[j]:ptr[j + 1]]) == len(got[j]) for j in range(len(flat)))
    assert got == ref
    assert sum(map(len, ref)) > 0


def _greedy(seed):
    """A greedy start on the random case of ``seed``: (choice, conflicts as lists, n_ok,
    the annealing's steps, cost)."""
    *_, flat, owner, allowed, cost = _setup(seed)
    k, C = cost.shape
    ptr, nbr = L.conflicts(flat, owner, allowed)
    conf = [nbr[ptr[j]:ptr[j + 1]] for j in range(len(flat))]
    n_ok = np.isfinite(cost).sum(axis=1)
    steps = 15 * int((n_ok > 1).sum()) + 1000
    ch = L.Choice(cost, ptr, nbr, np.full(k, -1), np.zeros(k * C, np.int64))
    L.greedy_start(ch, n_ok)
    return ch, conf, n_ok, steps, cost


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_search_kernels_make_the_same_moves(seed):
    ch, conf, n_ok, steps, cost = _greedy(seed)
    k, C = cost.shape
    rng = np.random.default_rng(seed)
    movable = np.flatnonzero(n_ok > 1)
    L.anneal(ch, movable, rng, steps)
    L.settle(ch, movable)
    choice, overlap, state = _ref_search(cost, conf, n_ok, seed, steps)
    assert np.array_equal(ch.choice, choice)
    assert np.array_equal(ch.overlap, overlap)
    assert rng.bit_generator.state == state          # the same random numbers, no more
    # seeds 1 and 2 end with overlaps left, so that the penalty is exercised
    assert seed == 0 or (ch.overlap[np.arange(k) * C + ch.choice] > 0).any()


def test_search_kernels_detect_a_different_move():
    """The comparison above can fail: one step fewer changes the state."""
    ch, conf, n_ok, steps, cost = _greedy(0)
    rng = np.random.default_rng(0)
    L.anneal(ch, np.flatnonzero(n_ok > 1), rng, steps - 1)
    *_, state = _ref_search(cost, conf, n_ok, 0, steps)
    assert rng.bit_generator.state != state


def test_kernel_draws_are_numpys_generator_draws():
    """The compiled kernels' integers(0, n) and random() read PCG64's raw words as numpy's
    Generator does: the kept 32-bit half, Lemire's rejection (n just above 2**31 rejects
    half its draws), no draw for n == 1; interleaved, from a stream already mid-word."""
    from dotpuzzle.puzzle import _labels, draws
    rng = np.random.default_rng(7)
    rng.integers(5)                       # keeps a 32-bit half: the state is mid-word
    pick = np.random.default_rng(1)
    ns = pick.choice([0, 1, 2, 3, 7, 1000, 2**31 + 1, 2**32 - 1], 4000)
    raw, st = draws.raw_block(rng, 8000)
    got = _labels.draws(raw, st, ns)
    ref = np.array([rng.random() if n == 0 else rng.integers(0, n) for n in ns])
    assert np.array_equal(got, ref) and not st[3]
    moved = np.random.default_rng(7)
    moved.integers(5)
    draws.settle_state(moved, st)
    assert moved.bit_generator.state == rng.bit_generator.state
    # past the block's end the kernel says so
    raw, st = draws.raw_block(rng, 3)
    _labels.draws(raw, st, np.zeros(4, np.int64))
    assert st[3] == 1


def test_kernel_constants_are_the_placements():
    """The kernels' copies of the penalty and the merging rule are labels.py's."""
    from dotpuzzle.puzzle import _labels
    assert (_labels.OVERLAP_PENALTY, _labels.MERGE_OVERLAP, _labels.MERGE_GAP) == \
        (L.OVERLAP_PENALTY, L.MERGE_OVERLAP, L.MERGE_GAP)


# Every number reads as its own: the contract's rules (misattached, merged), and a line that
# runs back beside itself, where the search alone leaves numbers that read as others


def test_misattached_and_merged_catch_what_they_say():
    xy = np.array([[10.0, 10.0], [14.0, 10.0], [30.0, 30.0], [35.0, 30.0]])
    h = 1.8
    boxes = np.array([
        [10.6, 7.6, 12.2, 9.4],      # dot 0's, up to its right: 0.85 mm from it
        [10.6, 10.6, 12.2, 12.4],    # dot 1's, but nearer dot 0 (0.85 mm) than its own (1.9)
        [30.6, 27.6, 32.2, 29.4],    # dot 2's
        [32.4, 27.9, 34.0, 29.7]])   # dot 3's (1.04 mm from it, 2.42 from dot 2) ...
    # ... but only 0.2 mm (< h / 4) beside dot 2's, overlapping it by 1.5 (> h / 2): "3" "4"
    # read as "34"
    assert L.misattached(boxes, xy).tolist() == [False, True, False, False]
    assert L.merged_pairs(boxes).tolist() == [[2, 3]]
    assert L.misread(boxes, xy).tolist() == [False, True, True, True]
    # the rules' edges: a quarter height apart, or overlapping by less than half, is clear;
    # nearer another dot by 0.05 mm or less is still its own
    apart = boxes.copy()
    apart[3, [0, 2]] = boxes[2, 2] + h / 4 + 0.001 + np.array([0.0, 1.6])
    assert len(L.merged_pairs(apart)) == 0
    apart[3, [0, 2]] = boxes[2, 2] + h / 4 - 0.01 + np.array([0.0, 1.6])
    assert len(L.merged_pairs(apart)) == 1
    apart[3, [1, 3]] = boxes[2, 1] + h / 2 + 0.01 + np.array([0.0, h])
    assert len(L.merged_pairs(apart)) == 0
    # dot 1 moved to 0.05 mm further from the box than dot 0
    near = xy.copy()
    own = L.box_distance(boxes[1], xy[0])
    near[1] = [11.4, 12.4 + own + 0.049]
    assert L.box_distance(boxes[1], near[1]) - own < 0.05
    assert not L.misattached(boxes, near)[1]
    near[1, 1] += 0.002
    assert L.misattached(boxes, near)[1]


def _hairpin(gap, step, n=20, x0=10.0, y0=40.0):
    """A line out along y = y0 and back along y0 + gap (a half circle between), ``n`` dots
    ``step`` apart on each run: dots 1..n out, n + 1..2n back."""
    s = np.arange(0, n * step, 0.25)
    th = np.linspace(-np.pi / 2, np.pi / 2, 40)
    line = np.vstack([np.stack([x0 + s, np.full(len(s), y0)], 1),
                      np.stack([x0 + n * step + gap / 2 * np.cos(th),
                                y0 + gap / 2 + gap / 2 * np.sin(th)], 1),
                      np.stack([x0 + n * step - s, np.full(len(s), y0 + gap)], 1)])
    out = np.stack([x0 + np.arange(n) * step, np.full(n, y0)], 1)
    return np.vstack([out, out[::-1] + [0.0, gap]]), line


def test_numbers_of_a_hairpin_read_as_their_own():
    """Two runs of the line 3 mm apart, dots 3 mm apart on each: the search alone leaves
    numbers between the runs, nearer the other run's dots or run together; placed readable,
    none, every number clear of the line, of the dots and of the others, inside the area."""
    xy, line = _hairpin(3.0, 3.0)
    k, r, area = len(xy), 0.6, (0.0, 0.0, 100.0, 100.0)
    sizes = np.array([[1.6 * len(str(i)), 1.8] for i in range(1, k + 1)])
    old, _, _ = L.place_labels(xy, sizes, r, area, line, 0.25, readable=False)
    assert L.misattached(old, xy).sum() >= 5 and len(L.merged_pairs(old)) >= 3
    boxes, placed, on_line = L.place_labels(xy, sizes, r, area, line, 0.25)
    assert placed.all() and not on_line.any()
    assert not L.misattached(boxes, xy).any() and len(L.merged_pairs(boxes)) == 0
    assert not L.misread(boxes, xy).any()
    # clear of the dots (0.25 mm), of the line's samples and of each other, inside the area
    assert (L.box_distance(boxes[:, None], xy[None]) >= r + 0.25).all()
    assert not ((line[None, :, 0] >= boxes[:, None, 0]) & (line[None, :, 0] <= boxes[:, None, 2])
                & (line[None, :, 1] >= boxes[:, None, 1])
                & (line[None, :, 1] <= boxes[:, None, 3])).any()
    a, b = boxes[:, None], boxes[None]
    hit = (a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2]) \
        & (a[..., 1] < b[..., 3]) & (b[..., 1] < a[..., 3])
    assert hit.sum() == k                                   # each box only with itself
    assert (boxes[:, :2] >= 0).all() and (boxes[:, 2:] <= 100).all()


def test_numbers_that_read_as_their_own_stay_where_they_were():
    """Where the search leaves every number readable, the repair changes nothing: the same
    boxes as without it (so such puzzles keep their bytes)."""
    xy, sizes, radius, area, line = _case(0, k=12, side=60.0)
    old, p0, o0 = L.place_labels(xy, sizes, radius, area, line, 0.25, readable=False)
    assert not L.misread(old, xy).any()
    new, p1, o1 = L.place_labels(xy, sizes, radius, area, line, 0.25)
    assert np.array_equal(old, new) and np.array_equal(p0, p1) and np.array_equal(o0, o1)


def test_conflicts_with_merging_add_the_pairs_that_read_as_one():
    xy, radii, area, flat, owner, allowed, _ = _setup(1)
    ptr, nbr = L.conflicts(flat, owner, allowed)
    mptr, mnbr = L.conflicts(flat, owner, allowed, merging=True)
    ok = np.flatnonzero(allowed)
    A, B = np.meshgrid(ok, ok, indexing="ij")
    keep = owner[A] != owner[B]
    a, b = flat[A[keep]], flat[B[keep]]
    over = (a[:, 0] < b[:, 2]) & (b[:, 0] < a[:, 2]) & (a[:, 1] < b[:, 3]) & (b[:, 1] < a[:, 3])
    merge = L._merging(a, b, L.READ_SLACK_MM)
    want = {(int(i), int(j)) for i, j in zip(A[keep][over | merge], B[keep][over | merge])}
    got = {(j, int(m)) for j in range(len(flat)) for m in mnbr[mptr[j]:mptr[j + 1]]}
    assert got == want and len(mnbr) > len(nbr) and (merge & ~over).any()


def _hairpin_line(n_runs=8, length=900.0, apart=14.0):
    """A Line (working px) that runs back and forth beside itself: ``n_runs`` runs ``apart``
    px apart, joined by half circles, as straight Bezier segments."""
    from dotpuzzle.drawing.line import Line
    pts = []
    for j in range(n_runs):
        x = np.arange(0.0, length, 1.0)
        pts.append(np.stack([x if j % 2 == 0 else length - x, np.full(len(x), j * apart)], 1))
    pts = np.vstack(pts)
    beziers = np.stack([pts[:-1], pts[:-1] + (pts[1:] - pts[:-1]) / 3,
                        pts[:-1] + 2 * (pts[1:] - pts[:-1]) / 3, pts[1:]], 1)
    return Line(beziers=beziers, points=pts, level=2, features=(), stats={})


def test_a_puzzle_of_a_line_beside_itself_reads_and_its_check_counts():
    """A whole puzzle whose line runs back beside itself, runs about a number's height apart
    on the page: check_puzzle finds no number misattached or merged, all clear of the line
    and inside the margins; and it counts a number moved next to another dot, and two set
    side by side."""
    from dataclasses import replace
    from dotpuzzle.puzzle.layout import check_puzzle, layout_puzzle
    from dotpuzzle.puzzle.template import load_template
    pz = layout_puzzle(_hairpin_line(), lambda xy: np.asarray(xy, float),
                       load_template("classroom"), 150)
    c = check_puzzle(pz)
    assert pz.n_dots >= 140
    assert c["labels_misattached"] == 0 and c["labels_merged"] == 0
    assert c["label_label_overlaps"] == 0 and c["labels_outside"] == 0
    assert c["labels_clear_of_line"] >= 0.98
    # the same numbers without the repair read as others' here
    sizes = pz.labels[:, 2:] - pz.labels[:, :2]
    old, _, _ = L.place_labels(pz.dots, sizes, pz.dot_radius_mm, pz.layout.picture,
                               pz.path_mm, 0.25, readable=False)
    assert L.misread(old, pz.dots).sum() > 0
    # a number moved beside the next dot, beyond it; and one set just right of another
    boxes = pz.labels.copy()
    w, h = sizes[5]
    d = pz.dots[6] - pz.dots[5]
    far = pz.dots[6] + d / np.hypot(*d) * (pz.dot_radius_mm + 0.3 + max(w, h))
    boxes[5] = [far[0] - w / 2, far[1] - h / 2, far[0] + w / 2, far[1] + h / 2]
    boxes[40] = boxes[20] + [boxes[20, 2] - boxes[20, 0] + 0.1, 0, boxes[20, 2] - boxes[20, 0]
                             + 0.1, 0]
    moved = check_puzzle(replace(pz, labels=boxes))
    assert moved["labels_misattached"] >= 1 and moved["labels_merged"] >= 1


def _misread_counts(boxes, placed, xy):
    """The contract checker's counts over the placed numbers: misattached, merged pairs."""
    return int(L.misattached(boxes, xy)[placed].sum()), len(L.merged_pairs(boxes[placed]))


@pytest.mark.parametrize("k", [299, 300])
def test_from_300_dots_on_up_to_1_percent_of_the_numbers_may_misread(k, monkeypatch):
    """A hairpin 150 dots a run, runs 3 mm apart, dots 3 mm apart, numbers as wide as their
    digits: where none may misread, some numbers find no place (their dots would go). From 300
    dots on, up to 1% of them (3 here) may be misattached, and 3 pairs merged: more numbers
    are placed, none over another or over the line; below 300, none misreads and the
    placement is the one where none may (the same bytes)."""
    xy, line = _hairpin(3.0, 3.0, n=150)
    xy = xy[:k]
    area = (0.0, 0.0, 600.0, 100.0)
    sizes = np.array([[1.6 * len(str(i)), 1.8] for i in range(1, k + 1)])
    boxes, placed, on_line = L.place_labels(xy, sizes, 0.6, area, line, 0.25)
    monkeypatch.setattr(L, "MISREAD_FROM", 10 ** 9, raising=False)    # none may misread
    strict, s_placed, _ = L.place_labels(xy, sizes, 0.6, area, line, 0.25)
    assert _misread_counts(strict, s_placed, xy) == (0, 0) and (~s_placed).sum() >= 10
    far, merged = _misread_counts(boxes, placed, xy)
    if k < 300:
        assert (far, merged) == (0, 0)
        assert np.array_equal(boxes, strict) and np.array_equal(placed, s_placed)
        return
    assert far <= k // 100 and merged <= k // 100
    assert placed.sum() > s_placed.sum() and not (on_line & placed).any()
    b = boxes[placed]
    a, c = b[:, None], b[None]
    hit = (a[..., 0] < c[..., 2]) & (c[..., 0] < a[..., 2]) \
        & (a[..., 1] < c[..., 3]) & (c[..., 1] < a[..., 3])
    assert hit.sum() == len(b)                              # each box only with itself
    assert (L.box_distance(boxes[:, None], xy[None])[placed] >= 0.6 + 0.25).all()


def _ref_misattached(cand, xy, slack):
    """Every box against every other dot: nearer it than its own by more than the rule."""
    own = L.box_distance(cand, xy[:, None, :])
    d = L.box_distance(cand[:, :, None, :], xy[None, None, :, :])        # (K, C, K)
    k = len(xy)
    d[np.arange(k), :, np.arange(k)] = np.inf
    return (d < (own - L.MISATTACH_MM + slack)[..., None]).any(axis=2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_misattached_kernel_against_every_dot(seed):
    """The binned kernel skips only dots too far to count: the same boxes as testing all,
    at the contract's rule and the placement's stricter one, candidates and single labels;
    dots on a coarse grid put many boxes exactly at the rule's edge."""
    xy, sizes, radius, *_ = _case(seed, k=80, side=25.0)
    xy = np.round(xy * 4) / 4
    cand = np.concatenate([L.candidate_boxes(xy, sizes, radius)[0],
                           L.close_boxes(xy, sizes, radius)[0]], axis=1)
    for slack in (0.0, L.READ_SLACK_MM):
        want = _ref_misattached(cand, xy, slack)
        assert 0 < want.sum() < want.size
        assert np.array_equal(L.misattached(cand, xy, slack), want)
        assert np.array_equal(L.misattached(cand[:, 5], xy, slack), want[:, 5])


def test_misattached_of_one_dot_is_tested_in_the_kernel(monkeypatch):
    """A lone dot's boxes go through the kernel too (no shortcut before it), and none is
    nearer another dot, even where the slack exceeds the rule (its own dot must not count)."""
    xy, sizes, radius, *_ = _case(0, k=3)
    cand = L.candidate_boxes(xy, sizes, radius)[0]
    calls = []

    def kernel(*args):
        calls.append(args[0].shape)
        return _misattached(*args)
    _misattached = L._misattached
    monkeypatch.setattr(L, "_misattached", kernel)
    for slack in (0.0, 1.0):
        assert not L.misattached(cand[:1], xy[:1], slack).any()
        assert not L.misattached(cand[:1, 0], xy[:1], slack).any()
    assert calls == [(1, cand.shape[1], 4), (1, 1, 4)] * 2
    assert L.misattached(cand[:0], xy[:0]).shape == (0, cand.shape[1])


def test_misattached_beyond_the_rule_at_any_slack():
    """With a slack beyond :data:`MISATTACH_MM` a box may lie nearer a dot farther than its
    own dot's reach: the same boxes as testing every dot, at several such slacks."""
    xy = np.array([[0., 0.], [3.9, .5]])
    cand = np.array([[[1, 0, 2, 1.]], [[3.9, .5, 3.9, .5]]])
    assert L.misattached(cand, xy, 1.0).tolist() == [[True], [False]]
    assert _ref_misattached(cand, xy, 1.0).tolist() == [[True], [False]]
    # dot 1 three reaches of dot 0's box away (its reach 3.3 mm), 8 mm from the box
    far = np.array([[0., 0.], [10., .5]])
    cand = np.array([[[1, 0, 2, 1.]], [[10., .5, 10., .5]]])
    assert _ref_misattached(cand, far, 10.0).tolist() == [[True], [False]]
    assert L.misattached(cand, far, 10.0).tolist() == [[True], [False]]
    xy, sizes, radius, *_ = _case(1, k=80, side=200.0)
    cand = L.candidate_boxes(xy, sizes, radius)[0]
    for slack in (0.5, 2.0, 6.0):
        want = _ref_misattached(cand, xy, slack)
        assert 0 < want.sum() < want.size
        assert np.array_equal(L.misattached(cand, xy, slack), want)


def test_misattached_names_xy_and_cand_where_they_disagree():
    """xy must be a row (x, y) per dot of cand: else a ValueError naming both, from the
    function and from its kernel (which reads without bounds checks)."""
    xy, sizes, radius, *_ = _case(0, k=5)
    cand = L.candidate_boxes(xy, sizes, radius)[0]
    for c, p in ((cand, xy[:4]), (cand, np.vstack([xy, xy[:1]])), (cand, xy[:, :1]),
                 (cand[..., :3], xy), (cand[:, 0], xy[:3]), (cand[0, 0], xy[:1])):
        with pytest.raises(ValueError, match=r"xy .*cand"):
            L.misattached(c, p)
    for p in (xy[:4], np.hstack([xy, xy])):
        with pytest.raises(ValueError, match=r"xy .*cand"):
            L._misattached(np.ascontiguousarray(cand), np.ascontiguousarray(p), 10.0,
                           L.MISATTACH_MM, 0.0)


def test_grids_stay_small_for_tiny_and_empty_boxes():
    """Boxes of no width or height, dots far apart: the kernels' grids grow their cells to
    a few per point instead of asking for more memory than there is, and answer as testing
    every pair does."""
    xy = np.array([[0., 0.], [200., 200.]])
    dots = np.concatenate([xy, xy + 1e-4], 1)[:, None]
    assert L.misattached(dots, xy).tolist() == [[False], [False]]
    flat = np.array([[0, 0, 1, 0], [.5, 0, 1.5, 0], [0, 50, 1, 50.]])
    for merging in (False, True):
        ptr, nbr = L.conflicts(flat, np.arange(3), np.ones(3, bool), merging)
        assert ptr.tolist() == [0, 0, 0, 0] and len(nbr) == 0
    # pairs of dots a hair apart across a page, each box a point or a hair wide beside its
    # dot: the same answers as every pair (misattached only past the rule's slack)
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 300, (200, 2))
    xy = np.vstack([p, p + rng.uniform(-1e-5, 1e-5, (200, 2))])
    low = xy + rng.uniform(-2e-5, 2e-5, (400, 2))
    flat = np.hstack([low, low + rng.choice([0, 1e-6], (400, 2))])
    for slack in (0.0, 0.2):
        want = _ref_misattached(flat[:, None], xy, slack)
        assert want.any() == (slack > 0)
        assert np.array_equal(L.misattached(flat[:, None], xy, slack), want)
    owner, ok = np.arange(400), rng.random(400) < 0.9
    for merging in (False, True):
        want = _ref_rows(flat, owner, ok, merging)
        assert _rows(*L.conflicts(flat, owner, ok, merging)) == want
        assert sum(map(len, want)) > (100 if merging else -1)
    radii, area = np.full(400, 1e-6), (0, 0, 300, 300)
    assert np.array_equal(L.allowed_boxes(flat, xy, radii, area),
                          _ref_allowed(flat, xy, radii, area))


def test_line_cover_counts_the_samples_under_each_grown_box():
    """The summed-area table's counts against counting the samples in each box's cells."""
    rng = np.random.default_rng(3)
    pts = np.vstack([rng.uniform(10, 60, (3000, 2)), np.repeat([[30.1, 30.1]], 50, axis=0)])
    c = rng.uniform(5, 60, (400, 2))
    flat = np.hstack([c, c + rng.uniform(0.5, 6, (400, 2))])
    got = L.line_cover(flat, pts, 0.25)
    lo = np.minimum(pts.min(0), flat[:, :2].min(0)) - 1.25
    cells = ((pts - lo) / 0.25).astype(int)
    b0 = np.floor((flat[:, :2] - 0.25 - lo) / 0.25).astype(int)
    b1 = np.floor((flat[:, 2:] + 0.25 - lo) / 0.25).astype(int)
    want = [int(np.all((cells >= a) & (cells <= b), axis=1).sum()) for a, b in zip(b0, b1)]
    assert got.dtype == np.int64 and got.tolist() == want and max(want) >= 50


def test_admit_misread_looks_only_past_boxes_that_cannot_meet_its_own():
    """The boxes :func:`labels._near` leaves out neither overlap nor read as one with any
    of the label's candidates (at the placement's slack), and some are left out."""
    xy, sizes, radius, *_ = _case(4, k=120, side=30.0)
    cand = L.candidate_boxes(xy, sizes, radius)[0]
    boxes = cand[:, 7]
    for i in range(0, 120, 7):
        mine = cand[i]
        kept = L._near(boxes, mine)
        out = boxes[~(boxes[:, None, :] == kept[None, :, :]).all(axis=2).any(axis=1)]
        a, b = mine[:, None, :], out[None, :, :]
        meet = ((a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2]) & (a[..., 1] < b[..., 3])
                & (b[..., 1] < a[..., 3])) | L._merging(a, b, L.READ_SLACK_MM)
        assert not meet.any() and len(out) > 0


def _rows(ptr, nbr):
    """Each box's row of :func:`labels.conflicts`, as a set, and that the row has no box twice."""
    rows = [nbr[ptr[j]:ptr[j + 1]].tolist() for j in range(len(ptr) - 1)]
    assert all(len(r) == len(set(r)) for r in rows)
    return [set(r) for r in rows]


def _ref_rows(flat, owner, allowed, merging):
    """Every pair of allowed boxes of different dots that overlap, or read as one with
    ``merging`` (at :data:`READ_SLACK_MM`)."""
    a, b = flat[:, None], flat[None]
    meet = (a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2]) & (a[..., 1] < b[..., 3]) \
        & (b[..., 1] < a[..., 3])
    if merging:
        meet |= L._merging(a, b, L.READ_SLACK_MM)
    meet &= (owner[:, None] != owner[None]) & allowed[:, None] & allowed[None]
    return [set(np.flatnonzero(row).tolist()) for row in meet]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_conflicts_against_every_pair_of_tall_and_flat_boxes(seed):
    """Boxes of mixed widths and heights, tall and flat, and pairs of boxes as wide as the
    widest and as high as the highest side by side, a hair either side of the merging gap
    (their centres farthest apart of all that read as one): the same rows as testing every
    pair, with merging and without, each box once in a row."""
    rng = np.random.default_rng(seed)
    n = 500
    c = np.round(rng.uniform(0, 40, (n, 2)), 2)
    wh = np.where(rng.random((n, 1)) < 0.5, [[4.0, 0.6]], [[0.6, 4.0]]) \
        * rng.uniform(0.2, 1.5, (n, 2))
    flat = np.hstack([c - wh / 2, c + wh / 2])
    owner = rng.integers(0, n // 4, n)
    allowed = rng.random(n) < 0.85
    W, H = wh.max(axis=0)
    for j, t in enumerate([-0.003, -0.001, 0.001, 0.003, 0.0045, 0.006] * 2):
        x, y = flat[2 * j, :2]
        flat[2 * j] = [x, y, x + W, y + H]
        flat[2 * j + 1] = flat[2 * j] + W + L.MERGE_GAP * H + t
        flat[2 * j + 1, [1, 3]] = y, y + H
        owner[2 * j:2 * j + 2] = n + 2 * j, n + 2 * j + 1
        allowed[2 * j:2 * j + 2] = True
    for merging in (False, True):
        want = _ref_rows(flat, owner, allowed, merging)
        got = _rows(*L.conflicts(flat, owner, allowed, merging))
        assert got == want and sum(map(len, want)) > 100
    assert _ref_rows(flat, owner, allowed, True) != _ref_rows(flat, owner, allowed, False)


def test_near_keeps_the_boxes_at_its_margins_edge():
    """Boxes beside the candidates of several heights, each a hair either side of the
    farthest they may read as one (a quarter of the height and the placement's slack): the
    boxes :func:`labels._near` leaves out neither overlap nor read as one with any of them,
    and those that read as one are kept."""
    for h in (1.2, 1.8, 2.6, 4.0):
        mine = np.array([[10.0, 10.0, 11.6, 10.0 + h], [13.0, 9.5, 16.0, 9.5 + h],
                         [12.0, 14.0, 13.0, 14.0 + 0.8 * h]])
        edge = L.MERGE_GAP * h + L.READ_SLACK_MM
        boxes = []
        for t in (-0.004, -0.002, -0.0005, 0.0005, 0.002):
            for b in mine[:2]:
                right = b[2] + edge + t
                boxes += [[right, b[1], right + 1.5, b[3]],
                          [b[0] - edge - t - 1.5, b[1] + 0.3 * h, b[0] - edge - t, b[3] + 0.3 * h]]
        boxes = np.array(boxes)
        kept = L._near(boxes, mine)
        out = boxes[~(boxes[:, None, :] == kept[None, :, :]).all(axis=2).any(axis=1)]
        a = mine[:, None, :]
        merge = L._merging(a, boxes[None], L.READ_SLACK_MM).any(axis=0)
        assert merge.sum() >= 8 and len(out) > 0
        assert not L._merging(a, out[None], L.READ_SLACK_MM).any()
        assert (boxes[merge][:, None, :] == kept[None]).all(axis=2).any(axis=1).all()


def test_repair_and_admit_misread_given_far_do_as_computing_it(monkeypatch):
    """The misattached candidates :func:`labels._repaired` passes on: :func:`labels.repair`
    and :func:`labels.admit_misread` given them make the same state, labels and random
    draws as computing them themselves."""
    import copy
    xy, line = _hairpin(3.0, 3.0, n=150)
    sizes = np.array([[1.6 * len(str(i)), 1.8] for i in range(1, 301)])
    repair, admit, seen = L.repair, L.admit_misread, []

    def checked_repair(ch, cand, xy, allowed, cost, trouble, rng, steps=None, far=None):
        rng2 = copy.deepcopy(rng)
        own = repair(ch, cand, xy, allowed, cost, trouble, rng2, steps)
        new = repair(ch, cand, xy, allowed, cost, trouble, rng, steps, far=far)
        for f in ("cost", "ptr", "nbr", "choice", "overlap"):
            assert np.array_equal(getattr(own, f), getattr(new, f)), f
        assert rng.bit_generator.state == rng2.bit_generator.state
        seen.append("repair")
        return new

    def checked_admit(out, cand, cost, covers, xy, allow, far=None):
        own = admit(out, cand, cost, covers, xy, allow)
        new = admit(out, cand, cost, covers, xy, allow, far)
        assert all(np.array_equal(a, b) for a, b in zip(own, new))
        seen.append("admit")
        return new
    monkeypatch.setattr(L, "repair", checked_repair)
    monkeypatch.setattr(L, "admit_misread", checked_admit)
    L.place_labels(xy, sizes, 0.6, (0.0, 0.0, 600.0, 100.0), line, 0.25)
    assert seen == ["repair", "admit"]
