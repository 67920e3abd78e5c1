# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The kernels of :mod:`dotpuzzle.puzzle.labels`, compiled when the package is built: the
boxes binned on a grid (their tests against the dots, their overlaps) and the search's moves
(greedy start, annealing, settling), with the random draws of :mod:`dotpuzzle.puzzle.draws`.

They replace numba kernels that took 6.4 s to compile on every first run for a stage that runs
in 0.03 s (docs/benchmarks.md, section 14). Doubles throughout, the operations in the order the
numba kernels had, and no fused multiply-adds (setup.py), so that every result and every random
draw is bit for bit the same.
"""
import numpy as np

from libc.math cimport exp, floor, hypot, pow
from libc.stdint cimport int64_t, uint8_t, uint64_t

# labels.py's own constants (tests/test_puzzle_labels.py holds them equal)
OVERLAP_PENALTY = 1e4
MERGE_OVERLAP = 0.5
MERGE_GAP = 0.25
cdef double _PENALTY = OVERLAP_PENALTY, _MERGE_OVERLAP = MERGE_OVERLAP, _MERGE_GAP = MERGE_GAP

cdef uint64_t _LOW32 = 0xFFFFFFFF
#: _overlaps' cells are this many times narrower (and lower) than the reach of an overlap:
#: the (2 _SUB + 1)^2 cells round a box hold fewer boxes that cannot meet it
cdef Py_ssize_t _SUB = 2
#: _bins' grids have at most this many cells a point, and _CELLS_ANY more (half a megabyte
#: of counts, more than a page of puzzle asks for), their cells grown to fit
cdef double _CELLS_PER_POINT = 4.0, _CELLS_ANY = 65536.0


# -- numpy's Generator draws from a block of PCG64's raw words (draws.py) -------------------

cdef inline uint64_t _next_uint64(const uint64_t[::1] raw, int64_t[::1] st) noexcept nogil:
    """The next 64-bit word (0, and the overflow flag set, past the block's end)."""
    if st[0] >= raw.shape[0]:
        st[3] = 1
        return 0
    cdef uint64_t x = raw[st[0]]
    st[0] += 1
    return x


cdef inline uint64_t _next_uint32(const uint64_t[::1] raw, int64_t[::1] st) noexcept nogil:
    """PCG64's 32-bit output: the high half of the last word if kept, else a new word's low
    half (its high half kept)."""
    if st[1]:
        st[1] = 0
        return <uint64_t>st[2]
    cdef uint64_t x = _next_uint64(raw, st)
    st[1] = 1
    st[2] = <int64_t>(x >> 32)
    return x & _LOW32


cdef inline int64_t _integers(const uint64_t[::1] raw, int64_t[::1] st,
                              int64_t n) noexcept nogil:
    """``Generator.integers(0, n)`` for ``1 <= n < 2**32`` (Lemire's rejection)."""
    if n == 1:
        return 0
    cdef uint64_t excl = <uint64_t>n, threshold
    cdef uint64_t m = _next_uint32(raw, st) * excl
    if (m & _LOW32) < excl:
        threshold = (_LOW32 - <uint64_t>(n - 1)) % excl
        while (m & _LOW32) < threshold:
            m = _next_uint32(raw, st) * excl
    return <int64_t>(m >> 32)


cdef inline double _random(const uint64_t[::1] raw, int64_t[::1] st) noexcept nogil:
    """``Generator.random()``: the top 53 bits of a word times 2**-53."""
    return <double>(_next_uint64(raw, st) >> 11) * (1.0 / 9007199254740992.0)


def draws(const uint64_t[::1] raw, int64_t[::1] st, const int64_t[::1] ns):
    """The kernels' draws in Python, one per ``ns``: ``integers(0, n)``, or ``random()`` where
    ``n`` is 0 (for the tests against numpy's Generator)."""
    out = np.empty(ns.shape[0])
    cdef double[::1] o = out
    cdef Py_ssize_t j
    for j in range(ns.shape[0]):
        o[j] = _random(raw, st) if ns[j] == 0 else <double>_integers(raw, st, ns[j])
    return out


# -- boxes on a grid ------------------------------------------------------------------------

cdef tuple _bins(const double[::1] x, const double[::1] y, double cell, double tall=0.0):
    """Points binned on a grid of cells at least ``cell`` wide (and ``tall`` high, default
    as wide) from their least x and y: the grid's origin and size, each cell's range
    ``start[g]:start[g + 1]`` of ``members`` (the points in cell order, stable), each
    point's cell, and the cell's width and height.

    The cells grow (doubled) until the grid has at most :data:`_CELLS_PER_POINT` cells a
    point and :data:`_CELLS_ANY` more: tiny or empty boxes would otherwise ask for more
    cells than memory holds.
    A cell larger than asked holds all that the asked one did, so the callers, which look
    at the cells round a point, still meet every point they must, only more that fail
    their exact test."""
    if tall <= 0:
        tall = cell
    cdef Py_ssize_t n = x.shape[0], m, g
    cdef double lx = x[0], ly = y[0], hx = x[0], hy = y[0]
    for m in range(1, n):
        lx = min(lx, x[m])
        ly = min(ly, y[m])
        hx = max(hx, x[m])
        hy = max(hy, y[m])
    cdef double most = _CELLS_PER_POINT * n + _CELLS_ANY
    while ((hx - lx) / cell + 1.0) * ((hy - ly) / tall + 1.0) > most:
        cell, tall = 2.0 * cell, 2.0 * tall
    cdef Py_ssize_t nx = <Py_ssize_t>((hx - lx) / cell) + 1
    cdef Py_ssize_t ny = <Py_ssize_t>((hy - ly) / tall) + 1
    of_, start_ = np.empty(n, np.int64), np.zeros(nx * ny + 1, np.int64)
    members_, fill_ = np.empty(n, np.int64), np.empty(nx * ny, np.int64)
    cdef int64_t[::1] of = of_, start = start_, members = members_, fill = fill_
    for m in range(n):
        of[m] = <Py_ssize_t>((y[m] - ly) / tall) * nx + <Py_ssize_t>((x[m] - lx) / cell)
        start[of[m] + 1] += 1
    for g in range(nx * ny):
        start[g + 1] += start[g]
        fill[g] = start[g]
    for m in range(n):
        members[fill[of[m]]] = m
        fill[of[m]] += 1
    return lx, ly, nx, ny, start_, members_, of_, cell, tall


def _dot_hits(const double[:, ::1] flat, const double[:, ::1] xy, const double[::1] radii,
              double reach):
    """Whether each box meets a dot's disc, and how many dots lie within ``reach`` of its
    centre (a little more: a bound). The dots are binned on a grid of cells at least
    ``reach`` wide, so each box looks at the 3 x 3 cells around its centre."""
    cdef Py_ssize_t n = flat.shape[0], b, g, p, m, xx, yy, gx, gy
    lx_, ly_, nx_, ny_, start_, members_, _, cell_, _ = _bins(
        np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), reach * 1.001 + 1e-9)
    cdef double lx = lx_, ly = ly_, cell = cell_
    cdef Py_ssize_t nx = nx_, ny = ny_
    cdef const int64_t[::1] start = start_, members = members_
    hits_, near_ = np.zeros(n, np.bool_), np.zeros(n, np.int64)
    cdef uint8_t[::1] hits = hits_.view(np.uint8)
    cdef int64_t[::1] near = near_
    cdef double bound = reach * (1 + 1e-9)
    bound = bound * bound
    cdef double cx, cy, px, py, x, y
    with nogil:
        for b in range(n):
            cx, cy = 0.5 * (flat[b, 0] + flat[b, 2]), 0.5 * (flat[b, 1] + flat[b, 3])
            gx, gy = <Py_ssize_t>floor((cx - lx) / cell), <Py_ssize_t>floor((cy - ly) / cell)
            for yy in range(max(gy - 1, 0), min(gy + 2, ny)):
                for xx in range(max(gx - 1, 0), min(gx + 2, nx)):
                    g = yy * nx + xx
                    for p in range(start[g], start[g + 1]):
                        m = members[p]
                        px, py = xy[m, 0], xy[m, 1]
                        if (px - cx) * (px - cx) + (py - cy) * (py - cy) <= bound:
                            near[b] += 1
                        x = min(max(px, flat[b, 0]), flat[b, 2])
                        y = min(max(py, flat[b, 1]), flat[b, 3])
                        if (x - px) * (x - px) + (y - py) * (y - py) < radii[m] * radii[m]:
                            hits[b] = True
    return hits_, near_


