"""Separable iterated bilateral filter (Tomasi & Manduchi 1998; Pham & van Vliet 2005).

The paper (section 4.1) filters with a separable kernel: one 1-D bilateral pass along the
rows, then one along the columns. The range term compares full CIELAB colours, so
``sigma_range`` is in Delta E units (CIE76), and the domain term is a Gaussian in pixels.

Both passes run along contiguous rows of a planar (3, H, W) image, one output array per inner
loop, so that numba vectorises them, and the range Gaussian exp(-x) is evaluated as (1 - x/16)^16, which differs
from it by less than 0.02 everywhere and needs no call into libm. Taps outside the image are
left out (the weights renormalise).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rows import over_rows


# no fastmath: with it, the code numba compiles afresh and the code it loads from its cache
# round differently (found by comparing a first run after install with later ones), and
# without it the passes are as fast
@njit(cache=True, nogil=True)
def _pass(src, dst, spatial, inv_two_sr2, vertical, y0, y1):
    _, h, w = src.shape
    r = spatial.shape[0] // 2
    for y in range(y0, y1):
        a0 = np.zeros(w, np.float32)
        a1 = np.zeros(w, np.float32)
        a2 = np.zeros(w, np.float32)
        ws = np.zeros(w, np.float32)
        wb = np.empty(w, np.float32)
        c0 = src[0, y]
        c1 = src[1, y]
        c2 = src[2, y]
        for k in range(-r, r + 1):
            sk = spatial[k + r]
            if vertical:
                yy = y + k
                if yy < 0 or yy >= h:
                    continue
                shift = 0
                x0, x1 = 0, w
            else:
                yy = y
                shift = k
                x0, x1 = max(0, -k), min(w, w - k)
            # one output array per loop: numba then proves no aliasing and vectorises
            n = x1 - x0
            n0 = src[0, yy, x0 + shift:x1 + shift]
            n1 = src[1, yy, x0 + shift:x1 + shift]
            n2 = src[2, yy, x0 + shift:x1 + shift]
            d0v = c0[x0:x1]; d1v = c1[x0:x1]; d2v = c2[x0:x1]
            for i in range(n):
                d0 = n0[i] - d0v[i]
                d1 = n1[i] - d1v[i]
                d2 = n2[i] - d2v[i]
                u = np.float32(1.0) - (d0 * d0 + d1 * d1 + d2 * d2) * inv_two_sr2
                u = max(u, np.float32(0.0))
                u = u * u
                u = u * u
                u = u * u
                u = u * u
                wb[i] = sk * u
            for i in range(n):
                a0[x0 + i] += wb[i] * n0[i]
            for i in range(n):
                a1[x0 + i] += wb[i] * n1[i]
            for i in range(n):
                a2[x0 + i] += wb[i] * n2[i]
            for i in range(n):
                ws[x0 + i] += wb[i]
        for x in range(w):
            dst[0, y, x] = a0[x] / ws[x]
            dst[1, y, x] = a1[x] / ws[x]
            dst[2, y, x] = a2[x] / ws[x]


def bilateral_planar(planes, sigma_domain, sigma_range, iterations=1, truncate=2.0):
    """Iterated separable bilateral filter of a planar 3-channel image.

    Parameters
    ----------
    planes : ndarray, shape (3, H, W)
        Colours in the units of ``sigma_range`` (CIELAB for the pipeline), one plane each.
    sigma_domain : float
        Spatial Gaussian sigma in pixels, sigma_f(i) of section 4.1.
    sigma_range : float
        Range Gaussian sigma in colour units, sigma_g(i) of section 4.1.
    iterations : int
        Number of (row pass, column pass) rounds; the paper uses 5.
    truncate : float
        Kernel radius in domain sigmas.

    Returns
    -------
    ndarray of float32, shape (3, H, W)
    """
    a = np.array(planes, dtype=np.float32, order="C")  # a copy: the passes ping-pong in place
    r = max(1, int(math.ceil(truncate * sigma_domain)))
    k = np.arange(-r, r + 1, dtype=np.float32)
    spatial = np.exp(-(k * k) / (2.0 * sigma_domain ** 2)).astype(np.float32)
    # x = d^2 / (2 sigma^2), pre-divided by 16 for the (1 - x/16)^16 form of exp(-x)
    inv = np.float32(1.0 / (16.0 * 2.0 * sigma_range ** 2))
    b = np.empty_like(a)
    for _ in range(iterations):
        over_rows(_pass, a.shape[1], a, b, spatial, inv, False)
        over_rows(_pass, a.shape[1], b, a, spatial, inv, True)
    return a


def bilateral_separable(image, sigma_domain, sigma_range, iterations=1, truncate=2.0):
    """:func:`bilateral_planar` of an (H, W, 3) image, returned as (H, W, 3) float32."""
    planes = np.moveaxis(np.asarray(image, dtype=np.float32), 2, 0)
    out = bilateral_planar(planes, sigma_domain, sigma_range, iterations, truncate)
    return np.ascontiguousarray(np.moveaxis(out, 0, 2))
