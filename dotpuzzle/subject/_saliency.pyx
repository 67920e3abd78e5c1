# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""FastMBD's raster scans for :mod:`dotpuzzle.subject.saliency`, compiled when the package is
built (comparisons and one subtraction per step: the same bits as the numba kernel had)."""
import numpy as np


def mbd_scans(const double[:, ::1] image, int passes):
    """FastMBD (Zhang et al., Algorithm 1): the minimum barrier distance to the frame.

    Raster scans alternately forward (neighbours above and left) and backward (below and
    right); each pixel takes the path of a neighbour when extending it gives a lower barrier
    ``max(U(y), I(x)) - min(L(y), I(x))`` (eqs. 1-2: a path's cost is its max minus its min),
    keeping the path's running max U and min L.
    """
    cdef Py_ssize_t h = image.shape[0], w = image.shape[1], k, m, y, x, yy, xx
    out = np.full((h, w), np.inf)
    cdef double[:, ::1] d = out
    cdef double[:, ::1] hi = np.array(image)
    cdef double[:, ::1] lo = np.array(image)
    cdef double v, u, low
    cdef int p, s, n
    out[0, :] = 0.0
    out[h - 1, :] = 0.0
    out[:, 0] = 0.0
    out[:, w - 1] = 0.0
    with nogil:
        for p in range(passes):
            s = 1 - 2 * (p % 2)                                  # +1 forward, -1 backward
            for k in range(1, h - 1):
                y = k if s == 1 else h - 1 - k
                for m in range(1, w - 1):
                    x = m if s == 1 else w - 1 - m
                    v = image[y, x]
                    for n in range(2):
                        if n == 0:
                            yy = y - s
                            xx = x
                        else:
                            yy = y
                            xx = x - s
                        u = max(hi[yy, xx], v)
                        low = min(lo[yy, xx], v)
                        if u - low < d[y, x]:
                            d[y, x] = u - low
                            hi[y, x] = u
                            lo[y, x] = low
    return out
