# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""sRGB to CIELAB for :mod:`dotpuzzle.image.lab`, compiled when the package is built: float32
throughout, each pixel on its own (the same bits on any thread count)."""


cdef inline float _lookup(float v, const float* table, Py_ssize_t n) noexcept nogil:
    # linear interpolation in a table of n + 1 values over [0, 1]
    cdef Py_ssize_t i
    if not (v >= 0.0):                      # NaN too: <Py_ssize_t>NaN indexes far outside
        v = 0.0
    elif v > 1.0:
        v = 1.0
    v = v * <float>n
    i = <Py_ssize_t>v
    if i > n - 1:
        i = n - 1
    return table[i] + (table[i + 1] - table[i]) * (v - <float>i)


def rgb_to_lab(const float[:, :, ::1] rgb, const float[:, ::1] m, const float[::1] lin,
               const float[::1] f, float scale, float[:, :, ::1] out,
               Py_ssize_t y0, Py_ssize_t y1):
    """CIELAB planes ``out[0..2, y, x]`` of the rows y0..y1 of ``rgb`` (see lab.py)."""
    cdef Py_ssize_t w = rgb.shape[1], y, x
    cdef Py_ssize_t nl = lin.shape[0] - 1, nf = f.shape[0] - 1
    cdef float r, g, b, fx, fy, fz
    cdef const float* pl = &lin[0]
    cdef const float* pf = &f[0]
    with nogil:
        for y in range(y0, y1):
            for x in range(w):
                r = _lookup(rgb[y, x, 0], pl, nl)
                g = _lookup(rgb[y, x, 1], pl, nl)
                b = _lookup(rgb[y, x, 2], pl, nl)
                fx = _lookup(m[0, 0] * r + m[0, 1] * g + m[0, 2] * b, pf, nf)
                fy = _lookup(m[1, 0] * r + m[1, 1] * g + m[1, 2] * b, pf, nf)
                fz = _lookup(m[2, 0] * r + m[2, 1] * g + m[2, 2] * b, pf, nf)
                out[0, y, x] = scale * (116.0 * fy - 16.0)
                out[1, y, x] = scale * (500.0 * (fx - fy))
                out[2, y, x] = scale * (200.0 * (fy - fz))
