"""Placing the dots' numbers: point-feature label placement.

Every dot gets candidate boxes all around it on three rings (8 directions each, the nearest
ring preferred). A candidate is *allowed* when it stays inside the picture area and clear of
every dot; its *cost* is its ring and direction, plus a heavy charge for each bit of the
hidden line it covers (the solver's pencil goes there). Then, as in Christensen, Marks &
Shieber (1995): a greedy start, most constrained dots first, then simulated annealing over
single-label moves minimising cost plus a penalty far above any cost for each pair of labels
that overlap. Dots whose numbers still cannot be placed without overlap are reported so that
the caller can drop them.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

RINGS_MM = (0.3, 1.1, 2.2)          # gap between a dot's edge and its label's box
DIRECTIONS = 8
OVERLAP_PENALTY = 1e4
LINE_COST = 60.0                    # per mm of hidden line under a label


def candidate_boxes(xy, sizes, radius):
    """(K, C, 4) boxes [x0, y0, x1, y1] around each dot; and (C,) base costs."""
    xy = np.asarray(xy, float)
    w = sizes[:, 0][:, None]
    h = sizes[:, 1][:, None]
    boxes, costs = [], []
    # prefer upper right, then right, then up, ... (the reading habit of printed puzzles)
    pref = [0.0, 0.1, 0.3, 0.6, 0.8, 0.7, 0.5, 0.2]
    for ring, gap in enumerate(RINGS_MM):
        for k in range(DIRECTIONS):
            ang = -math.pi / 4 + k * 2 * math.pi / DIRECTIONS   # starts at the upper right
            c, s = math.cos(ang), math.sin(ang)
            # box centre so that the box edge nearest the dot is r + gap away along the ray
            dx = c * (radius + gap) + np.sign(round(c, 6)) * w / 2
            dy = s * (radius + gap) + np.sign(round(s, 6)) * h / 2
            cx = xy[:, 0][:, None] + dx
            cy = xy[:, 1][:, None] + dy
            boxes.append(np.concatenate([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1))
            costs.append(ring * 3.0 + pref[k])
    return np.stack(boxes, axis=1), np.array(costs)


def _circle_hits_box(box, c, r):
    x = np.clip(c[..., 0], box[..., 0], box[..., 2])
    y = np.clip(c[..., 1], box[..., 1], box[..., 3])
    return (x - c[..., 0]) ** 2 + (y - c[..., 1]) ** 2 < r * r


def place_labels(xy, sizes, radius, area, line_pts, line_step, marker_radius=None,
                 seed=0, iterations=None):
    """Choose a box for every dot's number.

    Parameters
    ----------
    xy : ndarray, shape (K, 2)
        Dot centres (mm).
    sizes : ndarray, shape (K, 2)
        Width and height of each number's box (mm).
    radius : float
        Dot radius; boxes keep 0.25 mm clear of every dot.
    area : (x0, y0, x1, y1)
        Boxes must lie inside it.
    line_pts : ndarray, shape (m, 2)
        The hidden line sampled every ``line_step`` mm.
    marker_radius : dict, optional
        {dot index: radius} for dots drawn larger (the start and end markers).
    seed : int
        Seeds the annealing.

    Returns
    -------
    boxes : ndarray, shape (K, 4)
    placed : ndarray of bool
        False where no overlap-free place was found.
    """
    xy = np.asarray(xy, float)
    k = len(xy)
    if k == 0:
        return np.zeros((0, 4)), np.zeros(0, bool)
    cand, base = candidate_boxes(xy, sizes, radius)
    C = cand.shape[1]
    flat = cand.reshape(-1, 4)
    owner = np.repeat(np.arange(k), C)
    radii = np.full(k, radius + 0.25)
    for i, r in (marker_radius or {}).items():
        radii[i] = r + 0.25
    x0, y0, x1, y1 = area
    allowed = (flat[:, 0] >= x0) & (flat[:, 1] >= y0) & (flat[:, 2] <= x1) & (flat[:, 3] <= y1)
    # clear of every dot (its own included)
    centers = 0.5 * (flat[:, :2] + flat[:, 2:])
    half_diag = 0.5 * np.hypot(flat[:, 2] - flat[:, 0], flat[:, 3] - flat[:, 1])
    dot_tree = cKDTree(xy)
    near = dot_tree.query_ball_point(centers, half_diag + radii.max())
    for j, lst in enumerate(near):
        if allowed[j] and lst:
            ids = np.array(lst)
            if _circle_hits_box(flat[j][None], xy[ids], radii[ids]).any():
                allowed[j] = False
    # cost: ring and direction, plus the hidden line under the box
    cost = np.tile(base, k).astype(float)
    if len(line_pts):
        line_tree = cKDTree(line_pts)
        near = line_tree.query_ball_point(centers, half_diag + 0.05)
        for j, lst in enumerate(near):
            if lst:
                p = line_pts[lst]
                b = flat[j]
                inside = (p[:, 0] >= b[0] - 0.05) & (p[:, 0] <= b[2] + 0.05) \
                    & (p[:, 1] >= b[1] - 0.05) & (p[:, 1] <= b[3] + 0.05)
                cost[j] += LINE_COST * line_step * inside.sum() + (10.0 if inside.any() else 0)
    cost[~allowed] = np.inf
    cost = cost.reshape(k, C)
    # overlaps between allowed candidates of different dots
    ok_idx = np.flatnonzero(allowed)
    conflicts = [[] for _ in range(k * C)]
    if len(ok_idx) > 1:
        tree = cKDTree(centers[ok_idx])
        pairs = tree.query_pairs(2 * half_diag[ok_idx].max() + 1e-6, output_type="ndarray")
        if len(pairs):
            a, b = ok_idx[pairs[:, 0]], ok_idx[pairs[:, 1]]
            A, B = flat[a], flat[b]
            hit = (owner[a] != owner[b]) & (A[:, 0] < B[:, 2]) & (B[:, 0] < A[:, 2]) \
                & (A[:, 1] < B[:, 3]) & (B[:, 1] < A[:, 3])
            for i, j in zip(a[hit], b[hit]):
                conflicts[i].append(j)
                conflicts[j].append(i)
    # greedy: fewest allowed candidates first
    n_ok = np.isfinite(cost).sum(axis=1)
    choice = np.full(k, -1)
    taken = np.zeros(k * C, bool)       # candidates of the current choices
    overlap = np.zeros(k * C, np.int64)  # how many current choices each candidate overlaps

    def choose(i, c):
        old = choice[i]
        if old >= 0:
            j = i * C + old
            taken[j] = False
            for o in conflicts[j]:
                overlap[o] -= 1
        choice[i] = c
        if c >= 0:
            j = i * C + c
            taken[j] = True
            for o in conflicts[j]:
                overlap[o] += 1

    for i in np.argsort(n_ok, kind="stable"):
        if n_ok[i] == 0:
            continue
        row = cost[i] + OVERLAP_PENALTY * overlap[i * C:(i + 1) * C]
        choose(i, int(np.argmin(row)))

    def energy_of(i, c):
        return cost[i, c] + OVERLAP_PENALTY * overlap[i * C + c]

    # simulated annealing on single-label moves, focused on labels in trouble
    rng = np.random.default_rng(seed)
    movable = np.flatnonzero(n_ok > 1)
    if len(movable):
        steps = iterations if iterations is not None else 15 * len(movable) + 1000
        temp0, temp1 = 20.0, 0.05
        for t in range(steps):
            temp = temp0 * (temp1 / temp0) ** (t / max(steps - 1, 1))
            i = int(movable[rng.integers(len(movable))])
            opts = np.flatnonzero(np.isfinite(cost[i]))
            c = int(opts[rng.integers(len(opts))])
            cur = choice[i]
            if c == cur:
                continue
            # the change: own cost, and overlaps with the others' current labels
            choose(i, -1)
            new_e = energy_of(i, c)
            old_e = energy_of(i, cur)
            d = new_e - old_e
            if d <= 0 or rng.random() < math.exp(-d / temp):
                choose(i, c)
            else:
                choose(i, cur)
        # a last greedy sweep to settle every label at its best place
        for _ in range(3):
            changed = False
            for i in movable:
                cur = choice[i]
                choose(i, -1)
                row = cost[i] + OVERLAP_PENALTY * overlap[i * C:(i + 1) * C]
                c = int(np.argmin(row))
                choose(i, c)
                changed |= c != cur
            if not changed:
                break
    boxes = np.zeros((k, 4))
    placed = np.zeros(k, bool)
    for i in range(k):
        if choice[i] >= 0:
            boxes[i] = cand[i, choice[i]]
            placed[i] = overlap[i * C + choice[i]] == 0
    return boxes, placed
