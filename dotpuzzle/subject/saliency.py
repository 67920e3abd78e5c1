"""Classical salient-object detection: where in the photo is the thing it is a photo of.

Four background priors, written from their papers:

- **Boundary connectivity** (W. Zhu, S. Liang, Y. Wei, J. Sun, "Saliency optimization from
  robust background detection", CVPR 2014): a region is background when it touches the image
  frame over much of its (geodesic) extent. Its contrast against the background regions gives
  a foreground cue, and a least-squares optimisation over the superpixel graph gives the map.
- **Minimum barrier distance** (J. Zhang, S. Sclaroff, Z. Lin, X. Shen, B. Price, R. Mech,
  "Minimum barrier salient object detection at 80 FPS", ICCV 2015): a pixel is salient when
  every path from it to the frame crosses a strong barrier of colour (the path's max minus its
  min), computed by raster scanning; and its MB+ backgroundness cue, the colour distance
  (Mahalanobis) to each side's strip of the frame.
- **Manifold ranking** (C. Yang, L. Zhang, H. Lu, X. Ruan, M.-H. Yang, "Saliency detection
  via graph-based manifold ranking", CVPR 2013): how strongly each superpixel is ranked
  against each side of the frame by diffusion over the superpixel graph, then against the
  foreground that ranking found.

All work on a small image (about 320 pixels long side); maps are in [0, 1].
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import splu, spsolve

from ._saliency import mbd_scans
from .superpixels import Regions

#: Zhu et al.'s constants (Section 5, Implementation): sigma_clr = 10 (Lab units),
#: sigma_bndcon = 1, sigma_spa = 0.25 (of the image's size), mu = 0.1
SIGMA_CLR = 10.0
SIGMA_BNDCON = 1.0
SIGMA_SPA = 0.25
MU = 0.1


def _colour_distance(regions: Regions) -> np.ndarray:
    """d_app: Euclidean distance of the superpixels' mean CIELAB colours, (n, n)."""
    d = regions.lab[:, None, :] - regions.lab[None, :, :]
    return np.sqrt((d * d).sum(-1))


def geodesic_distances(regions: Regions, d_app: np.ndarray, clip: float = 3.0,
                       link_border: bool = True, limit: float = np.inf) -> np.ndarray:
    """Geodesic distance between every two superpixels, eq. (2) of Zhu et al.

    The shortest path over adjacent superpixels, each step costing the colour distance
    ``d_app`` of its two ends. Steps cheaper than ``clip`` cost (almost) nothing, so that a
    slowly shading background stays one region; with ``link_border`` every two superpixels on
    the frame are adjacent, so that background split by the subject is still connected.
    Paths longer than ``limit`` are not followed (their distance is inf).

    Returns
    -------
    ndarray, shape (n, n)
    """
    n = regions.n
    i, j = regions.pairs[:, 0], regions.pairs[:, 1]
    if link_border:
        on = np.flatnonzero(regions.border > 0)
        bi, bj = np.triu_indices(len(on), 1)
        i, j = np.concatenate([i, on[bi]]), np.concatenate([j, on[bj]])
    w = d_app[i, j]
    keep = w < limit                              # a step beyond the limit ends every path
    i, j, w = i[keep], j[keep], w[keep]
    w = np.where(w < clip, 1e-6, w)               # an explicit zero would mean "no edge"
    graph = coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
    return dijkstra(graph, directed=False, limit=limit)


def boundary_connectivity(regions: Regions, d_geo: np.ndarray,
                          sigma_clr: float = SIGMA_CLR) -> np.ndarray:
    """Boundary connectivity of every superpixel, eqs. (3)-(5) of Zhu et al.

    ``S(p, q) = exp(-d_geo(p, q)^2 / (2 sigma_clr^2))`` is how much of q's area belongs to
    p's region; ``Area(p) = sum_q S(p, q)`` (eq. 3), ``Len_bnd(p) = sum_q S(p, q) [q on the
    frame]`` (eq. 4), and ``BndCon(p) = Len_bnd(p) / sqrt(Area(p))`` (eq. 5), the soft form
    of eq. (1): the region's length on the frame over the square root of its area.
    """
    s = np.exp(-d_geo ** 2 / (2 * sigma_clr ** 2))
    area = s.sum(1)
    length = s @ (regions.border > 0).astype(float)
    return length / np.sqrt(area)


