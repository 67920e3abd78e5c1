"""Flow-based difference of Gaussians (Kang, Lee & Chui 2007, 2009).

Three steps, their kernels in ``_fdog.pyx`` and ``_flow.pyx`` (Cython, compiled with the
package, run in bands of rows on threads by :mod:`dotpuzzle.image.rows`):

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

from ._flow import flow_step
from .rows import kernels, over_rows, thread_count

_fdog = kernels("_fdog")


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
    over_rows(_fdog.sobel, g.shape[0], g, gx, gy)
    mag = np.hypot(gx, gy)
    top = float(mag.max())
    norm = np.where(mag > 1e-9, mag, 1.0)
    # tangent = gradient rotated by 90 degrees
    tx = np.negative(gy, out=gy)
    tx /= norm
    ty = np.divide(gx, norm, out=gx)
    if top > 0:
        mag /= np.float32(top)
    ox = np.empty_like(tx)
    oy = np.empty_like(ty)
    for _ in range(iterations):
        over_rows(_fdog.etf_pass, g.shape[0], tx, ty, mag, ox, oy, radius, eta, False)
        over_rows(_fdog.etf_pass, g.shape[0], ox, oy, mag, tx, ty, radius, eta, True)
    return tx, ty


TILE = _fdog.TILE_SIDE       # pixels a side, as the kernels have it
TILE_WORD = np.uint32        # TILE bytes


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
    over_rows(_fdog.dog_across, len(rows), img, tx, ty, kernel, tiles.view(np.uint8), rows, out,
              sampling == "nearest")
    return out


# the pixels the integration along the flow steps advances together (see _fdog.integrate_along):
# a block's state and reads stay in the cache through its steps
BLOCK = 2048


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

    ``reads="bilinear"``: ``(idx, frac)`` of ``_fdog.trace_flow``, the curve's top-left pixels
    and bilinear fractions; ``"rounded"``: ``(idx, None)`` of ``_fdog.trace_flow_rounded``,
    the pixels nearest to the curve (the authors' GetFlowDoG of CLD's fdog.cpp). Euler steps
    of unit length, z_(k+1) = z_k + t(z_k), both ways from the pixel centre; -1 once the curve
    has left the image or reached a flat area.
    """
    steps = _flow_length(sigma_m)
    h, w = tx.shape
    tx = np.ascontiguousarray(tx, np.float32)
    ty = np.ascontiguousarray(ty, np.float32)
    idx = np.empty((h, 2 * steps, w), dtype=np.int32)
    if reads == "rounded":
        over_rows(_fdog.trace_flow_rounded, h, tx, ty, idx)
        return idx, None
    frac = np.empty((h, 2 * steps, w), dtype=np.uint16)
    over_rows(_fdog.trace_flow, h, tx, ty, idx, frac)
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
    made anew only for the pixels in the marked tiles, the rest kept (the same bits as making
    them all anew: each pixel's sum is its own); H is divided out over the whole image.
    """
    s = np.arange(_flow_length(sigma_m) + 1, dtype=np.float64)
    gauss = np.exp(-s * s / (2 * sigma_m * sigma_m)).astype(np.float32)
    if sums is None:
        sums = np.empty(f.shape, np.float32), np.empty(f.shape, np.float32)
        tiles = None
    acc, wsum = sums
    if flow_sampling == "nearest":
        # int64 as the kernel takes (arange is int32 on Windows with numpy 1.x)
        todo = np.arange(f.size, dtype=np.int64) if tiles is None else np.flatnonzero(
            _tile_pixels(tiles, f.shape)).astype(np.int64, copy=False)
        part, wpart = np.empty(todo.size, np.float32), np.empty(todo.size, np.float32)
        cur = np.empty(todo.size, np.int32)
        over_rows(_fdog.integrate_along, todo.size, f.ravel(), steps, gauss, todo, acc.ravel(),
                  wsum.ravel(), part, wpart, cur, BLOCK)
    else:
        if tiles is None:
            tiles = np.ones((-(-f.shape[0] // TILE), -(-f.shape[1] // TILE)), bool)
        rows = _tile_rows(tiles.shape[0])
        idx, frac = steps
        over_rows(_fdog.integrate_samples, len(rows), f, idx,
                  np.empty((0, 0, 0), np.uint16) if frac is None else frac, gauss,
                  tiles.view(np.uint8), rows, acc, wsum, frac is not None)
    # IEEE division, pixel by pixel: the same bits however the sums were shared out
    return np.divide(acc, wsum), sums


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
