"""The label search's numba kernels against the straightforward numpy/Python computation they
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
