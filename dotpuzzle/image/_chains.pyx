# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The chain tracer's kernels of :mod:`dotpuzzle.image.chains`, compiled when the package is
built. Neighbour k of (y, x) is (y + DY[k], x + DX[k])."""
import numpy as np

from libc.stdint cimport int64_t, uint8_t

cdef int64_t DY[8]
cdef int64_t DX[8]
DY[:] = [-1, -1, -1, 0, 0, 1, 1, 1]
DX[:] = [-1, 0, 1, -1, 1, -1, 0, 1]


def links(const uint8_t[:, ::1] skel):
    """Bit k of a pixel: linked to neighbour k; a diagonal is left out where the two pixels
    already touch through a common 4-neighbour."""
    cdef Py_ssize_t h = skel.shape[0], w = skel.shape[1], y, x, yy, xx
    out = np.zeros((h, w), np.uint8)
    cdef uint8_t[:, ::1] lk = out
    cdef int k, m
    with nogil:
        for y in range(h):
            for x in range(w):
                if not skel[y, x]:
                    continue
                m = 0
                for k in range(8):
                    yy = y + DY[k]
                    xx = x + DX[k]
                    if yy < 0 or xx < 0 or yy >= h or xx >= w or not skel[yy, xx]:
                        continue
                    if DY[k] != 0 and DX[k] != 0 and (skel[yy, x] or skel[y, xx]):
                        continue  # the diagonal is already joined through a 4-neighbour
                    m |= 1 << k
                lk[y, x] = m
    return out


cdef struct Out:
    int64_t *y
    int64_t *x
    int64_t *starts
    uint8_t *closed
    int64_t n_out
    int64_t n_chain


cdef inline void _put(Out *o, int64_t y, int64_t x) noexcept nogil:
    o.y[o.n_out] = y
    o.x[o.n_out] = x
    o.n_out += 1


cdef inline bint _next_pixel(const uint8_t[:, ::1] lk, int64_t cy, int64_t cx, int64_t py,
                             int64_t px, const uint8_t[:, ::1] visited, bint unvisited_only,
                             int64_t *qy, int64_t *qx) noexcept nogil:
    """The first pixel linked to (cy, cx) other than (py, px) (and, if asked, not visited)."""
    cdef int j
    for j in range(8):
        if (lk[cy, cx] >> j) & 1:
            qy[0] = cy + DY[j]
            qx[0] = cx + DX[j]
            if (qy[0] != py or qx[0] != px) and not (unvisited_only and visited[qy[0], qx[0]]):
                return True
    return False


cdef void _follow_chain(const uint8_t[:, ::1] lk, const uint8_t[:, ::1] deg,
                        uint8_t[:, ::1] visited, int64_t y, int64_t x, int64_t cy, int64_t cx,
                        Out *o) noexcept nogil:
    """The chain from node (y, x) through its neighbour (cy, cx) to the next node."""
    cdef int64_t py = y, px = x, ny = -1, nx = -1
    _put(o, y, x)
    while True:
        _put(o, cy, cx)
        if deg[cy, cx] != 2:
            break
        visited[cy, cx] = True
        if not _next_pixel(lk, cy, cx, py, px, visited, False, &ny, &nx):
            ny = -1
            nx = -1
        py = cy
        px = cx
        cy = ny
        cx = nx


cdef void _from_nodes(const uint8_t[:, ::1] skel, const uint8_t[:, ::1] lk,
                      const uint8_t[:, ::1] deg, uint8_t[:, ::1] visited, Out *o) noexcept nogil:
    """The chains that start at a node (a pixel with other than two links), each once; an
    isolated pixel is a chain of one."""
    cdef Py_ssize_t h = skel.shape[0], w = skel.shape[1], y, x
    cdef int64_t cy, cx
    cdef int k
    for y in range(h):
        for x in range(w):
            if not skel[y, x] or deg[y, x] == 2:
                continue
            if deg[y, x] == 0:
                o.starts[o.n_chain] = o.n_out
                _put(o, y, x)
                o.n_chain += 1
                continue
            for k in range(8):
                if not (lk[y, x] >> k) & 1:
                    continue
                cy = y + DY[k]
                cx = x + DX[k]
                if deg[cy, cx] != 2:
                    # two adjacent nodes: one chain of two pixels, traced from the first
                    if cy * w + cx < y * w + x:
                        continue
                elif visited[cy, cx]:
                    continue
                o.starts[o.n_chain] = o.n_out
                _follow_chain(lk, deg, visited, y, x, cy, cx, o)
                o.n_chain += 1


cdef void _loops(const uint8_t[:, ::1] skel, const uint8_t[:, ::1] lk,
                 const uint8_t[:, ::1] deg, uint8_t[:, ::1] visited, Out *o) noexcept nogil:
    """The closed loops among the two-link pixels no chain visited, each ending on its first
    pixel."""
    cdef Py_ssize_t h = skel.shape[0], w = skel.shape[1], y, x
    cdef int64_t py, px, cy, cx, ny = -1, nx = -1
    for y in range(h):
        for x in range(w):
            if not skel[y, x] or deg[y, x] != 2 or visited[y, x]:
                continue
            o.starts[o.n_chain] = o.n_out
            o.closed[o.n_chain] = True
            py = -1
            px = -1
            cy = y
            cx = x
            while True:
                visited[cy, cx] = True
                _put(o, cy, cx)
                if not _next_pixel(lk, cy, cx, py, px, visited, True, &ny, &nx):
                    break
                py = cy
                px = cx
                cy = ny
                cx = nx
            _put(o, y, x)  # close the loop on its first pixel
            o.n_chain += 1


def trace(const uint8_t[:, ::1] skel, const uint8_t[:, ::1] lk):
    """All chains: (ys, xs, starts, closed), chain i being pixels starts[i]:starts[i + 1]."""
    cdef Py_ssize_t h = skel.shape[0], w = skel.shape[1], y, x, cap = 16
    cdef uint8_t[:, ::1] deg = np.zeros((h, w), np.uint8)
    cdef uint8_t[:, ::1] visited = np.zeros((h, w), np.uint8)
    cdef int m
    with nogil:
        for y in range(h):
            for x in range(w):
                m = lk[y, x]
                while m:
                    deg[y, x] += m & 1
                    m >>= 1
                if skel[y, x]:
                    cap += 3
    ys = np.empty(cap, np.int64)
    xs = np.empty(cap, np.int64)
    starts = np.empty(cap + 1, np.int64)
    closed = np.zeros(cap, np.uint8)
    cdef int64_t[::1] vy = ys, vx = xs, vs = starts
    cdef uint8_t[::1] vc = closed
    cdef Out o
    o.y = &vy[0]
    o.x = &vx[0]
    o.starts = &vs[0]
    o.closed = &vc[0]
    o.n_out = 0
    o.n_chain = 0
    with nogil:
        _from_nodes(skel, lk, deg, visited, &o)
        _loops(skel, lk, deg, visited, &o)  # what is left are closed loops of two-link pixels
    starts[o.n_chain] = o.n_out
    return (ys[:o.n_out], xs[:o.n_out], starts[:o.n_chain + 1],
            closed[:o.n_chain].astype(bool))
