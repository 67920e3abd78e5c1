"""Thinning of a binary map to one-pixel-wide curves (Guo & Hall 1989), as scikit-image does it.

This is :func:`skimage.morphology.thin` with its two sub-iterations and the same deletion
tables, built from Guo & Hall's conditions G1, G2, G3 and G3' exactly as scikit-image builds
them, and gives the same pixels (tests/test_edges.py compares the two). It differs in how it
runs: scikit-image correlates the whole image with the neighbourhood mask twice per
iteration, in Python; here only the pixels still set are visited, in a compiled kernel (``_thin.pyx``, Cython,
built with the package: numba took 0.6-0.8 s to compile it on every first run), so that
thinning the edge map of a 1 MP photo takes milliseconds, and ``skimage.morphology`` (about
0.1 s to import) stays out of ``dotpuzzle make``.
"""
from __future__ import annotations

import numpy as np
from ._thin import thin_pixels


def _luts():
    """Deletion tables of the two sub-iterations, indexed by the 8-neighbour code.

    Bit k of the code is the neighbour k steps anticlockwise from the east one
    (E, NE, N, NW, W, SW, S, SE), scikit-image's mask [[8, 4, 2], [16, 0, 1], [32, 64, 128]].
    """
    codes = np.arange(256)
    b = [(codes >> i) & 1 for i in range(8)]
    b = [x.astype(bool) for x in b] + [b[0].astype(bool)]  # b[8] wraps to b[0]
    # G1: exactly one 4-connected run of set neighbours (the Hilditch crossing number is 1)
    g1 = sum((~b[i] & (b[i + 1] | b[(i + 2) % 8])).astype(int) for i in (0, 2, 4, 6)) == 1
    # G2: 2 <= min(N1, N2) <= 3, so that end points are kept and the curve is not shortened
    n1 = sum((b[k] | b[k - 1]).astype(int) for k in (1, 3, 5, 7))
    n2 = sum((b[k] | b[(k + 1) % 8]).astype(int) for k in (1, 3, 5, 7))
    m = np.minimum(n1, n2)
    g12 = g1 & ((m == 2) | (m == 3))
    # G3 / G3': the pixel is not on the south-east (north-west) boundary being kept this pass
    g3 = ~((b[1] | b[2] | ~b[7]) & b[0])
    g3p = ~((b[5] | b[6] | ~b[3]) & b[4])
    return (g12 & g3).astype(np.uint8), (g12 & g3p).astype(np.uint8)


LUT_1, LUT_2 = _luts()


def thin(image):
    """Thin a binary image to one-pixel-wide curves.

    Parameters
    ----------
    image : ndarray of bool, shape (H, W)

    Returns
    -------
    ndarray of bool, shape (H, W)
        The same pixels as ``skimage.morphology.thin(image)``.
    """
    img = np.ascontiguousarray(image, dtype=bool).astype(np.uint8)
    ys, xs = np.nonzero(img)
    thin_pixels(img, ys.astype(np.int64), xs.astype(np.int64), LUT_1, LUT_2)
    return img.astype(bool)
