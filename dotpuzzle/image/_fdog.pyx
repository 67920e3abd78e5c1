# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The kernels of :mod:`dotpuzzle.image.fdog` (edge tangent flow, the DoG across the flow and the
integration along it), compiled when the package is built.

float32 arithmetic in the order written (no fast-math: nothing reassociated, so a pixel's bits
do not depend on which pixels share its vector or its thread). Each works on a band of rows,
or of tile rows, without the GIL, for :func:`dotpuzzle.image.rows.over_rows`.
"""
from libc.math cimport sqrtf
from libc.stdint cimport int32_t, int64_t, uint16_t
from libc.stdlib cimport malloc, free

cdef enum:
    TILE = 4

#: the side of the tiles that FDoG's rounds after the first filter again (fdog.TILE)
TILE_SIDE = TILE


cdef float* _scratch(Py_ssize_t n) except NULL nogil:
    cdef float* p = <float*>malloc((n if n > 0 else 1) * sizeof(float))
    if p == NULL:
        with gil:
            raise MemoryError()
    return p


cdef inline float _clamp(float v, float lo, float hi) noexcept nogil:
    # NaN goes to lo: <int>NaN would be INT_MIN, an index far outside the image
    if not (v >= lo):
        return lo
    return hi if v > hi else v


cdef inline void _set_out(const float[:, ::1] tx, const float[:, ::1] ty, Py_ssize_t y,
                          float sgn, float* px, float* py, float* dx, float* dy,
                          unsigned char* alive) noexcept nogil:
    """Row y's curves set out: at their pixels, heading along (sgn 1) or against (-1) the
    tangent; a pixel without a tangent has no curve."""
    cdef Py_ssize_t x
    for x in range(tx.shape[1]):
        px[x] = <float>x
        py[x] = <float>y
        dx[x] = sgn * tx[y, x]
        dy[x] = sgn * ty[y, x]
        alive[x] = dx[x] != 0 or dy[x] != 0


def etf_pass(const float[:, ::1] tx, const float[:, ::1] ty, const float[:, ::1] mag,
             float[:, ::1] ox, float[:, ::1] oy, Py_ssize_t radius, float eta, bint vertical,
             Py_ssize_t y0, Py_ssize_t y1):
    """One separable pass of the ETF refinement (CLD 2007 eqs. 1-4) over rows y0..y1."""
    cdef Py_ssize_t h = tx.shape[0], w = tx.shape[1], y, x, k, yy, x0, x1, i, n
    cdef float *sx, *sy, *wb
    cdef const float *ux, *uy, *gy, *ax, *ay, *ag
    cdef float z, th, nrm
    if y1 <= y0 or w == 0:
        return
    with nogil:
        sx = _scratch(3 * w)
        sy = sx + w
        wb = sx + 2 * w
        for y in range(y0, y1):
            for x in range(2 * w):
                sx[x] = 0.0
            for k in range(-radius, radius + 1):
                if vertical:
                    yy = y + k
                    if yy < 0 or yy >= h:
                        continue
                    x0 = 0
                    x1 = w
                    ux = &tx[yy, 0]; uy = &ty[yy, 0]; gy = &mag[yy, 0]
                else:
                    x0 = max(0, -k)
                    x1 = min(w, w - k)
                    if x1 <= x0:
                        continue
                    ux = &tx[y, x0 + k]; uy = &ty[y, x0 + k]; gy = &mag[y, x0 + k]
                n = x1 - x0
                ax = &tx[y, x0]; ay = &ty[y, x0]; ag = &mag[y, x0]
                for i in range(n):
                    z = _clamp(eta * (gy[i] - ag[i]), -3.0, 3.0)
                    # tanh by its (3,2) Pade form: within 0.025 on [-3, 3], no libm call
                    th = z * (<float>27.0 + z * z) / (<float>27.0 + <float>9.0 * z * z)
                    # phi * w_m * w_d = w_m * (t(x).t(y))
                    wb[i] = <float>0.5 * (<float>1.0 + th) * (ax[i] * ux[i] + ay[i] * uy[i])
                for i in range(n):
                    sx[x0 + i] += wb[i] * ux[i]
                for i in range(n):
                    sy[x0 + i] += wb[i] * uy[i]
            for x in range(w):
                nrm = sqrtf(sx[x] * sx[x] + sy[x] * sy[x])
                if nrm > <float>1e-12:
                    ox[y, x] = sx[x] / nrm
                    oy[y, x] = sy[x] / nrm
                else:
                    ox[y, x] = tx[y, x]
                    oy[y, x] = ty[y, x]
        free(sx)


def sobel(const float[:, ::1] g, float[:, ::1] gx, float[:, ::1] gy, Py_ssize_t y0,
          Py_ssize_t y1):
    """Sobel gradients (x, y) of rows y0..y1, edge pixels repeated (scipy.ndimage.sobel's
    'nearest' border)."""
    cdef Py_ssize_t h = g.shape[0], w = g.shape[1], y, x, ym, yq, xm, xq
    with nogil:
        for y in range(y0, y1):
            ym = max(y - 1, 0)
            yq = min(y + 1, h - 1)
            for x in range(w):
                xm = max(x - 1, 0)
                xq = min(x + 1, w - 1)
                gx[y, x] = ((g[ym, xq] + 2 * g[y, xq] + g[yq, xq])
                            - (g[ym, xm] + 2 * g[y, xm] + g[yq, xm]))
                gy[y, x] = ((g[yq, xm] + 2 * g[yq, x] + g[yq, xq])
                            - (g[ym, xm] + 2 * g[ym, x] + g[ym, xq]))


cdef inline Py_ssize_t _run(const unsigned char[:, ::1] tiles, Py_ssize_t trow,
                            Py_ssize_t j, Py_ssize_t* end) noexcept nogil:
    # the next run of marked tiles from tile j on: its first tile (n if none), its end in *end
    cdef Py_ssize_t n = tiles.shape[1]
    while j < n and not tiles[trow, j]:
        j += 1
    end[0] = j
    while end[0] < n and tiles[trow, end[0]]:
        end[0] += 1
    return j


cdef void _dog_bilinear(const float* img, Py_ssize_t h, Py_ssize_t w, const float* tx,
                        const float* ty, const float* kernel, Py_ssize_t r, float* out,
                        Py_ssize_t y, Py_ssize_t xa, Py_ssize_t xb) noexcept nogil:
    # row y's pixels xa..xb; k outside, x inside, each pixel's sum in the order of k: the
    # loop over x is a vector of gathers (AVX2), with no dependency between pixels
    cdef Py_ssize_t x, k
    cdef int x0, y0, j, wi = <int>w
    # the right and lower neighbours' offsets, none in a 1-column or 1-row image
    cdef int sx = 1 if w > 1 else 0, sy = wi if h > 1 else 0
    cdef int xm = <int>(w - 1 - sx), ym = <int>(h - 1) - (1 if h > 1 else 0)
    cdef float xmax = <float>(w - 1.001), ymax = <float>(h - 1.001), fk, kw
    cdef float px, py, ax, ay, a, b, c, d, top, bot
    for x in range(xa, xb):
        out[x] = 0.0
    for k in range(-r, r + 1):
        fk = <float>k
        kw = kernel[k + r]
        for x in range(xa, xb):
            # the gradient direction n = the tangent rotated back: (ty, -tx)
            px = _clamp(<float>x + fk * ty[x], 0.0, xmax)
            py = _clamp(<float>y + fk * -tx[x], 0.0, ymax)
            x0 = min(<int>px, xm)
            y0 = min(<int>py, ym)
            ax = px - <float>x0
            ay = py - <float>y0
            j = y0 * wi + x0
            a = img[j]
            b = img[j + sx]
            c = img[j + sy]
            d = img[j + sy + sx]
            top = a + (b - a) * ax
            bot = c + (d - c) * ax
            out[x] = out[x] + kw * (top + (bot - top) * ay)


cdef void _dog_nearest(const float* img, Py_ssize_t h, Py_ssize_t w, const float* tx,
                       const float* ty, const float* kernel, Py_ssize_t r, float* out,
                       Py_ssize_t y, Py_ssize_t xa, Py_ssize_t xb) noexcept nogil:
    # as _dog_bilinear, the nearest pixel read: floor(p + 1/2) rounds p to its pixel
    cdef Py_ssize_t x, k
    cdef int wi = <int>w
    cdef float xmax = <float>(w - 1), ymax = <float>(h - 1), fk, kw, px, py
    for x in range(xa, xb):
        out[x] = 0.0
    for k in range(-r, r + 1):
        fk = <float>k
        kw = kernel[k + r]
        for x in range(xa, xb):
            px = _clamp(<float>x + <float>0.5 + fk * ty[x], 0.0, xmax)
            py = _clamp(<float>y + <float>0.5 + fk * -tx[x], 0.0, ymax)
            out[x] = out[x] + kw * img[<int>py * wi + <int>px]


def dog_across(const float[:, ::1] img, const float[:, ::1] tx, const float[:, ::1] ty,
               const float[::1] kernel, const unsigned char[:, ::1] tiles,
               const int64_t[::1] rows, float[:, ::1] out, bint nearest, Py_ssize_t i0,
               Py_ssize_t i1):
    """F of CLD eqs. 6-7 in the marked tiles of the tile rows rows[i0:i1], the image read
    bilinearly or at the nearest pixel (``nearest``)."""
    cdef Py_ssize_t h = img.shape[0], i, y, trow, j, end
    cdef Py_ssize_t r = kernel.shape[0] // 2, w = img.shape[1]
    cdef const float* kp = &kernel[0]
    with nogil:
        for i in range(i0, i1):
            trow = rows[i]
            for y in range(trow * TILE, min(h, trow * TILE + TILE)):
                j = _run(tiles, trow, 0, &end)
                while j < tiles.shape[1]:
                    if nearest:
                        _dog_nearest(&img[0, 0], h, w, &tx[y, 0], &ty[y, 0], kp, r,
                                     &out[y, 0], y, j * TILE, min(w, end * TILE))
                    else:
                        _dog_bilinear(&img[0, 0], h, w, &tx[y, 0], &ty[y, 0], kp, r,
                                      &out[y, 0], y, j * TILE, min(w, end * TILE))
                    j = _run(tiles, trow, end, &end)


def integrate_along(const float[::1] f, const int32_t[::1] nxt, const float[::1] gauss,
                    const int64_t[::1] todo, float[::1] acc, float[::1] wsum, float[::1] part,
                    float[::1] wpart, int32_t[::1] cur, Py_ssize_t block, Py_ssize_t i0,
                    Py_ssize_t i1):
    """The sums of H(p) along the flow curves of the steps table ``nxt`` for the pixels
    p = todo[i0:i1]: numerator into ``acc``, denominator into ``wsum``.

    The pixels go in blocks of ``block``; a block's curves advance one step at a time
    together, so that every step is a gather with no dependency between pixels, and only
    each curve's current state is kept. Each pixel's sum is made in the order of its steps.
    """
    cdef Py_ssize_t steps = gauss.shape[0] - 1, b0, b1, i, s
    cdef int way
    cdef int32_t c
    cdef float g
    cdef bint last
    with nogil:
        b0 = i0
        while b0 < i1:
            b1 = min(i1, b0 + block)
            for i in range(b0, b1):
                part[i] = gauss[0] * f[todo[i]]
                wpart[i] = gauss[0]
            for way in range(2):
                for i in range(b0, b1):
                    cur[i] = nxt[2 * todo[i] + way]
                for s in range(steps):
                    g = gauss[s + 1]
                    last = s == steps - 1
                    for i in range(b0, b1):
                        c = cur[i]
                        if c >= 0:
                            part[i] = part[i] + g * f[c >> 1]
                            wpart[i] = wpart[i] + g
                            cur[i] = -1 if last else nxt[c]
            for i in range(b0, b1):
                acc[todo[i]] = part[i]
                wsum[todo[i]] = wpart[i]
            b0 = b1


def trace_flow(const float[:, ::1] tx, const float[:, ::1] ty, int32_t[:, :, ::1] idx,
               uint16_t[:, :, ::1] frac, Py_ssize_t y0, Py_ssize_t y1):
    """The flow curves of rows y0..y1 at sub-pixel positions, the tangent read bilinearly
    (see fdog.flow_samples): ``idx[y, way * S + k, x]`` the top-left pixel of sample k + 1,
    -1 once the curve has left the image or reached a flat area; ``frac`` its bilinear
    fractions in 255ths, x in the low byte."""
    cdef Py_ssize_t h = tx.shape[0], w = tx.shape[1], steps = idx.shape[1] // 2
    cdef Py_ssize_t y, x, s, x0, y0_
    cdef int way
    cdef float xlo = -0.5, xhi = <float>w - <float>0.5, yhi = <float>h - <float>0.5
    cdef float xmax = <float>(w - 1.001), ymax = <float>(h - 1.001), tiny = 1e-12
    # the right and lower neighbours' offsets, none in a 1-column or 1-row image
    cdef Py_ssize_t sx = 1 if w > 1 else 0, sy = 1 if h > 1 else 0
    cdef Py_ssize_t xm = w - 1 - sx, ym = h - 1 - sy
    cdef float nx, ny, cx, cy, ax, ay, bx, by, hx, hy, c0, c1, c2, c3, ux, uy, m2, rr
    cdef float v0x, v0y, v1x, v1y, v2x, v2y, v3x, v3y
    cdef float *px, *py, *dx, *dy
    cdef unsigned char* alive
    cdef int32_t* ri
    cdef uint16_t* rf
    if y1 <= y0 or w == 0:
        return
    with nogil:
        px = _scratch(5 * w)
        py = px + w; dx = px + 2 * w; dy = px + 3 * w
        alive = <unsigned char*>(px + 4 * w)
        for y in range(y0, y1):
            for way in range(2):
                _set_out(tx, ty, y, 1.0 if way == 0 else -1.0, px, py, dx, dy, alive)
                for s in range(steps):
                    ri = &idx[y, way * steps + s, 0]
                    rf = &frac[y, way * steps + s, 0]
                    for x in range(w):
                        nx = px[x] + dx[x]
                        ny = py[x] + dy[x]
                        cx = _clamp(nx, 0.0, xmax)
                        cy = _clamp(ny, 0.0, ymax)
                        x0 = min(<Py_ssize_t>cx, xm)
                        y0_ = min(<Py_ssize_t>cy, ym)
                        ax = cx - <float>x0
                        ay = cy - <float>y0_
                        bx = 1 - ax
                        by = 1 - ay
                        hx = dx[x]
                        hy = dy[x]
                        v0x = tx[y0_, x0]; v0y = ty[y0_, x0]
                        v1x = tx[y0_, x0 + sx]; v1y = ty[y0_, x0 + sx]
                        v2x = tx[y0_ + sy, x0]; v2y = ty[y0_ + sy, x0]
                        v3x = tx[y0_ + sy, x0 + sx]; v3y = ty[y0_ + sy, x0 + sx]
                        # each corner's tangent turned to agree with the heading
                        c0 = bx * by if v0x * hx + v0y * hy >= 0 else -(bx * by)
                        c1 = ax * by if v1x * hx + v1y * hy >= 0 else -(ax * by)
                        c2 = bx * ay if v2x * hx + v2y * hy >= 0 else -(bx * ay)
                        c3 = ax * ay if v3x * hx + v3y * hy >= 0 else -(ax * ay)
                        ux = c0 * v0x + c1 * v1x + c2 * v2x + c3 * v3x
                        uy = c0 * v0y + c1 * v1y + c2 * v2y + c3 * v3y
                        m2 = ux * ux + uy * uy
                        rr = 1 / sqrtf(m2 + tiny)
                        dx[x] = ux * rr
                        dy[x] = uy * rr
                        px[x] = nx
                        py[x] = ny
                        alive[x] = (alive[x] and nx >= xlo and ny >= xlo and nx < xhi
                                    and ny < yhi and m2 > tiny)
                        ri[x] = <int32_t>(y0_ * w + x0) if alive[x] else -1
                        rf[x] = <uint16_t>(<int32_t>(ax * <float>255 + <float>0.5)
                                           + 256 * <int32_t>(ay * <float>255 + <float>0.5))
        free(px)


def trace_flow_rounded(const float[:, ::1] tx, const float[:, ::1] ty, int32_t[:, :, ::1] idx,
                       Py_ssize_t y0, Py_ssize_t y1):
    """As :func:`trace_flow`, the tangent read at the pixel nearest to each sample:
    ``idx[y, way * S + k, x]`` that pixel (flat index), or -1."""
    cdef Py_ssize_t h = tx.shape[0], w = tx.shape[1], steps = idx.shape[1] // 2
    cdef Py_ssize_t y, x, s, ix, iy
    cdef int way
    cdef float xlo = -0.5, xhi = <float>w - <float>0.5, yhi = <float>h - <float>0.5
    cdef float xmax = <float>(w - 1), ymax = <float>(h - 1)
    cdef float nx, ny, ux, uy, sg
    cdef float *px, *py, *dx, *dy
    cdef unsigned char* alive
    cdef int32_t* ri
    if y1 <= y0 or w == 0:
        return
    with nogil:
        px = _scratch(5 * w)
        py = px + w; dx = px + 2 * w; dy = px + 3 * w
        alive = <unsigned char*>(px + 4 * w)
        for y in range(y0, y1):
            for way in range(2):
                _set_out(tx, ty, y, 1.0 if way == 0 else -1.0, px, py, dx, dy, alive)
                for s in range(steps):
                    ri = &idx[y, way * steps + s, 0]
                    for x in range(w):
                        nx = px[x] + dx[x]
                        ny = py[x] + dy[x]
                        ix = <Py_ssize_t>_clamp(nx + <float>0.5, 0.0, xmax)
                        iy = <Py_ssize_t>_clamp(ny + <float>0.5, 0.0, ymax)
                        ux = tx[iy, ix]
                        uy = ty[iy, ix]
                        sg = 1.0 if ux * dx[x] + uy * dy[x] >= 0 else -1.0
                        alive[x] = (alive[x] and nx >= xlo and ny >= xlo and nx < xhi
                                    and ny < yhi and (ux != 0 or uy != 0))
                        dx[x] = sg * ux
                        dy[x] = sg * uy
                        px[x] = nx
                        py[x] = ny
                        ri[x] = <int32_t>(iy * w + ix) if alive[x] else -1
        free(px)


def integrate_samples(const float[:, ::1] f, const int32_t[:, :, ::1] idx,
                      const uint16_t[:, :, ::1] frac, const float[::1] gauss,
                      const unsigned char[:, ::1] tiles, const int64_t[::1] rows,
                      float[:, ::1] acc, float[:, ::1] wsum, bint bilinear, Py_ssize_t i0,
                      Py_ssize_t i1):
    """The sums of H along the curves of :func:`trace_flow` (F read bilinearly, ``bilinear``)
    or of :func:`trace_flow_rounded` (F at the sample's pixel; ``frac`` unused), in the
    marked tiles of the tile rows rows[i0:i1]."""
    cdef Py_ssize_t h = f.shape[0], w = f.shape[1], steps = gauss.shape[0] - 1
    cdef Py_ssize_t i, y, trow, j, end, xa, xb, x, k
    cdef const float* flat = &f[0, 0]
    cdef const int32_t* ri
    cdef const uint16_t* rf
    cdef float* a
    cdef float* ws
    cdef float g, gk, ax, ay, top, bot, inv = <float>1.0 / <float>255.0
    cdef int32_t j0, c
    # the right and lower neighbours' offsets (trace_flow's top-left pixels leave room for
    # them), none in a 1-column or 1-row image
    cdef int32_t sx = 1 if w > 1 else 0, sy = <int32_t>w if h > 1 else 0
    with nogil:
        for i in range(i0, i1):
            trow = rows[i]
            for y in range(trow * TILE, min(h, trow * TILE + TILE)):
                a = &acc[y, 0]
                ws = &wsum[y, 0]
                j = _run(tiles, trow, 0, &end)
                while j < tiles.shape[1]:
                    xa = j * TILE
                    xb = min(w, end * TILE)
                    for x in range(xa, xb):
                        a[x] = gauss[0] * f[y, x]
                        ws[x] = gauss[0]
                    # k outside, x inside: each pixel's sum in the order of k
                    for k in range(2 * steps):
                        g = gauss[k % steps + 1]
                        ri = &idx[y, k, 0]
                        if bilinear:
                            rf = &frac[y, k, 0]
                            for x in range(xa, xb):
                                j0 = ri[x]
                                if j0 >= 0:
                                    c = rf[x]
                                    ax = <float>(c & 255) * inv
                                    ay = <float>(c >> 8) * inv
                                    top = flat[j0] + (flat[j0 + sx] - flat[j0]) * ax
                                    bot = (flat[j0 + sy]
                                           + (flat[j0 + sy + sx] - flat[j0 + sy]) * ax)
                                    a[x] = a[x] + g * (top + (bot - top) * ay)
                                    ws[x] = ws[x] + g
                        else:
                            for x in range(xa, xb):
                                j0 = ri[x]
                                if j0 >= 0:
                                    a[x] = a[x] + g * flat[j0]
                                    ws[x] = ws[x] + g
                    j = _run(tiles, trow, end, &end)
