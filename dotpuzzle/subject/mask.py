"""Subject masks: cleaning, the "clear subject" judgement, scaling, and loading from a file.

A mask is a bool array, True on the subject. The judgement says in plain words why a mask is
not a clear subject, so that ``--subject auto`` can fall back to the whole photo and say why:
:func:`judge` for the classical stage's masks (rules of extent), :func:`judge_saliency` for a
model's (its confidence).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..errors import InputError

# scipy.ndimage is imported in the functions that use it: make's subject thread imports this
# module before its first model pass, which needs no scipy (api.import_later_stages)

_EIGHT = np.ones((3, 3), bool)


def clean_mask(mask: np.ndarray, island: float = 0.15, hole: float = 0.03) -> np.ndarray:
    """The mask with small islands dropped and small holes filled.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
    island : float
        Pieces (8-connected) smaller than this share of the largest piece are dropped.
    hole : float
        Holes (4-connected background not reaching the frame) smaller than this share of
        the mask are filled; larger ones (between legs, inside a handle) stay.

    Returns
    -------
    ndarray of bool, shape (H, W)
    """
    from scipy import ndimage as ndi
    pieces, n = ndi.label(mask, _EIGHT)
    if n == 0:
        return mask.copy()
    sizes = np.bincount(pieces.ravel())
    sizes[0] = 0
    keep = sizes >= island * sizes.max()
    keep[0] = False
    out = keep[pieces]
    holes, m = ndi.label(~out)
    if m:
        size = np.bincount(holes.ravel())
        frame = np.unique(np.concatenate([holes[0], holes[-1], holes[:, 0], holes[:, -1]]))
        small = size < hole * out.sum()
        small[frame] = False
        small[0] = False
        out |= small[holes]
    return out


@dataclass(frozen=True)
class Verdict:
    """What :func:`judge` found.

    Attributes
    ----------
    clear : bool
        True when the mask is a clear subject.
    reason : str
        Why not, in words ("" when clear).
    area_share : float
        The mask's share of the photo.
    frame_share : float
        The share of the photo's frame (its outermost pixels) that the mask covers.
    pieces : int
        Its 8-connected pieces.
    """

    clear: bool
    reason: str
    area_share: float
    frame_share: float
    pieces: int


def judge(mask: np.ndarray, min_area: float = 0.01, max_area: float = 0.7,
          max_frame: float = 0.35, max_side: float = 0.45, span: float = 0.06,
          max_pieces: int = 3, main_piece: float = 0.7) -> Verdict:
    """Whether ``mask`` is a clear subject: not too small, too large, along the frame, or
    scattered.

    Parameters
    ----------
    mask : ndarray of bool
    min_area, max_area : float
        Bounds of the mask's share of the photo.
    max_frame : float
        The largest share of the photo's frame (its outermost pixels) the mask may cover; a
        portrait's shoulders along the bottom cover about a quarter to a third.
    max_side : float
        The largest share of the top, left or right side the mask may cover (the bottom may
        carry a bust or a body cut by the frame).
    span : float
        A mask touching both the left and the right side, each over this share of the height
        (not counting the bottom quarter, where a bust's shoulders are), or both the top and
        the bottom over this share of the width, spans the photo: a band of landscape, not a
        subject. (0.06: a band of cloud over the giraffes of BSDS 253055 covers 9% of the right
        side; on the 100 BSDS500 val photos no other verdict changes between 0.05 and 0.1.)
    max_pieces : int
        The most pieces a subject is in.
    main_piece : float
        The least share of the mask in its largest piece.
    """
    from scipy import ndimage as ndi
    h, w = mask.shape
    area = float(mask.mean())
    frame = np.concatenate([mask[0], mask[-1], mask[1:-1, 0], mask[1:-1, -1]])
    frame_share = float(frame.mean())
    sides = {"top": mask[0].mean(), "left": mask[:, 0].mean(), "right": mask[:, -1].mean()}
    upper = (3 * h) // 4
    across = min(mask[:upper, 0].sum(), mask[:upper, -1].sum()) > span * h
    down = min(mask[0].sum(), mask[-1].sum()) > span * w
    pieces, n = ndi.label(mask, _EIGHT)
    largest = np.bincount(pieces.ravel())[1:].max() / max(mask.sum(), 1) if n else 0.0
    side, side_share = max(sides.items(), key=lambda kv: kv[1])
    lead = "no clear subject: what stands out"
    if area < min_area:
        reason = f"{lead} covers {area:.0%} of the photo, too small"
    elif area > max_area:
        reason = f"{lead} covers {area:.0%} of the photo, too large"
    elif frame_share > max_frame:
        reason = f"{lead} runs along {frame_share:.0%} of the photo's edge"
    elif side_share > max_side:
        reason = f"{lead} runs along {side_share:.0%} of the photo's {side} edge"
    elif across or down:
        reason = f"{lead} spans the photo from {'side to side' if across else 'top to bottom'}"
    elif n > max_pieces or largest < main_piece:
        reason = f"{lead} is scattered in {n} pieces"
    else:
        reason = ""
    return Verdict(not reason, reason, area, frame_share, int(n))


def unsure_share(saliency: np.ndarray, threshold: float = 0.5) -> float:
    """How half-sure a model is: the area of ``saliency`` between 0.2 and 0.8 over its area
    at least ``threshold`` (:func:`judge_saliency`'s ``max_unsure`` bounds it; auto's zoomed
    pass is skipped where the first pass's is small, subject/find.py)."""
    sure = max(float((saliency >= threshold).mean()), 1e-9)
    return float(((saliency > 0.2) & (saliency < 0.8)).mean()) / sure


def judge_saliency(saliency: np.ndarray, mask: np.ndarray, peak: float,
                   threshold: float = 0.5, min_peak: float = 0.5, min_area: float = 0.005,
                   max_area: float = 0.85, min_held: float = 0.65,
                   max_unsure: float = 1.2) -> Verdict:
    """Whether a model's mask is a clear subject, from the model's own confidence.

    No rule of extent: a long subject (a jet, a train) or one cut by the frame is still a
    subject. What says there is none is the saliency itself: nothing the model is sure of, a
    saliency spread over many parts, or one with as much half-sure as sure area (a texture,
    a landscape). The thresholds were set on the 100 BSDS500 val photos (docs/subject.md):
    every one of the 40 with a true subject mask passes (held >= 0.67, 42049's hawk once the
    square zoomed pass leaves its branch out; unsure <= 0.99).

    Parameters
    ----------
    saliency : ndarray of float, shape (H, W)
        The model's saliency, min-max normalised to [0, 1].
    mask : ndarray of bool, shape (H, W)
        Its mask (``saliency >= threshold``, cleaned).
    peak : float
        The model's largest output before the normalisation (a probability).
    threshold : float
        The mask's threshold.
    min_peak : float
        Below this the model is sure of nothing (a blank photo or a texture).
    min_area, max_area : float
        Bounds of the mask's share of the photo.
    min_held : float
        The least share of the saliency's sum the mask must hold; below, the saliency is
        scattered over other parts.
    max_unsure : float
        The most area of saliency between 0.2 and 0.8, over the area at least ``threshold``.

    Returns
    -------
    Verdict
    """
    from scipy import ndimage as ndi
    area = float(mask.mean())
    frame = np.concatenate([mask[0], mask[-1], mask[1:-1, 0], mask[1:-1, -1]])
    n = ndi.label(saliency >= threshold, _EIGHT)[1]
    held = float(saliency[mask].sum() / max(float(saliency.sum()), 1e-9))
    unsure = unsure_share(saliency, threshold)
    lead = "no clear subject:"
    if peak < min_peak:
        reason = f"{lead} nothing stands out (the model is at most {peak:.0%} sure of a pixel)"
    elif area < min_area:
        reason = f"{lead} what stands out covers {area:.1%} of the photo, too small"
    elif area > max_area:
        reason = f"{lead} what stands out covers {area:.0%} of the photo, too large"
    elif held < min_held:
        reason = f"{lead} what stands out is scattered (its largest part holds {held:.0%})"
    elif unsure > max_unsure:
        reason = f"{lead} nothing stands out clearly (the saliency is as often half-sure as sure)"
    else:
        reason = ""
    return Verdict(not reason, reason, area, float(frame.mean()), int(n))


def resize_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A mask scaled to ``shape`` (H, W), its outline smooth (bilinear, then halved)."""
    if mask.shape == tuple(shape):
        return mask.astype(bool, copy=True)
    im = Image.fromarray(mask.astype(np.float32))
    big = np.asarray(im.resize((shape[1], shape[0]), Image.BILINEAR))
    return big >= 0.5


def load_mask(path, shape: tuple[int, int]) -> np.ndarray:
    """A subject mask from an image file, scaled to ``shape`` (H, W).

    White (or light: value >= 128 after conversion to gray) is subject; any size and any
    format Pillow reads; transparency counts as black.

    Raises
    ------
    InputError
        ``"{path}: ..."`` when the file is missing, unreadable, or has no subject in it (also
        once scaled to ``shape``).
    """
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info:
                im = im.convert("RGBA")
                gray = np.asarray(im.convert("L"), np.float32) * (np.asarray(im)[..., 3] / 255)
            else:
                gray = np.asarray(im.convert("L"), np.float32)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a mask image") from None
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise InputError(f"{path}: not a readable mask image ({e.__class__.__name__})") from None
    mask = gray >= 128
    if not mask.any():
        raise InputError(f"{path}: the mask is all black (white marks the subject)")
    scaled = resize_mask(mask, shape)
    if not scaled.any():        # named here, not as find_subject's mask array
        raise InputError(f"{path}: the mask's white area vanishes at the working size "
                         f"({shape[1]}x{shape[0]} pixels); a larger one keeps it")
    return scaled


def save_mask(mask: np.ndarray, path, size: tuple[int, int] | None = None) -> None:
    """Write a mask as an 8-bit PNG, 255 on the subject, the format :func:`load_mask` reads.

    ``size`` (W, H), e.g. the photo's own size, scales it first (nearest: the mask as cut);
    ``--debug-dir`` keeps it as ``subject.png``.
    """
    im = Image.fromarray(np.where(mask, 255, 0).astype(np.uint8))
    if size is not None and tuple(size) != im.size:
        im = im.resize(tuple(size), Image.NEAREST)
    im.save(path, format="PNG")
