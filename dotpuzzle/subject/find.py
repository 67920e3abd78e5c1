"""The subject of a photo as a mask: found automatically, inside a rectangle, given, or all.

:func:`find_subject` is the stage's entry point. In ``auto`` mode with ``method="model"`` (the
default) a salient-object model (:mod:`.model`) gives the saliency of the whole photo, then,
unless it is sure already of a subject smaller than the photo, of the square round the first
mask's box, zoomed; their mean thresholded at 0.5 and cleaned, less its supports
(:mod:`.supports`), is the mask, and the model's own confidence the verdict
(:func:`.mask.judge_saliency`). In ``rect`` mode the model
runs on the rectangle (cropped with a margin) and on the square round it, averaged. Without onnxruntime, or with
``method="saliency"``, the classical stage runs, on a small copy of the photo (320 pixels long
side by default; the mask is scaled back up):

1. SLIC superpixels (:mod:`.superpixels`);
2. saliency: Zhu et al.'s boundary-connectivity optimisation, Zhang et al.'s minimum
   barrier distance and MB+ backgroundness, Yang et al.'s manifold ranking, averaged
   (:mod:`.saliency`);
3. GrabCut-style graph cut with colour models seeded by the saliency, which also stays in the
   data term as a prior (:mod:`.graphcut`): on superpixels, then on the pixels of a box round
   the first cut;
4. holes filled, islands dropped, and the judgement of a clear subject (:mod:`.mask`); when
   there is none, the whole photo with ``fallback=True`` and the reason.
"""
from __future__ import annotations

import contextlib
import sys
import threading
from dataclasses import dataclass

import numpy as np
from PIL import Image

from ..errors import UsageError
from ..image.lab import rgb_to_lab_planes
from . import model as learned
from .mask import Verdict, clean_mask, judge, judge_saliency, resize_mask, unsure_share
from .supports import drop_supports
from .zoo import SubjectModel, shipped_model

# The classical stage's modules (the graph cut, the saliency measures: scipy.sparse's
# solvers, skimage's SLIC) are imported where they are used: the model's first pass, on
# make's subject thread, then needs only this module, .model and onnxruntime, and begins
# while the main thread imports the edge stage (mask and supports import scipy.ndimage in
# their functions, not here).

MODES = ("auto", "rect", "mask", "all")
#: How ``auto`` and ``rect`` find the mask: the model, or the classical saliency + graph cut
METHODS = ("model", "saliency")
#: The model's mask: its saliency at least this
THRESHOLD = 0.5
#: The zoomed second pass of ``auto``: the first mask's box grown by this share of its width
#: and height on each side, then to a square round its centre (so that the model's square
#: input does not squash the subject; on the 40 val masks with the official u2netp: mean IoU
#: 0.802 -> 0.835, boundary F 0.772 -> 0.809, docs/subject.md)
ZOOM_MARGIN = 0.15
#: ... skipped when the first pass is already sure, its half-sure area (saliency between 0.2
#: and 0.8) at most ``SURE_UNSURE`` of its sure area (>= ``THRESHOLD``: the ``unsure`` figure
#: of :func:`.judge_saliency`), and the square is a zoom, its side under ``SURE_SQUARE`` of the
#: photo's long side (a larger square shows the photo zoomed out in its own proportions, which
#: is where the second pass helps most: 42049's branch, 302008, 108082, the astronaut's flag).
#: On the 40 val masks: mean IoU +0.0001, boundary F the same, the same 10 fallbacks of the 100
#: val photos, 6 of which skip (docs/subject.md, "One pass where the second adds nothing")
SURE_UNSURE = 0.1
SURE_SQUARE = 1.0
#: ``rect`` mode's two crops, averaged: the rectangle grown by ``RECT_MARGIN`` of its size on
#: each side, and the square round it grown by ``RECT_SQUARE_MARGIN`` (true boxes + 5% of the
#: 40 val masks: mean IoU 0.838 with one crop grown by 10% -> 0.849, docs/subject.md)
RECT_MARGIN = 0.2
RECT_SQUARE_MARGIN = 0.05

