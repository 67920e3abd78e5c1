"""Flow-based difference of Gaussians (Kang, Lee & Chui 2007, 2009).

Three steps, all compiled with numba:

1. Edge tangent flow (ETF): the tangent t0 = perpendicular of the Sobel gradient, refined
   ``etf_iterations`` times by t'(x) = sum_y phi(x,y) t(y) w_m(x,y) w_d(x,y) over a
   (2 mu + 1) window (CLD 2007 eqs. 1-4), applied separably, rows then columns, as FBIA 2009
   does: w_m = (1 + tanh(eta (g(y) - g(x)))) / 2 and w_d = |t(x).t(y)|, phi the sign of that dot.
2. The DoG across the flow, F(x) = sum_t I(x + t n(x)) (G_sc(t) - rho G_ss(t)) with
   sigma_s = 1.6 sigma_c, n the gradient direction (CLD eq. 6-7), then the Gaussian
   integration along the flow curve through x, H(x) = sum_s G_sm(s) F(c_x(s)) (CLD eq. 9).
3. The threshold (CLD eq. 10): a pixel is an edge where H < 0 and 1 + tanh(H) < tau.

Intensities are CIELAB lightness L* in [0, 100], so H and tau are in those units. Iterating
(CLD 3.3) pastes the edges found back into the image as black and filters again with the same
flow, which joins broken lines.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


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


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _sobel(g):
    """Sobel gradients (x, y) with edge pixels repeated, as scipy.ndimage.sobel 'reflect'."""
    h, w = g.shape
    gx = np.empty_like(g)
    gy = np.empty_like(g)
    for yp in prange(h):
        y = np.int64(yp)
        ym = max(y - 1, 0)
        yq = min(y + 1, h - 1)
        for x in range(w):
            xm = max(x - 1, 0)
            xq = min(x + 1, w - 1)
            gx[y, x] = (g[ym, xq] + 2 * g[y, xq] + g[yq, xq]) - (g[ym, xm] + 2 * g[y, xm] + g[yq, xm])
            gy[y, x] = (g[yq, xm] + 2 * g[yq, x] + g[yq, xq]) - (g[ym, xm] + 2 * g[ym, x] + g[ym, xq])
    return gx, gy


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
    gx, gy = _sobel(g)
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


@njit(fastmath=True, inline="always")
def _bilinear(img, x, y):
    h, w = img.shape
    if x < 0.0:
        x = 0.0
    if y < 0.0:
        y = 0.0
    if x > w - 1.001:
        x = w - 1.001
    if y > h - 1.001:
        y = h - 1.001
    x0 = int(x)
    y0 = int(y)
    fx = x - x0
    fy = y - y0
    return ((img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx) * (1 - fy)
            + (img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx) * fy)


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _dog_across(img, tx, ty, kernel, out):
    h, w = img.shape
    r = kernel.shape[0] // 2
    for yp in prange(h):
        y = np.int64(yp)
        for x in range(w):
            # gradient direction n = tangent rotated back
            nx = ty[y, x]
            ny = -tx[y, x]
            acc = 0.0
            for k in range(-r, r + 1):
                acc += kernel[k + r] * _bilinear(img, x + k * nx, y + k * ny)
            out[y, x] = acc


@njit(parallel=True, cache=True, nogil=True)
def _flow_step(tx, ty, nxt):
    """One unit step along the flow from every (pixel, way) state.

    State 2p walks from pixel p along +t(p), state 2p+1 along -t(p). The step lands on the
    nearest pixel q and continues along +-t(q), whichever keeps the heading (the flow has no
    sign). -1: the step leaves the image or reaches a flat area.
    """
    h, w = tx.shape
    for yp in prange(h):
        y = np.int64(yp)
        for x in range(w):
            p = y * w + x
            for way in range(2):
                dx = tx[y, x] if way == 0 else -tx[y, x]
                dy = ty[y, x] if way == 0 else -ty[y, x]
                ix = np.int64(math.floor(x + dx + 0.5))
                iy = np.int64(math.floor(y + dy + 0.5))
                if (dx == 0.0 and dy == 0.0) or ix < 0 or iy < 0 or ix >= w or iy >= h:
                    nxt[2 * p + way] = -1
                else:
                    q = iy * w + ix
                    back = tx[iy, ix] * dx + ty[iy, ix] * dy < 0.0
                    if tx[iy, ix] == 0.0 and ty[iy, ix] == 0.0:
                        nxt[2 * p + way] = -1
                    else:
                        nxt[2 * p + way] = np.int32(2 * q + (1 if back else 0))


@njit(parallel=True, cache=True, nogil=True)
def _follow(nxt, steps, out):
    n = out.shape[1]
    cur = np.empty(n, np.int32)      # the current state of every curve, small enough to cache
    for way in range(2):
        for p in prange(n):
            c = nxt[2 * p + way]
            cur[p] = c
            out[way * steps, p] = c >> 1 if c >= 0 else -1
        for s in range(1, steps):
            row = way * steps + s
            for p in prange(n):
                c = cur[p]
                if c >= 0:
                    c = nxt[c]
                    cur[p] = c
                out[row, p] = c >> 1 if c >= 0 else -1


@njit(parallel=True, fastmath=True, cache=True, nogil=True)
def _integrate_along(f, curves, gauss, out):
    steps = curves.shape[0] // 2
    n = f.shape[0]
    for p in prange(n):
        acc = gauss[0] * f[p]
        wsum = gauss[0]
        for o in range(2 * steps):
            q = curves[o, p]
            if q >= 0:
                g = gauss[o % steps + 1]
                acc += g * f[q]
                wsum += g
        out[p] = acc / wsum


def _gauss(sigma, r):
    t = np.arange(-r, r + 1, dtype=np.float64)
    return np.exp(-t * t / (2 * sigma * sigma)) / (math.sqrt(2 * math.pi) * sigma)


def flow_curves(tx, ty, sigma_m=3.0, out=None):
    """The flow curves through every pixel, as used by :func:`fdog_response`.

    Returns
    -------
    ndarray of int32, shape (2 S, H W)
        Row s < S: the pixel (flat index) s+1 steps forwards along the flow; rows S.. the same
        backwards; -1 where the curve has ended. S = ceil(3 sigma_m).

    Notes
    -----
    Each step moves to the nearest pixel and follows that pixel's tangent, so a step from a
    pixel is the same wherever the curve came from: one table of steps for the whole image,
    followed by gathers that run in parallel, instead of a chain of dependent loads per pixel.
    """
    steps = int(math.ceil(3 * sigma_m))
    nxt = np.empty(2 * tx.size, dtype=np.int32)
    _flow_step(np.ascontiguousarray(tx), np.ascontiguousarray(ty), nxt)
    # a fresh array of this size costs more in page faults than following the curves does,
    # so callers filtering several levels pass one buffer in
    if out is None or out.shape != (2 * steps, tx.size):
        out = np.empty((2 * steps, tx.size), dtype=np.int32)
    _follow(nxt, steps, out)
    return out


def fdog_response(lightness, tx, ty, sigma_c=1.0, sigma_m=3.0, rho=0.99, curves=None,
                  truncate=3.0):
    """The FDoG response H of CLD eq. 9 (negative on the dark side of an edge).

    Parameters
    ----------
    lightness : ndarray, shape (H, W)
        CIELAB L* in [0, 100].
    tx, ty : ndarray
        The edge tangent flow from :func:`edge_tangent_flow`.
    sigma_c, sigma_m, rho : float
        DoG centre sigma, integration sigma, surround weight.
    curves : ndarray, optional
        :func:`flow_curves` of the flow, when already computed.
    truncate : float
        The DoG kernel's half-width in surround sigmas.
    """
    img = np.ascontiguousarray(lightness, dtype=np.float32)
    sigma_s = 1.6 * sigma_c
    r = int(math.ceil(truncate * sigma_s))
    kernel = (_gauss(sigma_c, r) - rho * _gauss(sigma_s, r)).astype(np.float32)
    f = np.empty_like(img)
    _dog_across(img, tx, ty, kernel, f)
    if curves is None:
        curves = flow_curves(tx, ty, sigma_m)
    s = np.arange(curves.shape[0] // 2 + 1, dtype=np.float64)
    gauss = np.exp(-s * s / (2 * sigma_m * sigma_m)).astype(np.float32)
    hres = np.empty(img.size, np.float32)
    _integrate_along(f.ravel(), curves, gauss, hres)
    return hres.reshape(img.shape)


def fdog_edges(lightness, tx, ty, sigma_c=1.0, sigma_m=3.0, rho=0.99, tau=0.35, iterations=3,
               truncate=3.0, buffer=None, mode="tanh"):
    """Binary edge map M (True = edge) by iterated FDoG (CLD eq. 10 and section 3.3).

    ``buffer``: an int32 array of shape (2 ceil(3 sigma_m), H W) to hold the flow curves.
    ``mode``: ``tanh`` thresholds 1 + tanh(H) (CLD eq. 10, H in L* units); ``minmax`` thresholds
    H min-max normalised over the image, as some open implementations do.

    Returns
    -------
    edges : ndarray of bool
    response : ndarray of float32
        H of the last iteration.
    """
    base = np.ascontiguousarray(lightness, dtype=np.float32)
    curves = flow_curves(tx, ty, sigma_m, buffer)
    img = base
    edges = np.zeros(img.shape, dtype=bool)
    hres = None
    for _ in range(iterations):
        hres = fdog_response(img, tx, ty, sigma_c, sigma_m, rho, curves, truncate)
        if mode == "minmax":
            # the other reading of the threshold: H min-max normalised to [0, 1] per image
            lo, hi = float(hres.min()), float(hres.max())
            edges = (hres - lo) / max(hi - lo, 1e-12) < tau
        else:
            edges = (hres < 0) & (1.0 + np.tanh(hres) < tau)
        img = np.where(edges, np.float32(0.0), base)
    return edges, hres