def background_weighted_contrast(regions: Regions, d_app: np.ndarray, bndcon: np.ndarray,
                                 sigma_bndcon: float = SIGMA_BNDCON,
                                 sigma_spa: float = SIGMA_SPA):
    """Background probability and background-weighted contrast, eqs. (6)-(8) of Zhu et al.

    ``w_bg(p) = 1 - exp(-BndCon(p)^2 / (2 sigma_bndcon^2))`` (eq. 8) and
    ``wCtr(p) = sum_q d_app(p, q) w_spa(p, q) w_bg(q)`` (eq. 7), the spatially weighted
    contrast of eq. (6) in which only background regions count, with
    ``w_spa = exp(-d_spa^2 / (2 sigma_spa^2))``.

    Returns
    -------
    w_bg, wctr : ndarray, shape (n,)
        ``wctr`` is scaled to [0, 1].
    """
    w_bg = 1.0 - np.exp(-bndcon ** 2 / (2 * sigma_bndcon ** 2))
    d = regions.xy[:, None, :] - regions.xy[None, :, :]
    w_spa = np.exp(-(d * d).sum(-1) / (2 * sigma_spa ** 2))
    wctr = (d_app * w_spa) @ w_bg
    return w_bg, unit(wctr)


def optimise(regions: Regions, d_app: np.ndarray, w_bg: np.ndarray, w_fg: np.ndarray,
             sigma_clr: float = SIGMA_CLR, mu: float = MU) -> np.ndarray:
    """Saliency that minimises Zhu et al.'s cost, eq. (9), with the smoothness weights of (10).

    ``sum_i w_bg_i s_i^2 + sum_i w_fg_i (s_i - 1)^2 + sum_ij w_ij (s_i - s_j)^2`` over adjacent
    superpixels i, j, ``w_ij = exp(-d_app(i, j)^2 / (2 sigma_clr^2)) + mu``. The cost is
    quadratic; its minimum solves ``(W_bg + W_fg + L) s = w_fg``, L the graph Laplacian.
    """
    n = regions.n
    i, j = regions.pairs[:, 0], regions.pairs[:, 1]
    w = np.exp(-d_app[i, j] ** 2 / (2 * sigma_clr ** 2)) + mu
    adjacency = coo_matrix((np.concatenate([w, w]), (np.concatenate([i, j]),
                            np.concatenate([j, i]))), shape=(n, n)).tocsr()
    degree = np.asarray(adjacency.sum(1)).ravel()
    a = diags(degree + w_bg + w_fg) - adjacency
    return np.clip(spsolve(a.tocsc(), w_fg), 0.0, 1.0)


def rbd_saliency(regions: Regions, clip: float = 3.0, link_border: bool = True,
                 w_fg: np.ndarray | None = None):
    """Zhu et al.'s optimised saliency of every superpixel, with its intermediate terms.

    Parameters
    ----------
    regions : Regions
    clip, link_border
        See :func:`geodesic_distances`.
    w_fg : ndarray, shape (n,), optional
        A foreground weight to use in place of wCtr (eq. 9's w_fg), e.g. combined with the
        minimum barrier map.

    Returns
    -------
    saliency, w_bg, wctr : ndarray, shape (n,)
    """
    d_app = _colour_distance(regions)
    # beyond 4 sigma_clr a region's share in eqs. (3)-(4) is below 3e-4: not worth a path
    d_geo = geodesic_distances(regions, d_app, clip, link_border, 4 * SIGMA_CLR)
    bndcon = boundary_connectivity(regions, d_geo)
    w_bg, wctr = background_weighted_contrast(regions, d_app, bndcon)
    s = optimise(regions, d_app, w_bg, wctr if w_fg is None else w_fg)
    return s, w_bg, wctr


