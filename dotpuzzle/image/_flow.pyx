# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The table of single steps along the flow for :mod:`dotpuzzle.image.fdog`, compiled when the
package is built (the same float32 and float64 operations as the numba kernel had)."""
from libc.math cimport floor
from libc.stdint cimport int32_t, int64_t


def flow_step(const float[:, ::1] tx, const float[:, ::1] ty, int32_t[::1] nxt,
              Py_ssize_t y0, Py_ssize_t y1):
    """One unit step along the flow from every (pixel, way) state, rows y0..y1.

    State 2p walks from pixel p along +t(p), state 2p+1 along -t(p). The step lands on the
    nearest pixel q and continues along +-t(q), whichever keeps the heading (the flow has no
    sign). -1: the step leaves the image or reaches a flat area.
    """
    cdef Py_ssize_t h = tx.shape[0], w = tx.shape[1], y, x
    cdef int64_t p, q, ix, iy
    cdef int way
    cdef float dx, dy
    cdef bint back
    with nogil:
        for y in range(y0, y1):
            for x in range(w):
                p = y * w + x
                for way in range(2):
                    dx = tx[y, x] if way == 0 else -tx[y, x]
                    dy = ty[y, x] if way == 0 else -ty[y, x]
                    ix = <int64_t>floor(<double>x + <double>dx + 0.5)
                    iy = <int64_t>floor(<double>y + <double>dy + 0.5)
                    if (dx == 0.0 and dy == 0.0) or ix < 0 or iy < 0 or ix >= w or iy >= h:
                        nxt[2 * p + way] = -1
                    else:
                        q = iy * w + ix
                        back = tx[iy, ix] * dx + ty[iy, ix] * dy < 0.0
                        if tx[iy, ix] == 0.0 and ty[iy, ix] == 0.0:
                            nxt[2 * p + way] = -1
                        else:
                            nxt[2 * p + way] = <int32_t>(2 * q + (1 if back else 0))
