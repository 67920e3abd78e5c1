"""Supports: the long thin parts of a model's mask that only the whole photo's pass holds.

A salient-object model run on the whole photo often takes what the subject stands or sits on
with it: the branch a hawk perches on (BSDS 42049) reaches sideways to the frame. Zoomed on the
subject (the second pass of :func:`.find.model_mask`), the model no longer holds it. A
morphological opening sized to the mask (a disc of half the mask's largest inscribed radius)
keeps its body and removes its thin parts; a thin part (a piece of the residue) is dropped
when it is long (at least ``LONG`` times the disc's radius), the zoomed pass does not hold it
(under half of it at saliency >= 0.5), and the first pass's mask carries it on to the photo's
frame (a support runs out of the picture; legs and a tail end in it). Measured on the 40 val
masks, docs/subject.md (2026-12-24, evening).
"""
from __future__ import annotations

import numpy as np
from PIL import Image

from .mask import clean_mask

# scipy.ndimage is imported in the functions that use it: make's subject thread imports this
# module before its first model pass, which needs no scipy (api.import_later_stages)

#: The opening's disc: this share of the mask's largest inscribed radius (0.3-0.7 change the
#: same one photo of the 40 val masks, 42049, the plateau's middle taken)
CORE = 0.5
#: A thin part is long from this many radii of the disc (2-4: the same photo)
LONG = 3.0
#: ... and held by the zoomed pass where that pass is >= 0.5 over at least this share of it
#: (not tuned: on the 40 val masks 42049's two branch pieces hold 0, the 6 other long parts
#: reaching the frame, all parts of the true subject, 0.75-1)
HELD = 0.5
#: Long side of the copy the opening is computed on, pixels (the masks' parts, not their
#: edges, are what it judges)
SIZE = 256

_EIGHT = np.ones((3, 3), bool)


def _small(mask, shape):
    im = Image.fromarray(mask.astype(np.uint8) * 255)
    return np.asarray(im.resize(shape[::-1], Image.BILINEAR)) >= 128


def _opened(mask, radius):
    """The opening of ``mask`` by a disc of ``radius`` (outside the image is background),
    from two distance transforms: erosion keeps what lies over ``radius`` from the
    background, dilation what lies within ``radius`` of that."""
    from scipy import ndimage as ndi
    inner = ndi.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1] > radius
    if not inner.any():
        return inner
    return ndi.distance_transform_edt(~inner) <= radius


def mask_body(mask: np.ndarray, core: float = CORE, size: int = SIZE):
    """A mask's body: its copy of long side ``size`` (at most its own), and that copy's
    opening by a disc of ``core`` times its largest inscribed radius.

    Returns
    -------
    small, body : ndarray of bool
        The small copy and its opening.
    radius : float
        The disc's radius, small pixels.
    scale : float
        The small copy's size over the mask's.
    """
    from scipy import ndimage as ndi
    h, w = mask.shape
    scale = min(1.0, size / max(h, w))
    small = _small(mask, (max(1, round(h * scale)), max(1, round(w * scale))))
    if not small.any():
        return small, small, 0.0, scale
    radius = core * ndi.distance_transform_edt(np.pad(small, 1)).max()
    return small, _opened(small, radius), radius, scale


def drop_supports(mask: np.ndarray, first: np.ndarray, zoomed: np.ndarray,
                  core: float = CORE, long: float = LONG, held: float = HELD,
                  size: int = SIZE) -> np.ndarray:
    """``mask`` without its supports: long thin parts the zoomed pass does not hold and the
    first pass carries to the frame.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The stage's mask (both passes averaged, thresholded, cleaned).
    first : ndarray of bool, shape (H, W)
        The first pass's mask (the whole photo's saliency, thresholded, cleaned).
    zoomed : ndarray of float, shape (H, W)
        The zoomed pass's saliency (0 outside its square).
    core : float
        The opening's disc radius, as a share of the mask's largest inscribed radius.
    long : float
        The least length (the longer side of its bounding box) of a dropped part, in radii.
    held : float
        A part of which at least this share has zoomed saliency >= 0.5 is held: it stays.
    size : int
        Long side of the copy the parts are found on.

    Returns
    -------
    ndarray of bool, shape (H, W)
        ``mask`` itself when nothing is dropped, else a new mask, cleaned
        (:func:`.clean_mask`).
    """
    from scipy import ndimage as ndi
    h, w = mask.shape
    small, body, radius, _ = mask_body(mask, core, size)
    if not small.any():
        return mask
    shape = small.shape
    parts, n = ndi.label(small & ~body, _EIGHT)
    if n == 0:
        return mask
    # the first pass's thin parts that reach the frame
    runs, _ = ndi.label((_small(first, shape) | small) & ~body, _EIGHT)
    edge = np.unique(np.concatenate([runs[0], runs[-1], runs[:, 0], runs[:, -1]]))
    reach = np.isin(runs, edge[edge > 0])
    sure = _small(zoomed >= 0.5, shape)
    drop = np.zeros(n + 1, bool)
    for k, where in enumerate(ndi.find_objects(parts), start=1):
        piece = parts[where] == k
        length = max(piece.shape)
        drop[k] = (length >= long * radius and reach[where][piece].any()
                   and sure[where][piece].mean() < held)
    if not drop.any():
        return mask
    # grown by a small pixel into the background first: where a support's edge covers less
    # than half of a small pixel, its full-size rows would be left as a hair along it
    grown = ndi.binary_dilation(drop[parts], _EIGHT, mask=~body)
    gone = np.asarray(Image.fromarray(grown.astype(np.uint8) * 255)
                      .resize((w, h), Image.NEAREST)) > 0
    return clean_mask(mask & ~gone)