#: Long side of the image the stage computes on, pixels
SIZE = 320
#: Superpixels, about
SEGMENTS = 300
#: GrabCut iterations (colour models re-fitted, graph cut again)
ITERATIONS = 3
#: GrabCut's smoothness weight gamma, and the weight of the saliency prior
GAMMA = 20.0
PRIOR = 1.0
#: The same inside a rectangle: GrabCut's own data term (no saliency prior: the rectangle
#: already says where the subject is, and the prior pulled the cut onto the crop's most
#: distinct part) and a weaker smoothness that keeps legs and wheels. On the 40 subject masks
#: of BSDS500 val, each boxed with a 5% margin: mean IoU 0.616 -> 0.663 (both halves rose)
RECT_GAMMA = 10.0
RECT_PRIOR = 0.0
#: GrabCut iterations on pixels, after those on superpixels
PIXEL_ITERATIONS = 2
#: The box the pixel iterations may change: the first cut's bounding box, grown by this share
#: of its width and height on each side
BOX_MARGIN = 0.2


@dataclass(frozen=True, eq=False)
class Subject:
    """The subject of a photo.

    Attributes
    ----------
    mask : ndarray of bool, shape (H, W)
        True on the subject, at the working image's size.
    bbox : tuple of int
        ``(x0, y0, x1, y1)`` in working pixels, the mask's bounding box (x1, y1 exclusive).
    area_share : float
        The mask's share of the image.
    fallback : bool
        True when ``auto`` (or ``rect``) found no clear subject and fell back.
    reason : str
        Why it fell back, in words ("" otherwise).
    mode : str
        ``"auto"``, ``"rect"``, ``"mask"`` or ``"all"``: how the subject was asked for.
    method : str
        What made the mask: ``"model:NAME"``, ``"saliency"`` (the classical stage),
        ``"rect"`` (the rectangle itself, nothing found in it), ``"mask"`` (given) or
        ``"all"`` (the whole photo, also after a fallback).
    """

    mask: np.ndarray
    bbox: tuple
    area_share: float
    fallback: bool
    reason: str
    mode: str
    method: str = "all"


def _subject(mask, mode, method, fallback=False, reason=""):
    ys, xs = np.nonzero(mask)
    bbox = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    mask.setflags(write=False)
    return Subject(mask, bbox, float(mask.mean()), fallback, reason, mode, method)


_told = []              # the notices said so far this process
_KEPT = threading.local()


def _method(method: str) -> str:
    """``method``, or ``"saliency"`` when it is ``"model"`` and onnxruntime cannot be imported
    (said once a process, in one line on stderr: :func:`say`)."""
    if method not in METHODS:
        raise UsageError(f"must be one of {', '.join(METHODS)}", param="subject_method",
                         value=method)
    if method == "model" and not learned.available():
        _tell("dotpuzzle: the subject model cannot run here (its runtime is not installed), "
              "so the subject is found by the classical stage; reinstalling dotpuzzle "
              "brings the model back")
        return "saliency"
    return method


def _tell(notice: str) -> None:
    kept = getattr(_KEPT, "notices", None)
    if kept is None:
        say([notice])
    else:
        kept.append(notice)


def say(notices) -> None:
    """Each of ``notices`` on stderr, in one line, unless said already this process."""
    for notice in notices:
        if notice not in _told:
            _told.append(notice)
            print(notice, file=sys.stderr, flush=True)


@contextlib.contextmanager
def notices_kept(notices: list):
    """The stage's notices on stderr appended to ``notices`` instead, on the calling thread
    while in the block: ``make`` finds the subject beside the trace, and says them (:func:`say`)
    only once the trace has succeeded, as the two in turn would."""
    _KEPT.notices = notices
    try:
        yield notices
    finally:
        _KEPT.notices = None