cdef inline double _box_distance(double x0, double y0, double x1, double y1, double px,
                                 double py) noexcept nogil:
    """:func:`labels.box_distance` of one point to one box, the same operations."""
    cdef double dx = max(max(x0 - px, 0.0), px - x1)
    cdef double dy = max(max(y0 - py, 0.0), py - y1)
    return hypot(dx, dy)


cdef inline bint _nearer(double x0, double y0, double x1, double y1, double px, double py,
                         double bound) noexcept nogil:
    """Whether the point lies nearer the box than ``bound`` (:func:`_box_distance`); the
    distance is at least either of its sides, so most points are turned away before hypot."""
    cdef double dx = max(max(x0 - px, 0.0), px - x1)
    cdef double dy = max(max(y0 - py, 0.0), py - y1)
    if dx >= bound or dy >= bound:
        return False
    return hypot(dx, dy) < bound


def _misattached(const double[:, :, ::1] cand, const double[:, ::1] xy, double reach,
                 double limit, double slack):
    """:func:`labels.misattached` over every dot's candidates ``cand`` (K, C, 4) of the dots
    ``xy`` (K, 2): whether a box lies nearer another dot than its own by more than ``limit``
    less ``slack``. Only the dots within ``reach`` of a box's own can be (labels.py's
    bound): the dots are binned on a grid of cells at least ``reach`` wide, and each dot's
    boxes look at the 3 x 3 cells around it."""
    cdef Py_ssize_t k = cand.shape[0], C = cand.shape[1], i, c, g, p, m, xx, yy, gx, gy
    # the loops below read xy[i] for every dot of cand's and cand[i, c, 3] unchecked
    if xy.shape[0] != k or xy.shape[1] != 2 or cand.shape[2] != 4:
        raise ValueError(f"xy ({xy.shape[0]}, {xy.shape[1]}) must have a row (x, y) per dot "
                         f"of cand ({k}, {C}, {cand.shape[2]}), (K, C, 4)")
    bad_ = np.zeros((k, C), np.bool_)
    if k == 0:
        return bad_
    cdef uint8_t[:, ::1] bad = bad_.view(np.uint8)
    lx_, ly_, nx_, ny_, start_, members_, _, cell_, _ = _bins(
        np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), reach * 1.001 + 1e-9)
    cdef double lx = lx_, ly = ly_, cell = cell_, own, bound
    cdef Py_ssize_t nx = nx_, ny = ny_
    cdef const int64_t[::1] start = start_, members = members_
    with nogil:
        for i in range(k):
            gx = <Py_ssize_t>floor((xy[i, 0] - lx) / cell)
            gy = <Py_ssize_t>floor((xy[i, 1] - ly) / cell)
            for c in range(C):
                own = _box_distance(cand[i, c, 0], cand[i, c, 1], cand[i, c, 2], cand[i, c, 3],
                                    xy[i, 0], xy[i, 1])
                bound = own - limit + slack
                for yy in range(max(gy - 1, 0), min(gy + 2, ny)):
                    for xx in range(max(gx - 1, 0), min(gx + 2, nx)):
                        g = yy * nx + xx
                        for p in range(start[g], start[g + 1]):
                            m = members[p]
                            if m != i and _nearer(cand[i, c, 0], cand[i, c, 1], cand[i, c, 2],
                                                  cand[i, c, 3], xy[m, 0], xy[m, 1], bound):
                                bad[i, c] = True
                                break
                        if bad[i, c]:
                            break
                    if bad[i, c]:
                        break
    return bad_