def mbd_saliency(lab: np.ndarray, passes: int = 3) -> np.ndarray:
    """Minimum barrier distance to the image frame, summed over L*, a*, b*, in [0, 1].

    Zhang et al.'s MB map (Section 3): eq. (2)'s distance with the frame's pixels as seeds,
    by FastMBD's raster scans (``_saliency.pyx``, compiled with the package), one map per CIELAB channel, added.

    Parameters
    ----------
    lab : ndarray, shape (H, W, 3)
    passes : int
        Raster scans (the paper finds 3 enough).
    """
    total = np.zeros(lab.shape[:2])
    for c in range(3):
        total += mbd_scans(np.ascontiguousarray(lab[..., c], dtype=np.float64), passes)
    return unit(total)


def border_contrast(lab: np.ndarray, width: float = 0.1) -> np.ndarray:
    """MB+'s backgroundness cue (Zhang et al. 2015, Section 3.2), per pixel, in [0, 1].

    For each of the four strips along the frame (``width`` of the image's height or width),
    the Mahalanobis distance of every pixel's colour to the strip's colours (their mean and
    covariance), scaled to [0, 1]; the four are summed less the largest, so that a subject
    touching one side (a bust on the bottom edge) is not taken for that side's background.
    """
    h, w = lab.shape[:2]
    r, c = max(1, round(width * h)), max(1, round(width * w))
    x = lab.reshape(-1, 3)
    maps = []
    for strip in (lab[:r], lab[-r:], lab[:, :c], lab[:, -c:]):
        s = strip.reshape(-1, 3)
        d = s - s.mean(0)
        cov = d.T @ d / max(len(s) - 1, 1)
        inverse = np.linalg.inv(cov + np.eye(3))               # + 1: a flat strip stays finite
        d = x - s.mean(0)
        maps.append(unit(np.sqrt(np.einsum("ni,ij,nj->n", d, inverse, d))))
    maps = np.array(maps)
    return unit(maps.sum(0) - maps.max(0)).reshape(h, w)


def ranking_graph(regions: Regions, sigma: float = SIGMA_CLR):
    """Yang et al.'s graph (Section 3.1): each superpixel linked to its neighbours and their
    neighbours, every two frame superpixels linked, ``w_ij = exp(-d_app(i, j) / sigma)``.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (n, n)
    """
    n = regions.n
    i, j = regions.pairs[:, 0], regions.pairs[:, 1]
    a = coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    a = a + a @ a                                              # the two-ring
    on = np.flatnonzero(regions.border > 0)
    bi, bj = np.meshgrid(on, on)
    a = (a + coo_matrix((np.ones(bi.size), (bi.ravel(), bj.ravel())), shape=(n, n))).tocoo()
    keep = a.row != a.col
    r, c = a.row[keep], a.col[keep]
    d = np.sqrt(((regions.lab[r] - regions.lab[c]) ** 2).sum(1))
    return coo_matrix((np.exp(-d / sigma), (r, c)), shape=(n, n)).tocsr()


def manifold_ranking(regions: Regions, alpha: float = 0.99) -> np.ndarray:
    """Yang et al.'s two-stage saliency of every superpixel, in [0, 1].

    The ranking of queries ``y`` is ``f = (D - alpha W)^-1 y`` (eq. 3). Stage one ranks
    against each side of the frame in turn (the superpixels on it are the queries) and
    multiplies the four complements ``1 - f`` (eq. 5), so that a subject touching one side is
    still salient by the other three; stage two ranks against the superpixels of stage one
    above its mean (eq. 6).
    """
    w = ranking_graph(regions)
    # + 1e-9: a superpixel with no neighbour (a tiny image) keeps the system regular
    lu = splu((diags(np.asarray(w.sum(1)).ravel() + 1e-9) - alpha * w).tocsc())
    labels = regions.labels
    queries = np.zeros((regions.n, 4))
    for k, side in enumerate((labels[0], labels[-1], labels[:, 0], labels[:, -1])):
        queries[np.unique(side), k] = 1.0
    ranks = lu.solve(queries)
    stage_one = unit(np.prod([1.0 - unit(ranks[:, k]) for k in range(4)], 0))
    return unit(lu.solve((stage_one >= stage_one.mean()).astype(float)))


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` scaled linearly to [0, 1] (all zeros when constant)."""
    lo, hi = float(v.min()), float(v.max())
    return (v - lo) / (hi - lo) if hi > lo else np.zeros_like(v, dtype=float)
