"""The whole photo's contours: a group grown from a significant one, its jumps short.

A subject's outline holds its inner contours together: each is taken near it. The whole
photo has no outline, and its contours taken by rank alone lie all over the picture: the
jumps the walk draws between them (the solver draws them as if they were shape) came to
16-49% of the line (docs/benchmarks.md section 12). A rank-order pass with the subject's
jump rule does no better: a contour too far from the first few is never looked at again,
and the line came out too short for its dots (29-75 of 75 at medium).

So the contours are grown as a region is, from a seed, over a dot budget:

1. the seed is one of the highest-ranked contours that fit the budget;
2. the group takes, again and again, the highest-ranked contour left that fits the
   budget, lies within half its own length of the group (else its jump draws more
   connection than shape) and whose jumps keep the group's within ``share`` of its line;
   every contour is looked at again each time the group grows, since one too far from the
   seed may lie next to one taken later;
3. when none is left and the group's line is still shorter than its dots need
   (``least_px``), the share is raised just as far as admits one more contour, wherever it
   lies (the least relaxation: contours still join in the order of the connection they
   cost), and the group grows on under the raised share;
4. a group is grown from each of the ``seeds`` highest-ranked contours, and the one that
   reaches the line with the least share is kept: from the single most significant contour
   the line stopped short on most photos (on the motorcycle at 1000 px within 10%, from
   the best of eight seeds at 2450 px).

The jumps are those of a tour: the walk takes the open contours one after another, each
entered at one end and left at the other, so a contour's jump is what it adds where it
fits the tour best (cheapest insertion, as the travelling salesman's heuristics have it).
Its ends' distances to the group, the subject's estimate, count a contour that carries the
line on from the group's end twice, and came to 1.5-2.5 times the walk's jumps; the tour's
came within 0.8-1.3 times on the samples and two more photos.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..polyline import length


def grow_group(pieces, score, costs, budget, share, least_px=0.0, seeds=8):
    """The contours of a group grown from a significant one, in the order they join.

    Parameters
    ----------
    pieces : sequence of ndarray, shape (k, 2)
        The candidate contours (x, y); a closed one repeats its first point last.
    score : ndarray of float
        Their rank (higher first; ties in the order given).
    costs : ndarray of int
        The dots each costs (:func:`~dotpuzzle.subject.contours.turn_cost`).
    budget : int
        The dots all of them may cost together.
    share : float
        The jumps between the contours (estimated) stay within this share of their line,
        until the line is ``least_px`` long.
    least_px : float
        The line the dots need (their count times their spacing): below it the share is
        relaxed, contour by contour, as little as admits one more.
    seeds : int
        A group is grown from each of this many highest-ranked contours; the one kept
        reaches ``least_px`` with the least relaxed share (else it is the longest).

    Returns
    -------
    chosen : list of int
        Indices into ``pieces``, seed first, in the order they joined.
    share : float
        The share the group's jumps were held to: ``share``, or what it relaxed to.
    """
    costs = np.asarray(costs, int)
    n = np.array([length(p) for p in pieces], float)
    rank = np.empty(len(pieces), int)
    rank[np.argsort(-np.asarray(score, float), kind="stable")] = np.arange(len(pieces))
    fits = np.flatnonzero(costs <= budget)
    if not len(fits) or budget <= 0:
        return [], float(share)
    near, tour = _Distances(pieces), _Tour(pieces)
    best = None
    for seed in fits[np.argsort(rank[fits])][:max(1, int(seeds))]:
        # a group that reached the line has its share to beat: a later seed relaxing past
        # it is given up (ties go to the higher-ranked seed)
        beat = best[0][1] if best is not None and not best[0][0] else np.inf
        grown = _grown(near, tour, n, rank, costs, int(seed), budget, share, least_px, beat)
        if grown is None:
            continue
        chosen, relaxed = grown
        line = n[chosen].sum()
        # reaching the dots' line first, then the least relaxed share, then the seed's rank
        key = (line < least_px, relaxed if line >= least_px else -line)
        if best is None or key < best[0]:
            best = (key, chosen, relaxed)
        if not best[0][0] and best[0][1] <= share:
            break                       # no later seed can beat a group never relaxed
    return best[1], best[2]


def _grown(near, tour, n, rank, costs, seed, budget, share, least_px, beat=np.inf):
    """The group grown from ``seed`` (see :func:`grow_group`): its contours and the share
    it relaxed to; None once that goes past ``beat``."""
    near.reset()
    tour.reset()
    chosen = [seed]
    line, jumps, budget = n[seed], 0.0, int(budget) - int(costs[seed])
    left = np.ones(len(n), bool)
    left[seed] = False
    tour.join(seed, 0, False)
    near.join(seed)
    while budget >= 2:
        there, slot, flip = tour.insertion(near)
        fit = left & (costs <= budget)
        need = (jumps + there) / (line + n)
        ok = fit & (near.gap <= 0.5 * n) & (need <= share)
        if not ok.any():
            if line >= least_px or not fit.any():
                break
            # the least relaxation: the share that admits one more contour, any distance off
            # (held from then on: the contours within it join by rank again)
            i = int(np.flatnonzero(fit)[np.argmin(need[fit])])
            share = max(share, float(need[i]))
            if share > beat:
                return None
            ok[i] = True
        i = int(np.flatnonzero(ok)[np.argmin(rank[ok])])
        chosen.append(i)
        left[i] = False
        budget -= int(costs[i])
        line += n[i]
        jumps += there[i]
        tour.join(i, slot[i], flip[i])
        near.join(i)
    return chosen, share


class _Tour:
    """The order the walk takes the group's open contours in, each entered at one end and
    left at the other, and the jump a candidate adds where it costs least (cheapest
    insertion, as in the travelling salesman's heuristics): between two consecutive
    contours, or before the first or after the last, either way round. Closed contours stay
    out of the order: each is reached and left at its nearest point (a detour of twice its
    gap), as is an open one whose ends are far from every place in the order.

    The cost of every candidate at every place is kept, and only the two places a contour
    makes where it joins are measured (a place's cost does not change otherwise)."""

    def __init__(self, pieces):
        self.heads = np.array([np.asarray(p, float)[0] for p in pieces])
        self.tails = np.array([np.asarray(p, float)[-1] for p in pieces])
        self.closed = np.array([len(p) > 2 and np.array_equal(p[0], p[-1]) for p in pieces])
        self.reset()

    def reset(self):
        """No contour in the order yet."""
        self.places = []                          # (previous exit, next entry), None at an end
        self.cost = np.zeros((len(self.heads), 0))   # candidates x (places, either way round)

    def insertion(self, near):
        """Per candidate: the jumps it adds, the place in the order (-1: a detour) and
        whether it is taken tail first."""
        detour = np.where(self.closed, 2 * near.gap, near.first + near.last)
        if not self.places:
            # nothing in the order yet: the line runs on from the group into the candidate
            return np.where(self.closed, detour, np.minimum(near.first, near.last)), \
                np.zeros(len(detour), int), near.last < near.first
        best = np.argmin(self.cost, axis=1)
        cost = self.cost[np.arange(len(detour)), best]
        flip, slot = best % 2 == 1, best // 2
        use = ~self.closed & (cost < detour)
        return np.where(use, cost, detour), np.where(use, slot, -1), flip

    def join(self, i, slot, flip):
        """Contour ``i`` into the order at place ``slot`` (none if closed, or a detour)."""
        if self.closed[i] or slot < 0:
            return
        head, tail = (self.tails[i], self.heads[i]) if flip else (self.heads[i], self.tails[i])
        before, after = self.places[slot] if self.places else (None, None)
        new = [(before, head), (tail, after)]
        self.places[slot:slot + 1] = new
        cols = np.hstack([self._costs(*place) for place in new])
        self.cost = np.hstack([self.cost[:, :2 * slot], cols, self.cost[:, 2 * slot + 2:]])

    def _costs(self, before, after):
        """Each candidate's jumps at a place, head first and tail first (candidates, 2): to
        its first end from the exit before, from its last end to the entry after, less the
        jump between those two that it replaces."""
        out = np.zeros((len(self.heads), 2))
        for way, (a, b) in enumerate(((self.heads, self.tails), (self.tails, self.heads))):
            if before is not None:
                out[:, way] += np.hypot(*(a - before).T)
            if after is not None:
                out[:, way] += np.hypot(*(b - after).T)
        if before is not None and after is not None:
            out -= np.hypot(*(before - after))
        return out


class _Distances:
    """Each candidate's distances to the group, lowered as contours join it: to its nearest
    point (``gap``) and from its two ends. A contour's distances to every candidate come
    from one query of all the candidates' points against it, the first time it joins a
    group, and are kept for the groups of the other seeds. The contours are pixel chains:
    every ``step``-th point and the ends are kept, which puts a distance off by at most
    half a step."""

    def __init__(self, pieces, step=3):
        kept = [np.asarray(p, float)[np.unique(np.r_[0:len(p):step, len(p) - 1])]
                for p in pieces]
        sizes = np.array([len(p) for p in kept], int)
        self.points = np.vstack(kept)
        self.starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.ends = self.starts + sizes - 1
        self.known = {}
        self.reset()

    def reset(self):
        """No group yet: every distance infinite."""
        self.gap = np.full(len(self.starts), np.inf)
        self.first = np.full(len(self.starts), np.inf)
        self.last = np.full(len(self.starts), np.inf)

    def join(self, i):
        if i not in self.known:
            d = cKDTree(self.points[self.starts[i]:self.ends[i] + 1]).query(self.points)[0]
            self.known[i] = (np.minimum.reduceat(d, self.starts), d[self.starts], d[self.ends])
        gap, first, last = self.known[i]
        np.minimum(self.gap, gap, out=self.gap)
        np.minimum(self.first, first, out=self.first)
        np.minimum(self.last, last, out=self.last)
