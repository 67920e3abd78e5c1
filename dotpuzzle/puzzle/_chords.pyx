# cython: language_level=3, boundscheck=False, initializedcheck=False
"""The kernels of :mod:`dotpuzzle.puzzle.chords`, compiled when the package is built: the
dynamic programme (PV eqs. 1-2) and the spreading's tests of a spot against the dots and
their chords. Doubles throughout, the operations in the order the numba kernels had, and no
fused multiply-adds (setup.py), so that every result is bit for bit the same."""
import numpy as np

from libc.math cimport INFINITY, hypot
from libc.stdint cimport int64_t, uint8_t


cdef inline double _chord_error(const double[:, ::1] p, const double[:, ::1] s, Py_ssize_t a,
                                Py_ssize_t b) noexcept nogil:
    """Integral square error of p[a+1..b-1] from the line through p[a] and p[b] (PV eq. 1):
    the sum of ((p_i - p_a) x v)^2 / |v|^2, v = p_b - p_a, expanded over the running sums."""
    cdef Py_ssize_t m = b - a - 1
    if m <= 0:
        return 0.0
    cdef double vx = p[b, 0] - p[a, 0], vy = p[b, 1] - p[a, 1]
    cdef double vv = vx * vx + vy * vy
    if vv == 0.0:
        vv = 1e-12
    cdef double c = p[a, 0] * vy - p[a, 1] * vx
    cdef double sx = s[b, 0] - s[a + 1, 0], sy = s[b, 1] - s[a + 1, 1]
    cdef double sxx = s[b, 2] - s[a + 1, 2], syy = s[b, 3] - s[a + 1, 3]
    cdef double sxy = s[b, 4] - s[a + 1, 4]
    cdef double e = (vy * vy * sxx + vx * vx * syy - 2.0 * vx * vy * sxy
                     - 2.0 * c * (vy * sx - vx * sy) + <double>m * c * c)
    if e < 0.0:
        e = 0.0
    return e / vv


def prefix_sums(const double[:, ::1] p):
    """Running sums of x, y, x^2, y^2 and xy: E(a, b) in constant time (PV eq. 1)."""
    cdef Py_ssize_t n = p.shape[0], i
    out = np.zeros((n + 1, 5))
    cdef double[:, ::1] s = out
    cdef double x, y
    for i in range(n):
        x = p[i, 0]
        y = p[i, 1]
        s[i + 1, 0] = s[i, 0] + x
        s[i + 1, 1] = s[i, 1] + y
        s[i + 1, 2] = s[i, 2] + x * x
        s[i + 1, 3] = s[i, 3] + y * y
        s[i + 1, 4] = s[i, 4] + x * y
    return out


