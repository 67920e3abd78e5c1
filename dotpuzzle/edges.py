"""Stage 2, edges: a photo into classified one-pixel-wide contour segments (paper 4.1-4.2).

F_1..F_n are the photo under the iterated bilateral filter with sigma_f(i) = r_o + (n-i) r_dec
and sigma_g(i) = s_o + (n-i) s_dec; M_1..M_n their iterated FDoG edge maps; S is M_n thinned
and traced into chains, each then classified into L_1..L_n.

Colour space: the filter works in CIELAB scaled by 2.55, so that L* spans 0..255 like the 8-bit
images the paper filtered; sigma_g is a CIE76 Delta E in those units (sigma_g = 10 is a Delta E
of about 3.9). FDoG works on the filtered L* (0..100).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from skimage.color import rgb2lab
from skimage.morphology import thin

from .bilateral import bilateral_separable
from .classify import classify
from .fdog import edge_tangent_flow, fdog_edges
from .params import Params
from .timing import Timings
from .chains import chain_length, prune_and_join, trace_chains

LAB_SCALE = 2.55


@dataclass(frozen=True)
class Edges:
    """The classified contours of a photo, in working pixels.

    Attributes
    ----------
    segments : tuple of ndarray, shape (k, 2)
        Ordered (x, y) pixel chains of S; a closed one repeats its first point.
    levels : ndarray of int
        Detail level 1..n of each segment (1 = the most significant).
    closed : ndarray of bool
    maps : ndarray of bool, shape (n, H, W)
        M_1..M_n.
    shape : (H, W)
    """

    segments: tuple
    levels: np.ndarray
    closed: np.ndarray
    maps: np.ndarray
    shape: tuple
    filtered: tuple = field(default=(), repr=False)  # F_i as RGB, when asked for

    @property
    def n_levels(self) -> int:
        return self.maps.shape[0]

    @property
    def lengths(self) -> np.ndarray:
        return np.array([chain_length(s) for s in self.segments])


def level_sigmas(params: Params, i: int):
    """(sigma_f(i), sigma_g(i)) of section 4.1 for level i in 1..n."""
    n = params.levels
    return params.r_o + (n - i) * params.r_dec, params.s_o + (n - i) * params.s_dec


def edge_map(lab, params: Params, i: int):
    """F_i and M_i for level i from a CIELAB image (L* 0..100)."""
    sf, sg = level_sigmas(params, i)
    f = bilateral_separable(lab * LAB_SCALE, sf, sg, params.bilateral_iterations,
                            params.bilateral_truncate) / LAB_SCALE
    return f


def detect_edges(image, params: Params = Params(), timings: Timings | None = None,
                 keep_filtered: bool = False) -> Edges:
    """Classified contour segments of an RGB image.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3)
        sRGB in [0, 1] (a :attr:`Photo.image`).
    params : Params
    timings : Timings, optional
        Stage times are added to it: bilateral, fdog, thinning, classification.
    keep_filtered : bool
        Keep F_1..F_n (as RGB) in the result, for debug pictures.

    Returns
    -------
    Edges
    """
    t = timings if timings is not None else Timings()
    with t("bilateral"):
        lab = rgb2lab(np.asarray(image, dtype=np.float32)).astype(np.float32)
    n = params.levels
    maps = np.zeros((n,) + lab.shape[:2], dtype=bool)
    filtered = []
    for i in range(1, n + 1):
        with t("bilateral"):
            f = edge_map(lab, params, i)
        with t("fdog"):
            tx, ty = edge_tangent_flow(f[..., 0], params.etf_radius, params.etf_iterations,
                                       params.etf_eta)
            maps[i - 1], _ = fdog_edges(f[..., 0], tx, ty, params.sigma_c, params.sigma_m,
                                        params.rho, params.tau, params.fdog_iterations,
                                        params.dog_truncate, params.tau_mode)
        if keep_filtered:
            from skimage.color import lab2rgb
            filtered.append(np.clip(lab2rgb(f), 0, 1).astype(np.float32))
    with t("thinning"):
        skel = thin(maps[-1])
        chains, closed = trace_chains(skel)
        chains, closed = prune_and_join(chains, closed, params.min_segment_length)
    with t("classification"):
        levels = classify(chains, maps, params.classify_share, params.classify_tolerance)
    return Edges(segments=tuple(chains), levels=levels, closed=closed, maps=maps,
                 shape=lab.shape[:2], filtered=tuple(filtered))
