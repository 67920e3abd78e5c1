"""Separable iterated bilateral filter (Tomasi & Manduchi 1998; Pham & van Vliet 2005).

The paper (section 4.1) filters with a separable kernel: one 1-D bilateral pass along the
rows, then one along the columns. The range term compares full CIELAB colours, so
``sigma_range`` is in Delta E units (CIE76), and the domain term is a Gaussian in pixels.

Both passes (``_bilateral.pyx``, compiled with the package, in bands of rows on threads) run
along contiguous rows of a planar (3, H, W) image, one output array per inner loop, so that the
compiler vectorises them, and the range Gaussian exp(-x) is evaluated as (1 - x/16)^16, which
differs from it by less than 0.02 everywhere and needs no call into libm. Taps outside the
image are left out (the weights renormalise).
"""
from __future__ import annotations

import math

import numpy as np
from .rows import kernels, over_rows

_bilateral = kernels("_bilateral")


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
    src = np.ascontiguousarray(planes, dtype=np.float32)   # the caller's planes, read only
    r = max(1, int(math.ceil(truncate * sigma_domain)))
    k = np.arange(-r, r + 1, dtype=np.float32)
    spatial = np.exp(-(k * k) / (2.0 * sigma_domain ** 2)).astype(np.float32)
    # x = d^2 / (2 sigma^2), pre-divided by 16 for the (1 - x/16)^16 form of exp(-x)
    inv = np.float32(1.0 / (16.0 * 2.0 * sigma_range ** 2))
    a = np.empty_like(src)
    b = np.empty_like(src)
    for _ in range(iterations):
        # rows into b, then columns into a, which the next round reads
        over_rows(_bilateral.bilateral_pass, a.shape[1], src, b, spatial, inv, False)
        over_rows(_bilateral.bilateral_pass, a.shape[1], b, a, spatial, inv, True)
        src = a
    return a if iterations > 0 else src.copy()


def bilateral_separable(image, sigma_domain, sigma_range, iterations=1, truncate=2.0):
    """:func:`bilateral_planar` of an (H, W, 3) image, returned as (H, W, 3) float32."""
    planes = np.moveaxis(np.asarray(image, dtype=np.float32), 2, 0)
    out = bilateral_planar(planes, sigma_domain, sigma_range, iterations, truncate)
    return np.ascontiguousarray(np.moveaxis(out, 0, 2))
