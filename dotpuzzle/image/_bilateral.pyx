# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""One 1-D pass of the separable bilateral filter for :mod:`dotpuzzle.image.bilateral`, compiled
when the package is built: IEEE float32 arithmetic, each pixel's sums in the order of the taps
(the bits of the numba kernel it replaces, and the same on any thread count)."""
from libc.stdlib cimport calloc, free


cdef void _row(const float* s0, const float* s1, const float* s2,
               const float* c0, const float* c1, const float* c2,
               float sk, float inv, Py_ssize_t n,
               float* a0, float* a1, float* a2, float* ws, float* wb) noexcept nogil:
    # one tap over a row: s* the neighbours, c* the centres, n pixels; one output array per
    # loop so that the compiler vectorises each
    cdef Py_ssize_t i
    cdef float d0, d1, d2, u
    for i in range(n):
        d0 = s0[i] - c0[i]
        d1 = s1[i] - c1[i]
        d2 = s2[i] - c2[i]
        u = <float>1.0 - (d0 * d0 + d1 * d1 + d2 * d2) * inv
        u = u if u > 0 else <float>0.0
        u = u * u
        u = u * u
        u = u * u
        u = u * u
        wb[i] = sk * u
    for i in range(n):
        a0[i] += wb[i] * s0[i]
    for i in range(n):
        a1[i] += wb[i] * s1[i]
    for i in range(n):
        a2[i] += wb[i] * s2[i]
    for i in range(n):
        ws[i] += wb[i]


def bilateral_pass(const float[:, :, ::1] src, float[:, :, ::1] dst, const float[::1] spatial,
                   float inv_two_sr2, bint vertical, Py_ssize_t y0, Py_ssize_t y1):
    """Rows y0..y1 of ``dst``: ``src`` filtered along its rows, or its columns (``vertical``).

    Taps outside the image are left out; the range weight exp(-x) is (1 - x/16)^16, with
    ``inv_two_sr2`` = 1 / (16 * 2 sigma_r^2) (see bilateral.py).
    """
    cdef Py_ssize_t h = src.shape[1], w = src.shape[2], r = spatial.shape[0] // 2
    cdef Py_ssize_t y, x, k, yy, x0, x1
    cdef float* buf
    cdef float *a0, *a1, *a2, *ws, *wb
    if w == 0 or y1 <= y0:
        return
    with nogil:
        buf = <float*>calloc(5 * w, sizeof(float))
        if buf == NULL:
            with gil:
                raise MemoryError()
        a0 = buf; a1 = buf + w; a2 = buf + 2 * w; ws = buf + 3 * w; wb = buf + 4 * w
        for y in range(y0, y1):
            for x in range(4 * w):
                buf[x] = 0.0
            for k in range(-r, r + 1):
                if vertical:
                    yy = y + k
                    if yy < 0 or yy >= h:
                        continue
                    _row(&src[0, yy, 0], &src[1, yy, 0], &src[2, yy, 0],
                         &src[0, y, 0], &src[1, y, 0], &src[2, y, 0], spatial[k + r],
                         inv_two_sr2, w, a0, a1, a2, ws, wb)
                else:
                    x0 = max(0, -k)
                    x1 = min(w, w - k)
                    if x1 <= x0:
                        continue
                    _row(&src[0, y, x0 + k], &src[1, y, x0 + k], &src[2, y, x0 + k],
                         &src[0, y, x0], &src[1, y, x0], &src[2, y, x0], spatial[k + r],
                         inv_two_sr2, x1 - x0, a0 + x0, a1 + x0, a2 + x0, ws + x0, wb)
            for x in range(w):
                dst[0, y, x] = a0[x] / ws[x]
                dst[1, y, x] = a1[x] / ws[x]
                dst[2, y, x] = a2[x] / ws[x]
        free(buf)