cdef inline bint _merge(double ax0, double ay0, double ax1, double ay1, double bx0, double by0,
                        double bx1, double by1, double slack) noexcept nogil:
    """:func:`labels._merging` of two boxes, in a kernel."""
    cdef double hmin = min(ay1 - ay0, by1 - by0)
    cdef double vover = min(ay1, by1) - max(ay0, by0)
    cdef double gap = max(bx0 - ax1, ax0 - bx1)
    return vover >= _MERGE_OVERLAP * hmin - slack and gap >= -slack \
        and gap < _MERGE_GAP * hmin + slack


def _overlaps(const double[:, ::1] flat, const int64_t[::1] owner, const int64_t[::1] ok,
              double slack):
    """The overlaps among the boxes ``ok`` (increasing), and with ``slack`` >= 0 the pairs
    that read as one number. Their centres are binned on a grid of cells as wide as the
    widest box (and the gap that merges) and as high as the highest (and the slack), cut in
    ``_SUB`` x ``_SUB``, so a box meets only boxes of the (2 ``_SUB`` + 1)^2 cells around it;
    each pair is tested once (both rules are symmetric) and listed in both boxes' rows, in
    the order found."""
    cdef Py_ssize_t n = flat.shape[0], m = ok.shape[0], p, q, g, xx, yy, j, a, b, used = 0
    ptr_ = np.zeros(n + 1, np.int64)
    if m == 0:
        return ptr_, np.zeros(0, np.int64)
    cdef int64_t[::1] ptr = ptr_
    cx_, cy_ = np.empty(m), np.empty(m)
    cdef double[::1] cx = cx_, cy = cy_
    cdef double width = flat[ok[0], 2] - flat[ok[0], 0], height = flat[ok[0], 3] - flat[ok[0], 1]
    for p in range(m):
        a = ok[p]
        cx[p] = 0.5 * (flat[a, 0] + flat[a, 2])
        cy[p] = 0.5 * (flat[a, 1] + flat[a, 3])
        width = max(width, flat[a, 2] - flat[a, 0])
        height = max(height, flat[a, 3] - flat[a, 1])
    # two boxes that overlap have centres less than the widest box apart in x, the highest
    # in y; two that merge (_merge), less than that and the gap in x, the slack more in y.
    # Cells as tall as the numbers, not as their widest: three times fewer boxes met
    cdef double wide = width, tall = height
    if slack >= 0:
        wide, tall = width + _MERGE_GAP * height + slack, height + slack
    _, _, nx_, ny_, start_, members_, of_, _, _ = _bins(cx, cy, (wide * 1.001 + 1e-9) / _SUB,
                                                        (tall * 1.001 + 1e-9) / _SUB)
    cdef Py_ssize_t nx = nx_, ny = ny_, gx, gy
    cdef const int64_t[::1] start = start_, members = members_, of = of_
    # the boxes in cell order, copied so that a cell's boxes lie side by side
    idx_ = np.asarray(ok)[members_]
    cdef const int64_t[::1] idx = idx_, own = np.asarray(owner)[idx_]
    cdef const double[:, ::1] box = np.asarray(flat)[idx_]
    pairs_ = np.empty((8 * m, 2), np.int64)
    cdef int64_t[:, ::1] pairs = pairs_
    cdef double ax0, ay0, ax1, ay1
    for p in range(m):
        a = ok[p]
        ax0, ay0, ax1, ay1 = flat[a, 0], flat[a, 1], flat[a, 2], flat[a, 3]
        gx, gy = of[p] % nx, of[p] // nx
        for yy in range(max(gy - _SUB, 0), min(gy + _SUB + 1, ny)):
            for xx in range(max(gx - _SUB, 0), min(gx + _SUB + 1, nx)):
                g = yy * nx + xx
                for q in range(start[g], start[g + 1]):
                    if idx[q] <= a or own[q] == owner[a]:
                        continue
                    if ax0 < box[q, 2] and box[q, 0] < ax1 and ay0 < box[q, 3] \
                            and box[q, 1] < ay1 or slack >= 0 and _merge(
                                ax0, ay0, ax1, ay1, box[q, 0], box[q, 1], box[q, 2], box[q, 3],
                                slack):
                        if used == pairs.shape[0]:
                            pairs_ = np.concatenate((pairs_, np.empty_like(pairs_)))
                            pairs = pairs_
                        pairs[used, 0] = a
                        pairs[used, 1] = idx[q]
                        used += 1
    # both boxes' rows, as counted
    for j in range(used):
        ptr[pairs[j, 0] + 1] += 1
        ptr[pairs[j, 1] + 1] += 1
    for j in range(n):
        ptr[j + 1] += ptr[j]
    fill_ = ptr_[:n].copy()
    nbr_ = np.empty(2 * used, np.int64)
    cdef int64_t[::1] fill = fill_, nbr = nbr_
    for j in range(used):
        a, b = pairs[j, 0], pairs[j, 1]
        nbr[fill[a]] = b
        fill[a] += 1
        nbr[fill[b]] = a
        fill[b] += 1
    return ptr_, nbr_


