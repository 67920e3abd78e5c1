"""The guided filter: a saliency map made to follow the photo's own edges.

K. He, J. Sun, X. Tang, "Guided image filtering", ECCV 2010 (and TPAMI 2013). In each window
w_k of radius r the output is a linear function of the guide I, q_i = a_k^T I_i + b_k
(eq. 1), fitted to the input p by ridge regression with weight eps: for a colour guide
a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k pbar_k) and b_k = pbar_k - a_k^T mu_k (the
colour case of eqs. 5-6, Sec. 3.5), then q_i = mean_i(a)^T I_i + mean_i(b) (eq. 8). All
means are box filters (:func:`scipy.ndimage.uniform_filter`), so the cost does not depend
on r. Where the guide has an edge the output has one too; where the guide is flat the
output is the input smoothed: a coarse mask's outline moves onto the photo's edge nearby.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter


def _box(x: np.ndarray, r: int) -> np.ndarray:
    return uniform_filter(x, size=2 * r + 1, mode="reflect")


def guided_filter(guide: np.ndarray, p: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """The guided filter of ``p`` with the colour ``guide`` (He et al. 2010).

    Parameters
    ----------
    guide : ndarray of float, shape (H, W, 3)
        The guide image I (e.g. sRGB in [0, 1]).
    p : ndarray of float, shape (H, W)
        The input (e.g. a saliency in [0, 1]).
    radius : int
        The window's radius r, pixels.
    eps : float
        The regularisation eps, in the guide's units squared: edges of the guide whose
        variance in a window is well above eps are kept, weaker ones smoothed over.

    Returns
    -------
    ndarray of float32, shape (H, W)
    """
    I = np.asarray(guide, np.float32)
    p = np.asarray(p, np.float32)
    mu = np.stack([_box(I[..., c], radius) for c in range(3)], -1)
    pbar = _box(p, radius)
    cov_ip = np.stack([_box(I[..., c] * p, radius) for c in range(3)], -1) - mu * pbar[..., None]
    sigma = np.empty(I.shape[:2] + (3, 3), np.float32)
    for a in range(3):
        for b in range(a, 3):
            v = _box(I[..., a] * I[..., b], radius) - mu[..., a] * mu[..., b]
            sigma[..., a, b] = sigma[..., b, a] = v
    sigma += eps * np.eye(3, dtype=np.float32)
    a = np.linalg.solve(sigma, cov_ip[..., None])[..., 0]
    b = pbar - (a * mu).sum(-1)
    abar = np.stack([_box(a[..., c], radius) for c in range(3)], -1)
    return ((abar * I).sum(-1) + _box(b, radius)).astype(np.float32)