def optimal_vertices(const double[:, ::1] p, Py_ssize_t k, Py_ssize_t span, double min_gap,
                     const int64_t[::1] lower, const uint8_t[::1] pinned):
    """PV eq. 2 for exactly ``k`` vertices; ``lower[b]`` is the first a a chord to b may start
    at (a forced vertex in between may not be skipped); a chord between two ``pinned``
    (forced) vertices may be shorter than ``min_gap``. Returns the indices, or empty."""
    cdef Py_ssize_t n = p.shape[0], a, b, i, j, lo, m, j0, j1
    cdef const double[:, ::1] s = prefix_sums(p)
    # cost[b, j]: the least error of j + 1 vertices ending at b; a point's row contiguous
    cdef double[:, ::1] cost = np.full((n, k), np.inf)
    cdef int64_t[:, ::1] back = np.full((n, k), -1, np.int64)
    cdef double[::1] chord = np.empty(span)
    cdef int64_t[::1] start = np.empty(span, np.int64)
    # the least and greatest j of a finite cost[a, j] (none: jhi < jlo)
    cdef int64_t[::1] jlo = np.full(n, k, np.int64)
    cdef int64_t[::1] jhi = np.full(n, -1, np.int64)
    cdef double gap2 = min_gap * min_gap, dx, dy, c, e
    cost[0, 0] = 0.0
    jlo[0] = 0
    jhi[0] = 0
    with nogil:
        # point by point, all vertex counts at once: E(a, b) of the chords into b does not
        # depend on the count, so it is computed once. Only the chords that can win are
        # visited: one too short, or from a point no path reaches, costs inf (never less
        # than the best so far); each a in increasing order, so that the first least is
        # kept for every count, as when the counts were the outer loop
        for b in range(1, n):
            lo = max(lower[b], b - span, 0)
            m = 0
            j0 = k
            j1 = -1
            for a in range(lo, b):
                if jhi[a] < jlo[a]:
                    continue
                dx = p[b, 0] - p[a, 0]
                dy = p[b, 1] - p[a, 1]
                if dx * dx + dy * dy < gap2 and not (pinned[a] and pinned[b]):
                    continue
                start[m] = a
                chord[m] = _chord_error(p, s, a, b)
                m += 1
                j0 = min(j0, jlo[a] + 1)
                j1 = max(j1, jhi[a] + 1)
            # vertex j + 1 leaves room for the k - j - 1 after it, and follows the j before it
            j0 = max(j0, max(1, b - n + k))
            j1 = min(j1, min(k - 1, b))
            for i in range(m):
                a = start[i]
                e = chord[i]
                for j in range(j0, j1 + 1):
                    c = cost[a, j - 1] + e
                    if c < cost[b, j]:
                        cost[b, j] = c
                        back[b, j] = a
            for j in range(j0, j1 + 1):
                if cost[b, j] < INFINITY:
                    jlo[b] = min(jlo[b], j)
                    jhi[b] = max(jhi[b], j)
    if cost[n - 1, k - 1] == INFINITY:
        return np.zeros(0, np.int64)
    out = np.empty(k, np.int64)
    b = n - 1
    for j in range(k - 1, -1, -1):
        out[j] = b
        b = back[b, j]
    return out


