# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The thinning kernel of :mod:`dotpuzzle.image.thin`, compiled when the package is built."""
import numpy as np

cimport numpy as cnp
from libc.stdint cimport int64_t, uint8_t


def thin_pixels(uint8_t[:, ::1] img, const int64_t[::1] ys, const int64_t[::1] xs,
                const uint8_t[::1] lut1, const uint8_t[::1] lut2):
    """Guo-Hall's two sub-iterations until nothing changes, visiting only the pixels set.

    ``img`` (0/1) is thinned in place; ``ys``, ``xs`` are its set pixels.
    """
    cdef Py_ssize_t h = img.shape[0], w = img.shape[1], n = ys.shape[0]
    cdef uint8_t[::1] alive = np.ones(n, np.uint8)
    cdef int64_t[::1] kill = np.empty(n, np.int64)
    cdef const uint8_t[::1] lut
    cdef Py_ssize_t p, k, nk, y, x
    cdef int c, sub
    cdef bint changed = True
    with nogil:
        while changed:
            changed = False
            for sub in range(2):
                lut = lut1 if sub == 0 else lut2
                nk = 0
                for p in range(n):
                    if not alive[p]:
                        continue
                    y = ys[p]
                    x = xs[p]
                    c = 0
                    if x + 1 < w:
                        c |= img[y, x + 1]
                        if y > 0:
                            c |= img[y - 1, x + 1] << 1
                        if y + 1 < h:
                            c |= img[y + 1, x + 1] << 7
                    if y > 0:
                        c |= img[y - 1, x] << 2
                    if x > 0:
                        if y > 0:
                            c |= img[y - 1, x - 1] << 3
                        c |= img[y, x - 1] << 4
                        if y + 1 < h:
                            c |= img[y + 1, x - 1] << 5
                    if y + 1 < h:
                        c |= img[y + 1, x] << 6
                    if lut[c]:
                        kill[nk] = p
                        nk += 1
                # deletions of a sub-iteration all see the image as it was before it
                for k in range(nk):
                    p = kill[k]
                    img[ys[p], xs[p]] = 0
                    alive[p] = 0
                if nk:
                    changed = True
