"""sRGB to CIELAB (D65, 2 degree observer), as :func:`skimage.color.rgb2lab` computes it.

The same constants and formulas (the sRGB transfer curve, scikit-image's ``xyz_from_rgb``
matrix, its D65 white (0.95047, 1, 1.08883), the CIE f(t) with the 0.008856 knee), in one
float32 pass (``_lab.pyx``, compiled with the package) that writes the three planes the
bilateral filter works on, in bands of rows on threads. The two curves are
read from fine tables (linear interpolation; L*, a*, b* within 1e-3 of scikit-image's, which
tests/test_image.py checks), since a pow and a cube root per channel cost more than the rest.
scikit-image takes about 45 ms for a 1024x681 photo; this about 12.
"""
from __future__ import annotations

import numpy as np

from .rows import kernels, over_rows

_lab = kernels("_lab")

# skimage.color.colorconv.xyz_from_rgb, each row divided by the D65 white's component: every
# X/Xn, Y/Yn, Z/Zn of a colour in [0, 1]^3 then lies in [0, 1]
_M = (np.array([[0.412453, 0.357580, 0.180423],
                [0.212671, 0.715160, 0.072169],
                [0.019334, 0.119193, 0.950227]])
      / np.array([0.95047, 1.0, 1.08883])[:, None]).astype(np.float32)
_s = np.linspace(0.0, 1.0, 4097)
_LINEAR = np.where(_s > 0.04045, ((_s + 0.055) / 1.055) ** 2.4, _s / 12.92).astype(np.float32)
_t = np.linspace(0.0, 1.0, 16385)
_F = np.where(_t > 0.008856, np.cbrt(_t), 7.787 * _t + 16.0 / 116.0).astype(np.float32)
del _s, _t


def rgb_to_lab_planes(image, scale=1.0):
    """CIELAB planes (L*, a*, b*) of an sRGB image, times ``scale``.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3)
        sRGB in [0, 1] (values outside are clipped).
    scale : float
        Factor applied to all three (the pipeline's 2.55 puts L* on 0..255).

    Returns
    -------
    ndarray of float32, shape (3, H, W)
    """
    rgb = np.ascontiguousarray(image, dtype=np.float32)
    out = np.empty((3,) + rgb.shape[:2], np.float32)
    over_rows(_lab.rgb_to_lab, rgb.shape[0], rgb, _M, _LINEAR, _F, float(scale), out)
    return out
