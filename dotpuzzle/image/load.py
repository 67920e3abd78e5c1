"""Stage 1, load: a photo file into an RGB working image.

Anything Pillow reads is accepted (JPEG, PNG, WebP, TIFF, BMP, GIF's first frame, ...), with
the EXIF orientation applied; grayscale, 1-bit, palette, CMYK and 16-bit images are converted,
and transparency is composited on white. The photo is scaled so that its long side is
``work_size`` pixels; every later stage works in those pixels and :meth:`Photo.to_source`
maps results back to the photo's own pixels.
"""
from __future__ import annotations

import os
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from ..errors import InputError, UsageError

#: Photos with more pixels than this are refused before decoding (a decompression-bomb guard).
MAX_PIXELS = 100_000_000

#: Why a file that is not an image is refused (the formats in its words, no library's name)
UNREADABLE = "not an image file dotpuzzle can read (JPEG, PNG, WebP, TIFF, BMP or GIF)"


@dataclass(frozen=True)
class Photo:
    """A photo at working size.

    Attributes
    ----------
    path : str
        The file as given.
    width, height : int
        The photo's own size, after EXIF orientation.
    image : ndarray of float32, shape (H, W, 3)
        sRGB in [0, 1] at working size.
    """

    path: str
    width: int
    height: int
    image: np.ndarray

    @property
    def scale(self) -> tuple[float, float]:
        """Photo pixels per working pixel, (x, y)."""
        h, w = self.image.shape[:2]
        return self.width / w, self.height / h

    def to_source(self, xy):
        """Working-pixel coordinates (x, y) of pixel centres -> the photo's own pixels."""
        sx, sy = self.scale
        xy = np.asarray(xy, dtype=float)
        return (xy + 0.5) * np.array([sx, sy]) - 0.5

    def to_work(self, xy):
        """The photo's own pixel coordinates -> working pixels (inverse of :meth:`to_source`)."""
        sx, sy = self.scale
        xy = np.asarray(xy, dtype=float)
        return (xy + 0.5) / np.array([sx, sy]) - 0.5


def _refuse(path, problem):
    return InputError(f"{path}: {problem}")


def _check_file(path: str):
    if not os.path.lexists(path):
        raise _refuse(path, "no such file")
    if not os.path.exists(path):
        raise _refuse(path, "broken symbolic link")
    if os.path.isdir(path):
        raise _refuse(path, "is a folder, not an image file")
    if not os.path.isfile(path):
        raise _refuse(path, "not a regular file")
    if not os.access(path, os.R_OK):
        raise _refuse(path, "permission denied")
    if os.path.getsize(path) == 0:
        raise _refuse(path, "empty file")