def find_subject(image: np.ndarray, mode: str = "auto", *, rect=None, mask=None,
                 method: str = "model", model: SubjectModel | None = None,
                 size: int = SIZE, segments: int = SEGMENTS, iterations: int = ITERATIONS,
                 gamma: float | None = None, prior: float | None = None,
                 pixel_iterations: int = PIXEL_ITERATIONS) -> Subject:
    """The subject of a photo.

    Parameters
    ----------
    image : ndarray of float, shape (H, W, 3)
        sRGB in [0, 1], the working image.
    mode : {"auto", "rect", "mask", "all"}
        ``auto``: found by the model (or the classical stage), or the whole image
        (``fallback=True``) when there is no clear subject. ``rect``: the subject inside
        ``rect`` (the rectangle bounds it, it is not a crop). ``mask``: ``mask`` scaled to
        the image. ``all``: the whole image (the paper's line).
    rect : tuple of 4 numbers, optional
        ``(x0, y0, x1, y1)`` in working pixels, for ``rect``.
    mask : ndarray, optional
        Any size, True (or nonzero) on the subject, for ``mask``; see :func:`.load_mask`.
    method : {"model", "saliency"}
        ``model``: the salient-object model (:mod:`.model`); ``saliency``: the classical
        saliency and graph cut, also used when onnxruntime cannot be imported.
    model : SubjectModel, optional
        The model of ``method="model"``; default the shipped one.
    size : int
        Long side, in pixels, of the copy the classical stage computes on.
    segments, iterations, gamma, prior, pixel_iterations
        The classical stage's superpixels, GrabCut iterations (on superpixels), smoothness
        weight (default ``GAMMA``, ``RECT_GAMMA`` in a rectangle), saliency-prior weight
        (``PRIOR``, ``RECT_PRIOR``), GrabCut iterations on pixels.

    Returns
    -------
    Subject

    Raises
    ------
    UsageError
        For an unknown mode or method, a missing or bad ``rect`` or ``mask``.
    """
    h, w = image.shape[:2]
    if mode not in MODES:
        raise UsageError(f"must be one of {', '.join(MODES)}", param="mode", value=mode)
    if mode == "all":
        return _subject(np.ones((h, w), bool), "all", "all")
    if mode == "mask":
        return _subject(_given_mask(mask, (h, w)), "mask", "mask")
    box = _check_rect(rect, w, h) if mode == "rect" else None
    method = _method(method)
    if method == "model":
        model = shipped_model() if model is None else model
        found, verdict = model_mask(image, model, rect=box)
        name = f"model:{model.name}"
    else:
        boxed = box is not None
        found, verdict = subject_mask(
            image, rect=box, size=size, segments=segments, iterations=iterations,
            gamma=(RECT_GAMMA if boxed else GAMMA) if gamma is None else gamma,
            prior=(RECT_PRIOR if boxed else PRIOR) if prior is None else prior,
            pixel_iterations=pixel_iterations)
        name = "saliency"
    if box is not None:
        if found.any():
            return _subject(found, "rect", name)
        filled = np.zeros((h, w), bool)
        filled[box[1]:box[3], box[0]:box[2]] = True
        return _subject(filled, "rect", "rect", True, "no subject found inside the rectangle")
    if verdict.clear and found.any():
        return _subject(found, "auto", name)
    reason = verdict.reason or "no clear subject: nothing is left of it once cleaned"
    return _subject(np.ones((h, w), bool), "auto", "all", True, reason)


