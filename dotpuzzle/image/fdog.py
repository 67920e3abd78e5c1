"""Flow-based difference of Gaussians (Kang, Lee & Chui 2007, 2009).

Three steps, compiled with numba (the flow step table with the package, _flow.pyx):

1. Edge tangent flow (ETF): the tangent t0 = perpendicular of the Sobel gradient, refined
   ``etf_iterations`` times by t'(x) = sum_y phi(x,y) t(y) w_m(x,y) w_d(x,y) over a
   (2 mu + 1) window (CLD 2007 eqs. 1-4), applied separably, rows then columns, as FBIA 2009
   does: w_m = (1 + tanh(eta (g(y) - g(x)))) / 2 and w_d = |t(x).t(y)|, phi the sign of that dot.
2. The DoG across the flow, F(x) = sum_t I(x + t n(x)) (G_sc(t) - rho G_ss(t)) with
   sigma_s = 1.6 sigma_c, n the gradient direction (CLD eq. 6-7; I interpolated bilinearly, or
   read at the nearest pixel: ``dog_sampling``), then the Gaussian
   integration along the flow curve through x, H(x) = sum_s G_sm(s) F(c_x(s)) (CLD eq. 9),
   the curve followed in unit steps either from pixel centre to nearest pixel centre
   (:func:`flow_steps`) or at sub-pixel positions, z_(k+1) = z_k + t(z_k), with F and the
   flow read at the nearest pixel or bilinearly (:func:`flow_samples`): ``flow_sampling``.
3. The threshold (CLD eq. 10): a pixel is an edge where H < 0 and 1 + tanh(H) < tau.

Intensities are CIELAB lightness L* in [0, 100], so H and tau are in those units. Iterating
(CLD 3.3) pastes the edges found back into the image as black and filters again with the same
flow, which joins broken lines.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._flow import flow_step
from .rows import over_rows, thread_count


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _etf_pass(tx, ty, mag, ox, oy, radius, eta, vertical):
    # k outside, x inside, one output array per loop: the inner loops vectorise
    h, w = tx.shape
    for yp in prange(h):
        y = np.int64(yp)
        sx = np.zeros(w, np.float32)
        sy = np.zeros(w, np.float32)
        wb = np.empty(w, np.float32)
        t0x = tx[y]
        t0y = ty[y]
        g0 = mag[y]
        for k in range(-radius, radius + 1):
            if vertical:
                yy = y + k
                if yy < 0 or yy >= h:
                    continue
                x0, x1, shift = 0, w, 0
            else:
                yy = y
                x0, x1, shift = max(0, -k), min(w, w - k), k
            n = x1 - x0
            ux = tx[yy, x0 + shift:x1 + shift]
            uy = ty[yy, x0 + shift:x1 + shift]
            gy = mag[yy, x0 + shift:x1 + shift]
            ax = t0x[x0:x1]
            ay = t0y[x0:x1]
            ag = g0[x0:x1]
            for i in range(n):
                z = eta * (gy[i] - ag[i])
                z = min(max(z, np.float32(-3.0)), np.float32(3.0))
                # tanh by its (3,2) Pade form: within 0.025 on [-3, 3], no libm call
                th = z * (np.float32(27.0) + z * z) / (np.float32(27.0) + np.float32(9.0) * z * z)
                # phi * w_m * w_d = w_m * (t(x).t(y))
                wb[i] = np.float32(0.5) * (np.float32(1.0) + th) * (ax[i] * ux[i] + ay[i] * uy[i])
            for i in range(n):
                sx[x0 + i] += wb[i] * ux[i]
            for i in range(n):
                sy[x0 + i] += wb[i] * uy[i]
        for x in range(w):
            nrm = math.sqrt(sx[x] * sx[x] + sy[x] * sy[x])
            if nrm > 1e-12:
                ox[y, x] = sx[x] / nrm
                oy[y, x] = sy[x] / nrm
            else:
                ox[y, x] = t0x[x]
                oy[y, x] = t0y[x]


@njit(fastmath=True, cache=True, nogil=True)
def _sobel(g, gx, gy, y0, y1):
    """Sobel gradients (x, y) with edge pixels repeated, as scipy.ndimage.sobel 'reflect'."""
    h, w = g.shape
    for y in range(y0, y1):
        ym = max(y - 1, 0)
        yq = min(y + 1, h - 1)
        for x in range(w):
            xm = max(x - 1, 0)
            xq = min(x + 1, w - 1)
            gx[y, x] = (g[ym, xq] + 2 * g[y, xq] + g[yq, xq]) - (g[ym, xm] + 2 * g[y, xm] + g[yq, xm])
            gy[y, x] = (g[yq, xm] + 2 * g[yq, x] + g[yq, xq]) - (g[ym, xm] + 2 * g[ym, x] + g[ym, xq])


def edge_tangent_flow(gray, radius=5, iterations=3, eta=1.0):
    """The edge tangent flow of a grayscale image.

    Parameters
    ----------
    gray : ndarray, shape (H, W)
    radius : int
        Kernel radius mu.
    iterations : int
        Refinement rounds (each a row pass and a column pass).
    eta : float
        Steepness of the magnitude weight w_m.

    Returns
    -------
    tx, ty : ndarray of float32, shape (H, W)
        Unit tangent vectors (zero where the image is flat).
    """
    g = np.ascontiguousarray(gray, dtype=np.float32)
    gx = np.empty_like(g)
    gy = np.empty_like(g)
    over_rows(_sobel, g.shape[0], g, gx, gy)
    mag = np.hypot(gx, gy)
    top = float(mag.max())
    norm = np.where(mag > 1e-9, mag, 1.0)
    # tangent = gradient rotated by 90 degrees
    tx = (-gy / norm).astype(np.float32)
    ty = (gx / norm).astype(np.float32)
    mag = (mag / top if top > 0 else mag).astype(np.float32)
    ox = np.empty_like(tx)
    oy = np.empty_like(ty)
    for _ in range(iterations):
        _etf_pass(tx, ty, mag, ox, oy, radius, eta, False)
        _etf_pass(ox, oy, mag, tx, ty, radius, eta, True)
    return tx, ty


@njit(fastmath=True, cache=True, nogil=True)
def _dog_across(img, tx, ty, kernel, tiles, rows, out, i0, i1):
    # bilinear samples along the gradient direction, clamped to the image without branches
    # and in float32, so that the inner loop vectorises with gathers. Only the pixels of the
    # tiles marked in ``tiles`` (TILE x TILE pixels each), in the tile rows rows[i0:i1].
    h, w = img.shape
    r = kernel.shape[0] // 2
    xmax = np.float32(w - 1.001)
    ymax = np.float32(h - 1.001)
    zero = np.float32(0.0)
    for i in range(i0, i1):
        trow = rows[i]
        for y in range(trow * TILE, min(h, trow * TILE + TILE)):
            fy0 = np.float32(y)
            for xa, xb in _runs(tiles[trow], w):
                for x in range(xa, xb):
                    nx = ty[y, x]           # gradient direction n = tangent rotated back
                    ny = -tx[y, x]
                    fx0 = np.float32(x)
                    acc = np.float32(0.0)
                    for k in range(-r, r + 1):
                        kk = np.float32(k)
                        px = min(max(fx0 + kk * nx, zero), xmax)
                        py = min(max(fy0 + kk * ny, zero), ymax)
                        x0 = np.int64(px)
                        y0 = np.int64(py)
                        ax = px - np.float32(x0)
                        ay = py - np.float32(y0)
                        a = img[y0, x0]
                        b = img[y0, x0 + 1]
                        c = img[y0 + 1, x0]
                        d = img[y0 + 1, x0 + 1]
                        top = a + (b - a) * ax
                        bot = c + (d - c) * ax
                        acc += kernel[k + r] * (top + (bot - top) * ay)
                    out[y, x] = acc


@njit(fastmath=True, cache=True, nogil=True)
def _dog_across_nearest(img, tx, ty, kernel, tiles, rows, out, i0, i1):
    # the nearest pixel of each sample, as open implementations of CLD read the image (e.g.
    # SSARCandy/Coherent-Line-Drawing): one load per tap instead of bilinear's four, 1.8x faster
    h, w = img.shape
    r = kernel.shape[0] // 2
    xmax = np.float32(w - 1)
    ymax = np.float32(h - 1)
    zero = np.float32(0.0)
    half = np.float32(0.5)
    for i in range(i0, i1):
        trow = rows[i]
        for y in range(trow * TILE, min(h, trow * TILE + TILE)):
            fy0 = np.float32(y) + half           # floor(p + 1/2) rounds p to its pixel
            for xa, xb in _runs(tiles[trow], w):
                for x in range(xa, xb):
                    nx = ty[y, x]
                    ny = -tx[y, x]
                    fx0 = np.float32(x) + half
                    acc = np.float32(0.0)
                    for k in range(-r, r + 1):
                        kk = np.float32(k)
                        px = min(max(fx0 + kk * nx, zero), xmax)
                        py = min(max(fy0 + kk * ny, zero), ymax)
                        acc += kernel[k + r] * img[np.int64(py), np.int64(px)]
                    out[y, x] = acc


TILE = 4
TILE_WORD = np.uint32        # TILE bytes


@njit(cache=True, nogil=True)
def _runs(marked, w):
    """The pixel ranges [xa, xb) of the runs of marked tiles in one tile row."""
    out = []
    n = marked.shape[0]
    j = 0
    while j < n:
        if not marked[j]:
            j += 1
            continue
        k = j
        while k < n and marked[k]:
            k += 1
        out.append((j * TILE, min(w, k * TILE)))
        j = k
    return out


def _tile_rows(n_rows):
    """The tile rows interleaved by thread (0, 2, 4, ..., 1, 3, ...), so that
    :func:`~dotpuzzle.image.rows.over_rows`'s equal bands share a picture's busy rows."""
    count = max(1, min(thread_count(), n_rows))
    return np.concatenate([np.arange(k, n_rows, count) for k in range(count)]).astype(np.int64)


def changed_tiles(edges, reach):
    """The tiles whose pixels read, within ``reach`` pixels (per axis), a pixel of ``edges``.

    An iteration of FDoG changes the image only at the edges it pastes back, so the DoG of a
    pixel whose samples all lie farther than that is the one the previous round computed.
    """
    h, w = edges.shape
    th, tw = -(-h // TILE), -(-w // TILE)
    pad = np.zeros((th * TILE, tw * TILE), bool)
    pad[:h, :w] = edges
    # a tile row's TILE bytes per tile as one word (40 times as fast as numpy's any over
    # the two short axes)
    words = pad.view(TILE_WORD).reshape(th, TILE, tw)
    occupied = np.bitwise_or.reduce(words, axis=1) != 0
    # |floor(a / T) - floor(b / T)| <= ceil(|a - b| / T): dilate by that many tiles
    d = -(-reach // TILE)
    return _dilate_square(occupied, d)


def _dilate_square(marked, d):
    # a Chebyshev dilation by d cells as two running maxima (separable, exact)
    out = marked.copy()
    for axis in (0, 1):
        src = out.copy()
        n = src.shape[axis]
        for k in range(1, d + 1):
            if k >= n:
                break
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis], hi[axis] = slice(k, None), slice(None, -k)
            out[tuple(lo)] |= src[tuple(hi)]
            out[tuple(hi)] |= src[tuple(lo)]
    return out


def dog_across(img, tx, ty, kernel, sampling="bilinear", out=None, tiles=None):
    """F of CLD eq. 6-7 at every pixel, or, with ``out`` and ``tiles``, only in the marked
    tiles of ``out`` (the rest kept as they are)."""
    h, w = img.shape
    if out is None:
        out = np.empty_like(img)
    if tiles is None:
        tiles = np.ones((-(-h // TILE), -(-w // TILE)), bool)
    rows = _tile_rows(tiles.shape[0])
    over_rows(_dog_across_nearest if sampling == "nearest" else _dog_across, len(rows), img,
              tx, ty, kernel, tiles, rows, out)
    return out


BLOCK = 2048


@njit(fastmath=True, cache=True, nogil=True)
def _integrate_along(f, nxt, gauss, todo, acc, wsum, part, wpart, cur, i0, i1):
    """The sums of H(p) = sum_s G(s) F(c_p(s)) / sum_s G(s) along the flow curve through the
    pixels p = todo[i0:i1]: the numerator into ``acc``, the denominator into ``wsum`` (see
    :func:`_divide`).

    The pixels go in blocks of :data:`BLOCK`; a block's curves advance one step at a time
    together, so every step is a gather with no dependency between pixels, and only the
    current state of each curve is kept (a table of all the curves' pixels would be
    2 S x H x W and cost more in page faults than in work); a block's curves stay near one
    another, so its state and reads stay in the cache through its steps. Each pixel's sum
    is made in the order of its steps (one loop per step: nothing to reassociate), so a
    pixel has the same bits whichever pixels are integrated with it.
    """
    steps = gauss.shape[0] - 1
    for b0 in range(i0, i1, BLOCK):
        b1 = min(i1, b0 + BLOCK)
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
                        part[i] += g * f[c >> 1]
                        wpart[i] += g
                        cur[i] = -1 if last else nxt[c]
        for i in range(b0, b1):
            acc[todo[i]] = part[i]
            wsum[todo[i]] = wpart[i]


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _divide(acc, wsum, out):
    """H = acc / wsum for :func:`_integrate_along`'s sums, over the whole image every time.

    With fastmath a vectorised float32 division is a reciprocal estimate refined once, a
    scalar one exact, so a pixel's bits depend on whether it falls in the vectorised part of
    prange's chunk: this is the loop that integrating the whole image in parallel always
    ended with, over the same chunks, so H keeps its bits.
    """
    for p in prange(acc.shape[0]):
        out[p] = acc[p] / wsum[p]


@njit(fastmath=True, cache=True, nogil=True)
def _trace_flow(tx, ty, idx, frac, y0, y1):
    """The flow curve c_x through every pixel, traced at sub-pixel positions (CLD eq. 9).

    Euler steps of unit length, z_(k+1) = z_k + t(z_k), both ways from the pixel centre, the
    tangent read bilinearly at z_k after each of its four corners is turned to agree with the
    heading (the flow has no sign). ``idx[y, way * S + k, x]`` is the top-left pixel (flat
    index) of sample k + 1 on the curve of pixel (x, y), -1 once the curve has left the image
    or reached a flat area (the four tangents vanish or cancel), and ``frac`` its bilinear
    fractions in 255ths, x in the low byte. A row's curves advance one step at a time
    together, so that the loop over x has no dependency and runs without waiting on the
    previous step's loads.
    """
    h, w = tx.shape
    steps = idx.shape[1] // 2
    xlo = np.float32(-0.5)
    xhi = np.float32(w - 0.5)
    yhi = np.float32(h - 0.5)
    xmax = np.float32(w - 1.001)
    ymax = np.float32(h - 1.001)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    q = np.float32(255.0)
    half = np.float32(0.5)
    tiny = np.float32(1e-12)
    for y in range(y0, y1):
        px = np.empty(w, np.float32)
        py = np.empty(w, np.float32)
        dx = np.empty(w, np.float32)
        dy = np.empty(w, np.float32)
        alive = np.empty(w, np.float32)          # float, not bool: the loop stays branch-free
        for way in range(2):
            sgn = one if way == 0 else -one
            for x in range(w):
                px[x] = np.float32(x)
                py[x] = np.float32(y)
                dx[x] = sgn * tx[y, x]
                dy[x] = sgn * ty[y, x]
                alive[x] = one if (dx[x] != zero or dy[x] != zero) else zero
            for s in range(steps):
                ri = idx[y, way * steps + s]
                rf = frac[y, way * steps + s]
                for x in range(w):
                    nx = px[x] + dx[x]
                    ny = py[x] + dy[x]
                    cx = min(max(nx, zero), xmax)
                    cy = min(max(ny, zero), ymax)
                    x0 = np.int32(cx)
                    y0 = np.int32(cy)
                    ax = cx - np.float32(x0)
                    ay = cy - np.float32(y0)
                    bx = one - ax
                    by = one - ay
                    hx = dx[x]
                    hy = dy[x]
                    v0x = tx[y0, x0]
                    v0y = ty[y0, x0]
                    v1x = tx[y0, x0 + 1]
                    v1y = ty[y0, x0 + 1]
                    v2x = tx[y0 + 1, x0]
                    v2y = ty[y0 + 1, x0]
                    v3x = tx[y0 + 1, x0 + 1]
                    v3y = ty[y0 + 1, x0 + 1]
                    c0 = bx * by if v0x * hx + v0y * hy >= zero else -bx * by
                    c1 = ax * by if v1x * hx + v1y * hy >= zero else -ax * by
                    c2 = bx * ay if v2x * hx + v2y * hy >= zero else -bx * ay
                    c3 = ax * ay if v3x * hx + v3y * hy >= zero else -ax * ay
                    ux = c0 * v0x + c1 * v1x + c2 * v2x + c3 * v3x
                    uy = c0 * v0y + c1 * v1y + c2 * v2y + c3 * v3y
                    m2 = ux * ux + uy * uy
                    r = one / np.sqrt(m2 + tiny)
                    dx[x] = ux * r
                    dy[x] = uy * r
                    px[x] = nx
                    py[x] = ny
                    inside = (nx >= xlo) & (ny >= xlo) & (nx < xhi) & (ny < yhi)
                    a = alive[x] if inside and m2 > tiny else zero
                    alive[x] = a
                    ri[x] = y0 * w + x0 if a > zero else -1
                    rf[x] = np.uint16(np.int32(ax * q + half) + 256 * np.int32(ay * q + half))


@njit(fastmath=True, cache=True, nogil=True)
def _integrate_samples(f, idx, frac, gauss, tiles, rows, acc, wsum, i0, i1):
    """The sums of :func:`_integrate_along`, F read bilinearly at the samples of
    :func:`_trace_flow`, in the tiles marked in ``tiles`` of the tile rows rows[i0:i1]."""
    h, w = f.shape
    steps = gauss.shape[0] - 1
    inv = np.float32(1.0 / 255.0)
    zero = np.float32(0.0)
    flat = f.ravel()
    for i in range(i0, i1):
        trow = rows[i]
        for y in range(trow * TILE, min(h, trow * TILE + TILE)):
            a = acc[y]
            ws = wsum[y]
            for xa, xb in _runs(tiles[trow], w):
                for x in range(xa, xb):
                    a[x] = gauss[0] * f[y, x]
                    ws[x] = gauss[0]
                # k outside, x inside: each pixel's sum in the order of k, never reassociated
                for k in range(2 * steps):
                    g = gauss[k % steps + 1]
                    ri = idx[y, k]
                    rf = frac[y, k]
                    for x in range(xa, xb):
                        j0 = ri[x]
                        gk = g if j0 >= 0 else zero
                        j = j0 if j0 >= 0 else 0
                        c = np.int32(rf[x])
                        ax = np.float32(c & 255) * inv
                        ay = np.float32(c >> 8) * inv
                        top = flat[j] + (flat[j + 1] - flat[j]) * ax
                        bot = flat[j + w] + (flat[j + w + 1] - flat[j + w]) * ax
                        a[x] += gk * (top + (bot - top) * ay)
                        ws[x] += gk


@njit(fastmath=True, cache=True, nogil=True)
def _trace_flow_rounded(tx, ty, idx, y0, y1):
    """As :func:`_trace_flow`, but the tangent and F read at the pixel nearest to z_k.

    The curve keeps its sub-pixel position, so it does not drift off an oblique edge; only the
    reads are rounded, as in the authors' own code (GetFlowDoG of CLD's fdog.cpp).
    ``idx[y, way * S + k, x]`` is that pixel (flat index), or -1.
    """
    h, w = tx.shape
    steps = idx.shape[1] // 2
    xlo = np.float32(-0.5)
    xhi = np.float32(w - 0.5)
    yhi = np.float32(h - 0.5)
    xmax = np.float32(w - 1)
    ymax = np.float32(h - 1)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    half = np.float32(0.5)
    for y in range(y0, y1):
        px = np.empty(w, np.float32)
        py = np.empty(w, np.float32)
        dx = np.empty(w, np.float32)
        dy = np.empty(w, np.float32)
        alive = np.empty(w, np.float32)
        for way in range(2):
            sgn = one if way == 0 else -one
            for x in range(w):
                px[x] = np.float32(x)
                py[x] = np.float32(y)
                dx[x] = sgn * tx[y, x]
                dy[x] = sgn * ty[y, x]
                alive[x] = one if (dx[x] != zero or dy[x] != zero) else zero
            for s in range(steps):
                ri = idx[y, way * steps + s]
                for x in range(w):
                    nx = px[x] + dx[x]
                    ny = py[x] + dy[x]
                    ix = np.int32(min(max(nx + half, zero), xmax))
                    iy = np.int32(min(max(ny + half, zero), ymax))
                    ux = tx[iy, ix]
                    uy = ty[iy, ix]
                    sg = one if ux * dx[x] + uy * dy[x] >= zero else -one
                    inside = (nx >= xlo) & (ny >= xlo) & (nx < xhi) & (ny < yhi)
                    a = alive[x] if inside and (ux != zero or uy != zero) else zero
                    dx[x] = sg * ux
                    dy[x] = sg * uy
                    px[x] = nx
                    py[x] = ny
                    alive[x] = a
                    ri[x] = iy * w + ix if a > zero else -1


@njit(fastmath=True, cache=True, nogil=True)
def _integrate_rounded(f, idx, gauss, tiles, rows, acc, wsum, i0, i1):
    """The sums of :func:`_integrate_along`, F read at the pixels of
    :func:`_trace_flow_rounded`, in the tiles marked in ``tiles`` of the tile rows rows[i0:i1]."""
    h, w = f.shape
    steps = gauss.shape[0] - 1
    zero = np.float32(0.0)
    flat = f.ravel()
    for i in range(i0, i1):
        trow = rows[i]
        for y in range(trow * TILE, min(h, trow * TILE + TILE)):
            a = acc[y]
            ws = wsum[y]
            for xa, xb in _runs(tiles[trow], w):
                for x in range(xa, xb):
                    a[x] = gauss[0] * f[y, x]
                    ws[x] = gauss[0]
                for k in range(2 * steps):
                    g = gauss[k % steps + 1]
                    ri = idx[y, k]
                    for x in range(xa, xb):
                        j = ri[x]
                        gk = g if j >= 0 else zero
                        a[x] += gk * flat[j if j >= 0 else 0]
                        ws[x] += gk


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _divide_rows(acc, wsum, out):
    """H = acc / wsum row by row, for the sums of :func:`_integrate_samples` and
    :func:`_integrate_rounded`: as :func:`_divide`, the loop their division always was."""
    h, w = acc.shape
    for yp in prange(h):
        y = np.int64(yp)
        a = acc[y]
        ws = wsum[y]
        o = out[y]
        for x in range(w):
            o[x] = a[x] / ws[x]


def _gauss(sigma, r):
    t = np.arange(-r, r + 1, dtype=np.float64)
    return np.exp(-t * t / (2 * sigma * sigma)) / (math.sqrt(2 * math.pi) * sigma)


def flow_steps(tx, ty):
    """The table of single steps along the flow (``_flow.pyx``'s ``flow_step``, compiled with
    the package: numba took 0.3-0.4 s to compile it on a first run)."""
    nxt = np.empty(2 * tx.size, dtype=np.int32)
    over_rows(flow_step, tx.shape[0], np.ascontiguousarray(tx, np.float32),
              np.ascontiguousarray(ty, np.float32), nxt)
    return nxt


def _flow_length(sigma_m):
    return int(math.ceil(3 * sigma_m))


def flow_samples(tx, ty, sigma_m=3.0, reads="bilinear"):
    """The sub-pixel samples of every flow curve, out to 3 sigma_m.

    ``reads="bilinear"``: ``(idx, frac)`` of :func:`_trace_flow`; ``"rounded"``: ``(idx, None)``
    of :func:`_trace_flow_rounded`.
    """
    steps = _flow_length(sigma_m)
    h, w = tx.shape
    tx = np.ascontiguousarray(tx, np.float32)
    ty = np.ascontiguousarray(ty, np.float32)
    idx = np.empty((h, 2 * steps, w), dtype=np.int32)
    if reads == "rounded":
        over_rows(_trace_flow_rounded, h, tx, ty, idx)
        return idx, None
    frac = np.empty((h, 2 * steps, w), dtype=np.uint16)
    over_rows(_trace_flow, h, tx, ty, idx, frac)
    return idx, frac


def _flow_table(tx, ty, sigma_m, flow_sampling):
    """The table of the flow curves that ``flow_sampling`` integrates along."""
    if flow_sampling == "nearest":
        return flow_steps(tx, ty)
    return flow_samples(tx, ty, sigma_m, "rounded" if flow_sampling == "subpixel" else "bilinear")


def fdog_response(lightness, tx, ty, sigma_c=1.0, sigma_m=3.0, rho=0.99, steps=None,
                  truncate=3.0, sampling="bilinear", flow_sampling="nearest"):
    """The FDoG response H of CLD eq. 9 (negative on the dark side of an edge).

    Parameters
    ----------
    lightness : ndarray, shape (H, W)
        CIELAB L* in [0, 100].
    tx, ty : ndarray
        The edge tangent flow from :func:`edge_tangent_flow`.
    sigma_c, sigma_m, rho : float
        DoG centre sigma, integration sigma, surround weight.
    steps : ndarray or tuple, optional
        The flow's table for ``flow_sampling``, when already computed: :func:`flow_steps`
        (nearest) or :func:`flow_samples`.
    truncate : float
        The DoG kernel's half-width in surround sigmas.
    sampling : {"bilinear", "nearest"}
        How the DoG reads the image between pixels.
    flow_sampling : {"nearest", "subpixel", "bilinear"}
        How the integration along the flow (CLD eq. 9) follows the curve c_x: each unit step
        snapped to the nearest pixel centre (:func:`flow_steps`); or kept at its sub-pixel
        position, with the flow and F read at the nearest pixel (``subpixel``, the authors'
        code) or bilinearly (``bilinear``), see :func:`flow_samples`. Snapped steps drift off
        an oblique edge: one at 20-30 degrees from an axis loses about a tenth of its peak
        response, a faint one half.
    """
    img = np.ascontiguousarray(lightness, dtype=np.float32)
    kernel = dog_kernel(sigma_c, rho, truncate)
    if steps is None:
        steps = _flow_table(tx, ty, sigma_m, flow_sampling)
    return _integrate(dog_across(img, tx, ty, kernel, sampling), steps, sigma_m,
                      flow_sampling)[0]


def dog_kernel(sigma_c, rho, truncate=3.0):
    """The DoG across the flow, G_sc - rho G_ss with sigma_s = 1.6 sigma_c (CLD eq. 7), out to
    ``truncate`` surround sigmas."""
    sigma_s = 1.6 * sigma_c
    r = int(math.ceil(truncate * sigma_s))
    return (_gauss(sigma_c, r) - rho * _gauss(sigma_s, r)).astype(np.float32)


def _integrate(f, steps, sigma_m, flow_sampling, sums=None, tiles=None):
    """H = the Gaussian integration of F along the flow curves (CLD eq. 9), and its sums.

    With ``sums`` (the sums of an earlier call on the same flow) and ``tiles``, the sums are
    made anew only for the pixels in the marked tiles, the rest kept; H is divided out over
    the whole image, as it was, so that every pixel has the bits of a whole computation.
    """
    s = np.arange(_flow_length(sigma_m) + 1, dtype=np.float64)
    gauss = np.exp(-s * s / (2 * sigma_m * sigma_m)).astype(np.float32)
    if sums is None:
        sums = _spaced(f.shape), _spaced(f.shape)
        tiles = None
    acc, wsum = sums
    hres = _spaced(f.shape)
    if flow_sampling == "nearest":
        todo = np.arange(f.size) if tiles is None else np.flatnonzero(
            _tile_pixels(tiles, f.shape))
        part, wpart = np.empty(todo.size, np.float32), np.empty(todo.size, np.float32)
        cur = np.empty(todo.size, np.int32)
        over_rows(_integrate_along, todo.size, f.ravel(), steps, gauss, todo, acc.ravel(),
                  wsum.ravel(), part, wpart, cur)
        _divide(acc.ravel(), wsum.ravel(), hres.ravel())
        return hres, sums
    if tiles is None:
        tiles = np.ones((-(-f.shape[0] // TILE), -(-f.shape[1] // TILE)), bool)
    rows = _tile_rows(tiles.shape[0])
    if steps[1] is None:
        over_rows(_integrate_rounded, len(rows), f, steps[0], gauss, tiles, rows, acc, wsum)
    else:
        over_rows(_integrate_samples, len(rows), f, steps[0], steps[1], gauss, tiles, rows,
                  acc, wsum)
    _divide_rows(acc, wsum, hres)
    return hres, sums


def _spaced(shape):
    """An empty float32 array followed by 1 KiB unused.

    A vectorised loop that writes one array while reading another runs only after LLVM's
    check that the two start some vectors apart (a few hundred bytes); if not, it runs
    scalar, and fastmath's vectorised division rounds differently from a scalar one. The
    arrays of an image of under 64 pixels could lie that close (their H then changed with
    where numpy put them, found in tests); spaced, they never do.
    """
    n = int(np.prod(shape))
    return np.empty(n + 256, np.float32)[:n].reshape(shape)


def _tile_pixels(tiles, shape):
    """The pixel mask of the marked tiles."""
    h, w = shape
    return np.repeat(np.repeat(tiles, TILE, axis=0), TILE, axis=1)[:h, :w]


def fdog_edges(lightness, tx, ty, sigma_c=1.0, sigma_m=3.0, rho=0.99, tau=0.35, iterations=3,
               truncate=3.0, mode="tanh", sampling="bilinear", flow_sampling="nearest"):
    """Binary edge map M (True = edge) by iterated FDoG (CLD eq. 10 and section 3.3).

    ``mode``: ``tanh`` thresholds 1 + tanh(H) (CLD eq. 10, H in L* units); ``minmax`` thresholds
    H min-max normalised over the image, as some open implementations do. ``sampling`` and
    ``flow_sampling`` as in :func:`fdog_response`.

    Returns
    -------
    edges : ndarray of bool
    response : ndarray of float32
        H of the last iteration.
    """
    base = np.ascontiguousarray(lightness, dtype=np.float32)
    steps = _flow_table(tx, ty, sigma_m, flow_sampling)
    # H < 0 and 1 + tanh(H) < tau is H < atanh(tau - 1) (for tau >= 1 just H < 0): one
    # comparison instead of a tanh per pixel
    limit = -math.inf if tau <= 0 else (math.atanh(tau - 1.0) if tau < 1 else 0.0)
    kernel = dog_kernel(sigma_c, rho, truncate)
    reach = kernel.shape[0] // 2 + 1          # how far (per axis) a pixel's DoG reads
    img = base
    edges = np.zeros(img.shape, dtype=bool)
    pasted = edges
    # a flow curve's samples (and bilinear reads) lie within this of its pixel, per axis
    flow_reach = _flow_length(sigma_m) + 1
    f = hres = sums = None
    for _ in range(iterations):
        # a pixel's F reads the image within ``reach`` of it, and a round changes the image
        # only where the edges pasted back changed: F is computed again only near those,
        # and H only where the flow curve reads an F that changed (the same bytes as
        # computing both anew)
        if f is None:
            f = dog_across(img, tx, ty, kernel, sampling)
            hres, sums = _integrate(f, steps, sigma_m, flow_sampling)
        else:
            last = f.copy()
            dog_across(img, tx, ty, kernel, sampling, out=f,
                       tiles=changed_tiles(edges != pasted, reach))
            hres, sums = _integrate(f, steps, sigma_m, flow_sampling, sums,
                                    changed_tiles(f != last, flow_reach))
        pasted = edges
        if mode == "minmax":
            # the other reading of the threshold: H min-max normalised to [0, 1] per image
            lo, hi = float(hres.min()), float(hres.max())
            edges = (hres - lo) / max(hi - lo, 1e-12) < tau
        else:
            edges = hres < limit
        img = np.where(edges, np.float32(0.0), base)
    return edges, hres