def _to_rgb_array(img: Image.Image) -> np.ndarray:
    """Any Pillow mode -> float32 RGB in [0, 1], transparency composited on white."""
    mode = img.mode
    if mode in ("I;16", "I;16L", "I;16B", "I;16N", "I", "F"):
        # a float image may hold NaN or inf (no data): black, so that every kernel sees finite
        # values and the scale below is the finite samples'
        a = np.nan_to_num(np.asarray(img, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        top = 65535.0 if (mode.startswith("I;16") or a.max(initial=0) > 255) else 255.0
        if mode == "F" and a.max(initial=0) <= 1.0:
            top = 1.0
        g = np.clip(a / top, 0, 1)
        return np.repeat(g[..., None], 3, axis=2)
    if mode in ("RGBA", "LA", "PA", "RGBa", "La") or "transparency" in img.info:
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba)
    rgb = img.convert("RGB")
    return np.asarray(rgb, dtype=np.float32) / 255.0


def _resize(img: Image.Image, size) -> Image.Image:
    if img.size == tuple(size):
        return img
    if img.mode in ("I;16", "I;16L", "I;16B", "I;16N", "I"):
        img = img.convert("I")
        # Pillow resizes 'I' and 'F' only with these filters; go through float to keep precision
        img = img.convert("F")
    if img.mode in ("1", "P", "CMYK", "YCbCr", "LAB", "HSV", "PA"):
        img = img.convert("RGBA" if ("transparency" in img.info or img.mode == "PA") else "RGB")
    # far upscaled (a tiny image, an icon), each pixel stays a sharp-edged block: smooth
    # interpolation would blur every contour away
    up = size[0] / img.size[0]
    how = Image.Resampling.NEAREST if up > 4 else Image.Resampling.LANCZOS
    return img.resize(size, how, reducing_gap=3.0 if up < 1 else None)


def load_photo(path, work_size: int = 1024) -> Photo:
    """Read a photo and scale it to the working size.

    Parameters
    ----------
    path : str or Path
        Any image Pillow reads.
    work_size : int
        The long side of the working image in pixels; 0 keeps the photo's own size.

    Returns
    -------
    Photo

    Raises
    ------
    InputError
        The file is missing, empty, not an image, truncated, or above :data:`MAX_PIXELS`.
    """
    path = str(path)
    _check_file(path)
    if work_size < 0:
        raise UsageError("must be 0 or a positive number of pixels", param="work_size",
                         value=work_size)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as img:
                w0, h0 = img.size
                if w0 * h0 > MAX_PIXELS:
                    raise _refuse(path, f"{w0}x{h0} pixels is above the limit of "
                                        f"{MAX_PIXELS // 1_000_000} megapixels")
                if w0 < 1 or h0 < 1:
                    raise _refuse(path, "image has no pixels")
                orientation = img.getexif().get(0x0112, 1)
                if orientation in (5, 6, 7, 8):
                    w0, h0 = h0, w0
                long_side = max(w0, h0)
                target = long_side if work_size == 0 else work_size
                f = target / long_side
                size = (max(1, round(w0 * f)), max(1, round(h0 * f)))
                if getattr(img, "n_frames", 1) > 1:
                    img.seek(0)
                if img.format == "JPEG" and f < 1:
                    # decode at a reduced scale: bounded memory and time for huge JPEGs
                    img.draft(img.mode, (int(img.size[0] * f) + 1, int(img.size[1] * f) + 1))
                img.load()
                img = ImageOps.exif_transpose(img)
                img = _resize(img, size)
                arr = _to_rgb_array(img)
    except InputError:
        raise
    except UnidentifiedImageError:
        raise _refuse(path, UNREADABLE) from None
    except Image.DecompressionBombError:
        raise _refuse(path, f"image is above the limit of {MAX_PIXELS // 1_000_000} megapixels") \
            from None
    except (OSError, SyntaxError, ValueError, EOFError, struct.error, IndexError, TypeError,
            MemoryError, KeyError, ZeroDivisionError) as e:
        reason = str(e).strip() or type(e).__name__
        raise _refuse(path, f"cannot decode image ({reason})") from None
    if arr.shape[:2] != (size[1], size[0]):
        raise _refuse(path, "cannot decode image (unexpected size after decoding)")
    return Photo(path=path, width=w0, height=h0, image=np.ascontiguousarray(arr))


def photo_from_array(rgb, path="<array>", work_size: int = 0) -> Photo:
    """A :class:`Photo` from an array (H, W) or (H, W, 3), uint8 or float in [0, 1]."""
    a = np.asarray(rgb)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    a = np.nan_to_num(a.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)  # as _to_rgb_array
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] < 3:
        raise InputError(f"{path}: expected an (H, W) or (H, W, 3) array")
    a = a[..., :3]
    h0, w0 = a.shape[:2]
    if work_size and max(h0, w0) != work_size:
        f = work_size / max(h0, w0)
        size = (max(1, round(w0 * f)), max(1, round(h0 * f)))
        chans = [np.asarray(Image.fromarray(a[..., c]).resize(size, Image.Resampling.LANCZOS))
                 for c in range(3)]
        a = np.clip(np.stack(chans, axis=2), 0, 1).astype(np.float32)
    return Photo(path=path, width=w0, height=h0, image=np.ascontiguousarray(a))


def stem(path) -> str:
    return Path(path).stem