def model_mask(image: np.ndarray, model: SubjectModel, rect=None) -> tuple[np.ndarray, Verdict]:
    """The model's subject mask, at the image's size, and whether it is a clear subject.

    ``auto`` (``rect`` None): the saliency of the whole image, thresholded at ``THRESHOLD``
    and cleaned (:func:`.clean_mask`), is the mask when the model is sure of it (its
    half-sure area at most ``SURE_UNSURE`` of its sure area), the zoomed pass's square
    (below) is smaller than ``SURE_SQUARE`` of the photo's long side and
    :func:`.judge_saliency` finds it clear (its supports kept: dropping them needs the zoomed
    pass);
    otherwise the saliency of the square round that
    first mask's box grown by ``ZOOM_MARGIN`` (the model sees the subject at its full input
    size and in its own proportions, so its outline is finer), the two averaged (the zoomed
    pass counting 0 outside its square), thresholded at ``THRESHOLD`` and cleaned
    (:func:`.clean_mask`); judged by both passes' confidence together
    (:func:`.judge_saliency`); then its supports dropped (:func:`.supports.drop_supports`:
    a long thin part the zoomed pass does not hold, which the first pass carries to the
    frame, such as a perching bird's branch). ``rect``: the mean of the saliencies of the
    rectangle grown by ``RECT_MARGIN`` and of the square round it grown by
    ``RECT_SQUARE_MARGIN``, the mask inside the rectangle (the verdict is not used).
    """
    h, w = image.shape[:2]
    if rect is not None:
        sal = np.zeros((h, w), np.float32)
        ys, xs = _grown(rect, RECT_MARGIN, h, w)
        sal[ys, xs] = learned.model_saliency(image[ys, xs], model)
        sal = (sal + _square_saliency(image, rect, RECT_SQUARE_MARGIN, model)) / 2
        inside = np.zeros((h, w), bool)
        inside[rect[1]:rect[3], rect[0]:rect[2]] = True
        found = clean_mask((sal >= THRESHOLD) & inside)
        return found, judge(found)
    sal, peak = learned.model_saliency(image, model, peak=True)
    first = clean_mask(sal >= THRESHOLD)
    if not first.any():
        return first, judge_saliency(sal, first, peak, THRESHOLD)
    ys, xs = np.nonzero(first)
    box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    sure = unsure_share(sal, THRESHOLD) <= SURE_UNSURE
    if sure and _square_side(box, ZOOM_MARGIN) < SURE_SQUARE * max(h, w):
        # sure already, and a zoom would move its outline by a few pixels (docs/subject.md);
        # a subject the first pass alone judges unclear is zoomed on still (it may be saved)
        verdict = judge_saliency(sal, first, peak, THRESHOLD)
        if verdict.clear:
            return first, verdict
    zoomed = _square_saliency(image, box, ZOOM_MARGIN, model)
    # judged on both passes, but with the whole photo's peak: a small subject the whole
    # photo's pass is unsure of is sure once zoomed (BSDS 167062, 300091), while a zoomed
    # texture can look sure where the whole photo's pass was sure of nothing (noise)
    both = (sal + zoomed) / 2
    found = clean_mask(both >= THRESHOLD)
    # judged before the supports go: what the model was sure of, not what is kept of it
    verdict = judge_saliency(both, found, peak, THRESHOLD)
    return drop_supports(found, first, zoomed), verdict


def _square_side(box, margin):
    """The side of the square round ``box`` (x0, y0, x1, y1) grown by ``margin`` of its size
    on each side."""
    x0, y0, x1, y1 = (float(v) for v in box)
    dx, dy = margin * (x1 - x0), margin * (y1 - y0)
    return max(x1 - x0 + 2 * dx, y1 - y0 + 2 * dy)


def _square_saliency(image, box, margin, model):
    """The model's saliency of the square round ``box`` (x0, y0, x1, y1) grown by ``margin``
    of its size on each side, at the image's size (0 outside the square). Where the square
    leaves the image its edge pixels are repeated: a square the model sees undistorted."""
    h, w = image.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    side = _square_side(box, margin)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    sx0, sy0 = int(round(cx - side / 2)), int(round(cy - side / 2))
    sx1, sy1 = int(round(cx + side / 2)), int(round(cy + side / 2))
    ax0, ay0, ax1, ay1 = max(0, sx0), max(0, sy0), min(w, sx1), min(h, sy1)
    out = np.zeros((h, w), np.float32)
    if sx1 - sx0 <= model.size or sy1 - sy0 <= model.size:
        rows = np.clip(np.arange(sy0, sy1), 0, h - 1)
        cols = np.clip(np.arange(sx0, sx1), 0, w - 1)
        crop = learned.model_saliency(image[rows][:, cols], model)
        out[ay0:ay1, ax0:ax1] = crop[ay0 - sy0:ay1 - sy0, ax0 - sx0:ax1 - sx0]
        return out
    out[ay0:ay1, ax0:ax1] = _small_square_saliency(
        image[ay0:ay1, ax0:ax1], (ax0 - sx0, ay0 - sy0), (sx1 - sx0, sy1 - sy0), model)
    return out


def _small_square_saliency(part, at, side, model):
    """The saliency of a square of ``side`` (W, H) pixels, larger than the model's input, of
    which ``part`` is the piece inside the image, at ``at`` (x, y) in it; at ``part``'s size.
    Built at the model's size, not the square's (at full resolution a wide photo's square
    took gigabytes): the square with ``part``'s edge pixels repeated, shrunk by the box
    filter the model's input is (:func:`_box_weights`, one axis then the other), and the
    saliency of ``part``'s share of it grown back (bilinear), as the square's would be."""
    n = model.size
    ph, pw = part.shape[:2]
    wx = _box_weights(np.clip(np.arange(side[0]) - at[0], 0, pw - 1), pw, n)
    wy = _box_weights(np.clip(np.arange(side[1]) - at[1], 0, ph - 1), ph, n)
    # a channel at a time, each pass rounded to float32 as Pillow's are
    small = np.stack([(wy @ (part[..., c] @ wx.T).astype(np.float32)).astype(np.float32)
                      for c in range(3)], -1)
    sal = learned.model_saliency(small, model)
    sx, sy = n / side[0], n / side[1]
    back = (at[0] * sx, at[1] * sy, (at[0] + pw) * sx, (at[1] + ph) * sy)
    im = Image.fromarray(np.ascontiguousarray(sal, np.float32))
    return np.clip(np.asarray(im.resize((pw, ph), Image.BILINEAR, box=back), np.float32),
                   0.0, 1.0)


