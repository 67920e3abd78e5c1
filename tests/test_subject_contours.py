"""The subject's contours sized to the dots (subject/contours.py), on synthetic photos."""
import numpy as np
import pytest

from dotpuzzle.image.edges import detect_edges
from dotpuzzle.params import Params
from dotpuzzle.subject.contours import mask_outline, subject_contours, turn_cost


@pytest.fixture(scope="module")
def disc_with_eye():
    h = w = 400
    yy, xx = np.mgrid[:h, :w]
    img = np.full((h, w, 3), 0.85)
    disc = (xx - 200) ** 2 + (yy - 200) ** 2 <= 120 ** 2
    img[disc] = (0.2, 0.3, 0.6)
    eye = (abs(xx - 170) <= 18) & (abs(yy - 170) <= 18)
    img[eye] = (0.95, 0.95, 0.2)
    edges = detect_edges(img, Params())
    return edges, disc, eye


def test_a_square_costs_its_corners():
    sq = np.array([[0, 0], [50, 0], [50, 50], [0, 50], [0, 0]], float)
    dense = np.vstack([a + (b - a) * np.linspace(0, 1, 50, endpoint=False)[:, None]
                       for a, b in zip(sq[:-1], sq[1:])] + [sq[-1:]])
    assert turn_cost(dense, 1.0) == 4
    assert turn_cost(dense[:101], 1.0) == 3          # open: two sides, three dots


def test_the_outline_snaps_onto_the_photo_contour(disc_with_eye):
    edges, disc, _ = disc_with_eye
    yy, xx = np.mgrid[:400, :400]
    blurred = (xx - 200) ** 2 + (yy - 200) ** 2 <= 124 ** 2      # a mask 4 px too large
    ring_raw, = mask_outline(blurred)
    ring, = mask_outline(blurred, np.vstack(edges.segments), snap_px=6.0)
    assert np.array_equal(ring[0], ring[-1])
    r_raw = np.hypot(*(ring_raw - 200).T)
    r = np.hypot(*(ring - 200).T)
    line_r = np.median(np.hypot(*(np.vstack(edges.segments) - 200).T)[
        abs(np.hypot(*(np.vstack(edges.segments) - 200).T) - 120) < 8])
    assert abs(np.median(r_raw) - 124) < 1.0
    assert abs(np.median(r) - line_r) < 1.0                  # on FDoG's line, not the mask's


def test_budget_outline_first_then_the_eye(disc_with_eye):
    edges, disc, eye = disc_with_eye
    small, _ = subject_contours(edges, disc, 12, 2.0)
    assert len(small.segments) == 1 and small.closed[0]
    # the eye lies 80 px inside the rim: the jumps there and back would be 20% of the line
    kept, _ = subject_contours(edges, disc, 80, 2.0)
    assert len(kept.segments) == 1
    big, _ = subject_contours(edges, disc, 80, 2.0, jump_share=np.inf)     # jumps lifted
    assert len(big.segments) >= 2
    inner = np.vstack(big.segments[1:])
    # the inner contour chosen is the eye's, inside the disc and away from its rim
    assert np.all(abs(inner[:, 0] - 170) <= 24) and np.all(abs(inner[:, 1] - 170) <= 24)
    total = sum(turn_cost(s, 2.0) for s in big.segments)
    assert total <= 80


def test_whole_photo_has_no_outline(disc_with_eye):
    edges, _, _ = disc_with_eye
    out, _ = subject_contours(edges, np.ones(edges.shape, bool), 60, 2.0)
    assert len(out.segments) >= 1
    # no frame drawn round the photo: every chosen point is a point of the photo's segments
    known = {tuple(p) for s in edges.segments for p in np.round(s, 6)}
    assert all(tuple(p) in known for s in out.segments for p in np.round(s, 6))
    assert sum(turn_cost(s, 2.0) for s in out.segments) <= 60
