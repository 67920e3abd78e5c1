"""SLIC superpixels and the region statistics the saliency measures work on.

The subject stage works on a small copy of the photo (about 320 pixels on the long side):
saliency is a property of regions, not of pixels, and a few hundred superpixels carry it
(Zhu et al. 2014 use about 200 on 300-400 pixel images).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Regions:
    """Superpixels of a small image and their statistics.

    Attributes
    ----------
    labels : ndarray of int32, shape (H, W)
        The superpixel of each pixel, 0..n-1.
    lab : ndarray of float64, shape (n, 3)
        Mean CIELAB colour of each superpixel.
    xy : ndarray of float64, shape (n, 2)
        Centroid (x, y) of each superpixel divided by the image's long side, so in [0, 1].
    size : ndarray of float64, shape (n,)
        Pixels in each superpixel.
    pairs : ndarray of int64, shape (m, 2)
        Adjacent superpixels (4-connectivity), each pair once with i < j.
    border : ndarray of float64, shape (n,)
        Pixels of each superpixel on the image's outermost row or column.
    """

    labels: np.ndarray
    lab: np.ndarray
    xy: np.ndarray
    size: np.ndarray
    pairs: np.ndarray
    border: np.ndarray

    @property
    def n(self) -> int:
        return len(self.size)


def superpixels(lab: np.ndarray, n_segments: int = 300, compactness: float = 20.0,
                iterations: int = 4) -> Regions:
    """SLIC superpixels of a CIELAB image and their statistics.

    Parameters
    ----------
    lab : ndarray, shape (H, W, 3)
        CIELAB image (L* in 0..100).
    n_segments : int
        About how many superpixels.
    compactness : float
        SLIC's balance of colour against space, in CIELAB units (Achanta et al. suggest 10;
        20, more regular, scores better on subjects).
    iterations : int
        SLIC's k-means iterations; 4 are within a pixel of the default 10 on photos and
        cost a third.

    Returns
    -------
    Regions
    """
    # imported here: only the classical subject stage (no model) runs it, and skimage's
    # segmentation brings scipy.cluster (some 20 ms of every make's start-up)
    from skimage.segmentation import slic

    # slic rescales the image to [0, 1] first; this keeps compactness in CIELAB units
    span = max(float(lab.max() - lab.min()), 1e-6)
    labels = slic(lab, n_segments=n_segments, compactness=compactness / span, convert2lab=False,
                  start_label=0, channel_axis=-1, max_num_iter=iterations,
                  enforce_connectivity=True).astype(np.int32)
    return regions_of(labels, lab)


def regions_of(labels: np.ndarray, lab: np.ndarray) -> Regions:
    """The :class:`Regions` of a given labelling (labels 0..n-1, every one used)."""
    h, w = labels.shape
    n = int(labels.max()) + 1
    flat = labels.ravel()
    size = np.bincount(flat, minlength=n).astype(float)
    mean = np.stack([np.bincount(flat, lab[..., c].ravel(), n) for c in range(3)], 1)
    mean /= size[:, None]
    yy, xx = np.mgrid[:h, :w]
    xy = np.stack([np.bincount(flat, xx.ravel(), n), np.bincount(flat, yy.ravel(), n)], 1)
    xy /= size[:, None] * max(h, w)
    frame = np.concatenate([labels[0], labels[-1], labels[1:-1, 0], labels[1:-1, -1]])
    border = np.bincount(frame, minlength=n).astype(float)
    a = np.concatenate([labels[:, :-1].ravel(), labels[:-1, :].ravel()])
    b = np.concatenate([labels[:, 1:].ravel(), labels[1:, :].ravel()])
    cut = a != b
    lo, hi = np.minimum(a[cut], b[cut]), np.maximum(a[cut], b[cut])
    pairs = np.unique(lo.astype(np.int64) * n + hi)
    pairs = np.stack([pairs // n, pairs % n], 1)
    return Regions(labels, mean, xy, size, pairs, border)