def _box_weights(source, n_source, n):
    """The (n, n_source) weights of Pillow's box filter shrinking a line of
    ``len(source)`` pixels to ``n`` (its coefficients, as Pillow's ``precompute_coeffs``
    finds them), pixel q of the line being pixel ``source[q]`` of the image's."""
    scale = len(source) / n
    w = np.zeros((n, n_source))
    for i in range(n):
        centre = (i + 0.5) * scale
        lo = max(int(centre - 0.5 * scale + 0.5), 0)
        hi = min(int(centre + 0.5 * scale + 0.5), len(source))
        t = (np.arange(lo, hi) - centre + 0.5) / scale
        np.add.at(w[i], source[lo:hi], ((t > -0.5) & (t <= 0.5)).astype(float))
    return w / w.sum(1, keepdims=True)


def _grown(box, margin, h, w):
    """The slices of ``box`` (x0, y0, x1, y1) grown by ``margin`` of its size each side."""
    x0, y0, x1, y1 = box
    dx, dy = margin * (x1 - x0), margin * (y1 - y0)
    return (slice(int(max(0, y0 - dy)), int(min(h, y1 + dy))),
            slice(int(max(0, x0 - dx)), int(min(w, x1 + dx))))


def subject_mask(image: np.ndarray, rect=None, size: int = SIZE, segments: int = SEGMENTS,
                 iterations: int = ITERATIONS, gamma: float = GAMMA, prior: float = PRIOR,
                 pixel_iterations: int = PIXEL_ITERATIONS) -> tuple[np.ndarray, Verdict]:
    """The best subject mask found, at the image's size, and whether it is a clear subject.

    The work of ``auto`` (``rect`` None) and ``rect`` modes of :func:`find_subject`, without
    the fallback; parameters as there, ``rect`` already checked.
    """
    from . import graphcut
    from .superpixels import superpixels

    h, w = image.shape[:2]
    small = _shrink(image, size)
    sh, sw = small.shape[:2]
    lab = np.moveaxis(rgb_to_lab_planes(small), 0, -1)
    regions = superpixels(lab, segments)
    pairs = graphcut.pixel_pairs(lab)
    if rect is None:
        sal = saliency_map(lab, regions)
        init, forbid, p = sal > _threshold(sal), None, sal
    else:
        init, forbid, p = _rect_seeds(lab, _scale_rect(rect, sw / w, sh / h), segments)
    # with pixel iterations to follow, the superpixel cut needs no refined edge
    band = 0 if pixel_iterations > 0 else 6
    cut = graphcut.grabcut(lab, init, regions.labels, pairs, prior=p, forbid_fg=forbid,
                           iterations=iterations, gamma=gamma, lam=prior, band=band)
    cut = clean_mask(cut)
    if pixel_iterations > 0 and cut.any():
        free = _box_around(cut, BOX_MARGIN) if forbid is None else ~forbid
        cut = clean_mask(graphcut.grabcut_pixels(lab, cut, pairs, free, prior=p,
                                                 iterations=pixel_iterations, gamma=gamma,
                                                 lam=prior))
    verdict = judge(cut)
    return resize_mask(cut, (h, w)), verdict


def saliency_map(lab: np.ndarray, regions) -> np.ndarray:
    """Per-pixel saliency in [0, 1]: the mean of the four measures of :mod:`.saliency`.

    Zhu et al.'s optimised boundary-connectivity saliency and Yang et al.'s manifold ranking
    (per superpixel), Zhang et al.'s minimum barrier distance and MB+ backgroundness (per
    pixel, so finer at the subject's edge) fail on different photos: the graph measures when
    the subject's colour recurs in the background, the pixel ones on textured backgrounds.
    Their mean scores better than any one or pair of them (docs/subject.md).
    """
    from . import saliency
    rbd = saliency.rbd_saliency(regions)[0]
    mr = saliency.manifold_ranking(regions)
    return (rbd[regions.labels] + mr[regions.labels] + saliency.mbd_saliency(lab)
            + saliency.border_contrast(lab)) / 4


