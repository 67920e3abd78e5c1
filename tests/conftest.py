import os

import numpy as np
import pytest

# the tests' Python subprocesses (python -c, python -m) import the installed package, not the
# clone's source folder they start in (Python puts the working folder first on sys.path),
# whose Cython kernels are built only into the installed copy
os.environ.setdefault("PYTHONSAFEPATH", "1")

from dotpuzzle.image.load import photo_from_array


def disk_image(size=128, radius=40.0, inside=0.2, outside=0.9):
    yy, xx = np.mgrid[:size, :size]
    d = np.hypot(xx - size / 2 + 0.5, yy - size / 2 + 0.5)
    img = np.where(d <= radius, inside, outside).astype(np.float32)
    return np.repeat(img[..., None], 3, axis=2), d


@pytest.fixture
def disk():
    return disk_image()


@pytest.fixture(scope="session")
def shapes_photo():
    """A strong rectangle and a faint circle on a plain background (working size 256)."""
    img = np.full((256, 256), 0.85, np.float32)
    img[40:120, 30:220] = 0.1                      # strong: a dark bar
    yy, xx = np.mgrid[:256, :256]
    img[np.hypot(xx - 128, yy - 190) < 40] = 0.65  # faint: a slightly darker disk
    return photo_from_array(np.repeat(img[..., None], 3, axis=2), "shapes")


SAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "samples"


@pytest.fixture(scope="session")
def chelsea_drawing():
    """One real photo through edges, graph and path (at a small working size, for speed)."""
    import dotpuzzle as dp
    photo = dp.load_photo(SAMPLES / "chelsea.jpg", work_size=640)
    return dp.trace(photo)