# -- the search (labels.py: greedy_start, anneal, settle) ---------------------------------

cpdef void _choose(const int64_t[::1] ptr, const int64_t[::1] nbr, int64_t[::1] choice,
                   int64_t[::1] overlap, Py_ssize_t C, Py_ssize_t i, Py_ssize_t c) noexcept nogil:
    """Dot i's label to candidate c (-1: none), its overlaps counted."""
    cdef Py_ssize_t old = choice[i], f, m
    if old >= 0:
        f = i * C + old
        for m in range(ptr[f], ptr[f + 1]):
            overlap[nbr[m]] -= 1
    choice[i] = c
    if c >= 0:
        f = i * C + c
        for m in range(ptr[f], ptr[f + 1]):
            overlap[nbr[m]] += 1


cdef inline double _energy(const double[:, ::1] cost, const int64_t[::1] overlap, Py_ssize_t i,
                           Py_ssize_t c) noexcept nogil:
    # c = -1 reads the last candidate, and its overlap the entry before dot i's (the last
    # for dot 0), as numpy's indexing does
    cdef Py_ssize_t C = cost.shape[1], f = i * C + c
    if f < 0:
        f += overlap.shape[0]
    return cost[i, c + C if c < 0 else c] + _PENALTY * overlap[f]


cdef inline Py_ssize_t _best(const double[:, ::1] cost, const int64_t[::1] overlap,
                             Py_ssize_t i) noexcept nogil:
    """The first of dot i's candidates with the least energy (``np.argmin``)."""
    cdef Py_ssize_t C = cost.shape[1], arg = 0, c
    cdef double best = cost[i, 0] + _PENALTY * overlap[i * C], e
    for c in range(1, C):
        e = cost[i, c] + _PENALTY * overlap[i * C + c]
        if e < best:
            arg, best = c, e
    return arg