def _box_around(mask, margin):
    """The mask's bounding box grown by ``margin`` of its size on each side, as a mask."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    dy, dx = margin * (ys.max() - ys.min() + 1), margin * (xs.max() - xs.min() + 1)
    box = np.zeros((h, w), bool)
    box[int(max(0, ys.min() - dy)):int(min(h, ys.max() + 1 + dy)),
        int(max(0, xs.min() - dx)):int(min(w, xs.max() + 1 + dx))] = True
    return box


def _rect_seeds(lab, rect, segments):
    """Seeds inside a rectangle: saliency of the rectangle's content, its frame the frame.

    The rectangle's outside is background for certain (GrabCut's T_B); inside, the colour
    models start from the saliency of the crop rather than the whole rectangle, which would
    put the background around the subject into the subject's model.
    """
    from .superpixels import superpixels
    x0, y0, x1, y1 = rect
    crop = np.ascontiguousarray(lab[y0:y1, x0:x1])
    share = crop.shape[0] * crop.shape[1] / (lab.shape[0] * lab.shape[1])
    forbid = np.ones(lab.shape[:2], bool)
    forbid[y0:y1, x0:x1] = False
    prior = np.zeros(lab.shape[:2])
    if min(crop.shape[:2]) >= 8:
        sal = saliency_map(crop, superpixels(crop, max(30, round(segments * share))))
        prior[y0:y1, x0:x1] = sal
        init = prior > _threshold(sal)
    else:
        init = ~forbid
    return (init if init.any() else ~forbid), forbid, prior


def _threshold(sal):
    from skimage.filters import threshold_otsu      # only the graph cut's: 10 ms of imports
    return threshold_otsu(sal) if sal.max() > sal.min() else 1.0


def _shrink(image, size):
    """The image with its long side ``size`` (box filter, per channel in float)."""
    h, w = image.shape[:2]
    scale = min(1.0, size / max(h, w))
    sw, sh = max(1, round(w * scale)), max(1, round(h * scale))
    if (sw, sh) == (w, h):
        return np.asarray(image, np.float32)
    planes = [Image.fromarray(np.ascontiguousarray(image[..., c], np.float32))
              .resize((sw, sh), Image.BOX) for c in range(3)]
    return np.clip(np.stack([np.asarray(p) for p in planes], -1), 0.0, 1.0)


def _check_rect(rect, w, h):
    bad = UsageError(f"must be X0,Y0,X1,Y1 in working pixels with 0 <= X0 < X1 <= {w} and "
                     f"0 <= Y0 < Y1 <= {h}, at least 4 pixels wide and tall", param="rect",
                     value=rect)
    try:
        x0, y0, x1, y1 = (float(v) for v in rect)
    except (TypeError, ValueError):
        raise bad from None
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h) or x1 - x0 < 4 or y1 - y0 < 4:
        raise bad
    return int(np.floor(x0)), int(np.floor(y0)), int(np.ceil(x1)), int(np.ceil(y1))


def _scale_rect(rect, sx, sy):
    x0, y0, x1, y1 = rect
    return (int(np.floor(x0 * sx)), int(np.floor(y0 * sy)),
            max(int(np.ceil(x1 * sx)), int(np.floor(x0 * sx)) + 1),
            max(int(np.ceil(y1 * sy)), int(np.floor(y0 * sy)) + 1))


def _given_mask(mask, shape):
    if mask is None:
        raise UsageError("mode 'mask' needs a mask", param="mask")
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m.mean(-1) if m.dtype != bool else m.any(-1)
    if m.ndim != 2 or m.size == 0:
        raise UsageError("must be a 2-D array", param="mask")
    m = m >= 0.5 * float(m.max()) if m.dtype != bool and m.max() > 0 else m.astype(bool)
    if not m.any():
        raise UsageError("has no subject pixel (all zero)", param="mask")
    return resize_mask(m, shape)