cdef inline double _seg(double px, double py, double ax, double ay, double bx,
                        double by) noexcept nogil:
    """Distance from (px, py) to the segment (a, b)."""
    cdef double abx = bx - ax, aby = by - ay
    cdef double t = ((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-12)
    t = min(max(t, 0.0), 1.0)
    return hypot(ax + t * abx - px, ay + t * aby - py)


cdef inline bint _far(double px, double py, double ax, double ay, double bx, double by,
                      double clear) noexcept nogil:
    """Whether (px, py) lies clearly (by more than rounding) further than ``clear`` from the
    box round the segment (a, b), so from the segment: the exact distance need not be
    measured."""
    cdef double reach = clear + 1e-9
    return px < min(ax, bx) - reach or px > max(ax, bx) + reach \
        or py < min(ay, by) - reach or py > max(ay, by) + reach


cdef bint _near_chords(double px, double py, const double[:, ::1] xy, Py_ssize_t skip0,
                       Py_ssize_t skip1, double clear) noexcept nogil:
    """Whether (px, py) lies within ``clear`` of a chord xy[m]..xy[m+1], m not skip0/skip1."""
    cdef Py_ssize_t m
    for m in range(xy.shape[0] - 1):
        if m != skip0 and m != skip1 and \
                not _far(px, py, xy[m, 0], xy[m, 1], xy[m + 1, 0], xy[m + 1, 1], clear) and \
                _seg(px, py, xy[m, 0], xy[m, 1], xy[m + 1, 0], xy[m + 1, 1]) < clear:
            return True
    return False


cdef bint _crowds(double px, double py, const double[:, ::1] xy, Py_ssize_t skip, Py_ssize_t a,
                  Py_ssize_t b, double gap, double clear) noexcept nogil:
    """Whether a dot at (px, py) with chords to xy[a] and xy[b] breaks a rule with the other
    dots: one of them closer than ``gap`` (``skip`` aside), or within ``clear`` of those
    chords (xy[skip], xy[a], xy[b] aside)."""
    cdef double reach = gap + 1e-9
    cdef Py_ssize_t m, n = xy.shape[0]
    for m in range(n):       # the cheap test first: most spots fail it
        if m != skip and abs(xy[m, 0] - px) < reach and abs(xy[m, 1] - py) < reach and \
                hypot(xy[m, 0] - px, xy[m, 1] - py) < gap:
            return True
    for m in range(n):
        if m != skip and m != a and m != b and \
                ((not _far(xy[m, 0], xy[m, 1], xy[a, 0], xy[a, 1], px, py, clear)
                  and _seg(xy[m, 0], xy[m, 1], xy[a, 0], xy[a, 1], px, py) < clear)
                 or (not _far(xy[m, 0], xy[m, 1], px, py, xy[b, 0], xy[b, 1], clear)
                     and _seg(xy[m, 0], xy[m, 1], px, py, xy[b, 0], xy[b, 1]) < clear)):
            return True
    return False


def chords_near(const double[:, ::1] xy, double bound):
    """Per chord xy[i]..xy[i+1], whether a dot other than its ends lies within ``bound``."""
    cdef Py_ssize_t n = xy.shape[0], i, j
    res = np.zeros(max(n - 1, 0), np.bool_)
    cdef uint8_t[::1] out = res.view(np.uint8)
    with nogil:
        for i in range(n - 1):
            for j in range(n):
                if j != i and j != i + 1 and \
                        not _far(xy[j, 0], xy[j, 1], xy[i, 0], xy[i, 1], xy[i + 1, 0],
                                 xy[i + 1, 1], bound) and \
                        _seg(xy[j, 0], xy[j, 1], xy[i, 0], xy[i, 1], xy[i + 1, 0],
                             xy[i + 1, 1]) < bound:
                    out[i] = True
                    break
    return res


def first_fit(const double[:, ::1] spots, const int64_t[::1] after, const double[:, ::1] xy,
              double gap, double clear):
    """The first of ``spots`` where a new dot between dots after[s] and after[s] + 1 of
    ``xy`` keeps every rule, or -1."""
    cdef Py_ssize_t s, i
    for s in range(spots.shape[0]):
        i = after[s]
        if not _crowds(spots[s, 0], spots[s, 1], xy, -1, i, i + 1, gap, clear) and \
                not _near_chords(spots[s, 0], spots[s, 1], xy, i, -1, clear):
            return s
    return -1


def gap_peaks(const double[:, ::1] q, const int64_t[::1] rest, const int64_t[::1] rest_tags):
    """Per gap between consecutive dots (not inside a jump): where the line strays furthest
    from the chord, how far, and the gap's number."""
    cdef Py_ssize_t n = rest.shape[0] - 1, i, c, m = 0
    dev_ = np.empty(n)
    at_ = np.empty(n, np.int64)
    gaps_ = np.empty(n, np.int64)
    cdef double[::1] dev = dev_
    cdef int64_t[::1] at = at_, gaps = gaps_
    cdef int64_t a, b, arg
    cdef double best, d
    for i in range(n):
        a = rest[i]
        b = rest[i + 1]
        if b - a < 2 or rest_tags[i + 1] > 0:
            continue
        best = -1.0
        arg = a + 1
        for c in range(a + 1, b):
            d = _seg(q[c, 0], q[c, 1], q[a, 0], q[a, 1], q[b, 0], q[b, 1])
            if d > best:
                best = d
                arg = c
        dev[m] = best
        at[m] = arg
        gaps[m] = i
        m += 1
    return dev_[:m], at_[:m], gaps_[:m]


def spot(const double[:, ::1] q, const int64_t[::1] idx, Py_ssize_t j, Py_ssize_t lo,
         Py_ssize_t hi, double gap, double clear):
    """The index in lo..hi nearest idx[j] (the earlier of two as near) where dot j keeps
    every rule, or idx[j]."""
    cdef Py_ssize_t n = idx.shape[0], m, d, side, c
    cdef double[:, ::1] xy = np.empty((n, 2))
    for m in range(n):
        xy[m, 0] = q[idx[m], 0]
        xy[m, 1] = q[idx[m], 1]
    cdef Py_ssize_t c0 = idx[j]
    for d in range(0, max(c0 - lo, hi - c0) + 1):
        for side in range(2 if d else 1):
            c = c0 - d if side == 0 else c0 + d
            if c < lo or c > hi:
                continue
            if _crowds(q[c, 0], q[c, 1], xy, j, j - 1, j + 1, gap, clear):
                continue
            if _near_chords(q[c, 0], q[c, 1], xy, j - 1, j, clear):
                continue
            return c
    return c0


def chord_error(const double[:, ::1] p, const double[:, ::1] s, Py_ssize_t a, Py_ssize_t b):
    """E(a, b) of PV eq. 1 over :func:`prefix_sums` ``s``, as the dynamic programme uses it."""
    return _chord_error(p, s, a, b)