def _greedy(const double[:, ::1] cost, const int64_t[::1] ptr, const int64_t[::1] nbr,
            int64_t[::1] choice, int64_t[::1] overlap, const int64_t[::1] order,
            const int64_t[::1] n_ok):
    """Each dot of ``order`` that has an allowed candidate at its best place."""
    cdef Py_ssize_t j, i
    with nogil:
        for j in range(order.shape[0]):
            i = order[j]
            if n_ok[i] > 0:
                _choose(ptr, nbr, choice, overlap, cost.shape[1], i, _best(cost, overlap, i))


def _anneal(const double[:, ::1] cost, const int64_t[::1] ptr, const int64_t[::1] nbr,
            int64_t[::1] choice, int64_t[::1] overlap, const int64_t[::1] movable,
            const int64_t[::1] opt_ptr, const int64_t[::1] opts, const uint64_t[::1] raw,
            int64_t[::1] st, Py_ssize_t steps):
    """``steps`` moves of the annealing (labels.anneal), drawing from ``raw`` through ``st``."""
    cdef Py_ssize_t C = cost.shape[1], t, i, c, cur
    cdef double temp0 = 20.0, temp1 = 0.05, d, temp
    cdef bint take
    with nogil:
        for t in range(steps):
            i = movable[_integers(raw, st, movable.shape[0])]
            c = opts[opt_ptr[i] + _integers(raw, st, opt_ptr[i + 1] - opt_ptr[i])]
            cur = choice[i]
            if c == cur:
                continue
            # the change: own cost, and overlaps with the others' current labels
            _choose(ptr, nbr, choice, overlap, C, i, -1)
            d = _energy(cost, overlap, i, c) - _energy(cost, overlap, i, cur)
            if d <= 0:
                take = True
            else:
                temp = temp0 * pow(temp1 / temp0, <double>t / <double>max(steps - 1, 1))
                take = _random(raw, st) < exp(-d / temp)
            _choose(ptr, nbr, choice, overlap, C, i, c if take else cur)


def _settle(const double[:, ::1] cost, const int64_t[::1] ptr, const int64_t[::1] nbr,
            int64_t[::1] choice, int64_t[::1] overlap, const int64_t[::1] movable,
            Py_ssize_t sweeps):
    """Up to ``sweeps`` sweeps of every dot of ``movable`` to its best place, until none
    moves."""
    cdef Py_ssize_t C = cost.shape[1], s, j, i, c, cur
    cdef bint changed
    with nogil:
        for s in range(sweeps):
            changed = False
            for j in range(movable.shape[0]):
                i = movable[j]
                cur = choice[i]
                _choose(ptr, nbr, choice, overlap, C, i, -1)
                c = _best(cost, overlap, i)
                _choose(ptr, nbr, choice, overlap, C, i, c)
                changed |= c != cur
            if not changed:
                break
