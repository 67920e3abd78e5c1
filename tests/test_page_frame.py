"""The page frame: a subject's part of the photo fills the drawing area, centred, the page
turned to its shape; ``picture_mm`` maps the page back to the photo's pixels as the contract
says, and may reach past the page; the whole photo keeps its whole frame on the page."""
import numpy as np
import pytest

import dotpuzzle as dp
from dotpuzzle.api import make, result_json
from dotpuzzle.puzzle.layout import layout_puzzle, printed_box
from dotpuzzle.puzzle.template import load_template

W, H = 300, 480                      # a tall photo
CX, CY, AX, AY = 110, 140, 80, 30    # a wide ellipse in its upper left: a small subject


@pytest.fixture(scope="module")
def image():
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[:H, :W]
    img = np.empty((H, W, 3))
    img[:] = (0.82, 0.84, 0.74)
    img += rng.normal(0, 0.02, img.shape)
    img[((xx - CX) / AX) ** 2 + ((yy - CY) / AY) ** 2 <= 1] = (0.2, 0.3, 0.6)
    img[(abs(xx - 200) <= 40) & (abs(yy - 380) <= 40)] = (0.6, 0.2, 0.15)   # not the subject
    return np.clip(img, 0, 1)


@pytest.fixture(scope="module")
def photo(image):
    return dp.photo_from_array(image, path="tall.png")


@pytest.fixture(scope="module")
def mask():
    yy, xx = np.mgrid[:H, :W]
    return ((xx - CX) / AX) ** 2 + ((yy - CY) / AY) ** 2 <= 1


def to_photo(pz, xy):
    """The contract's map: px = (mm - x0) * width / (x1 - x0), likewise for y."""
    x0, y0, x1, y1 = pz.picture_mm
    return np.column_stack([(xy[:, 0] - x0) * W / (x1 - x0), (xy[:, 1] - y0) * H / (y1 - y0)])


def off_ellipse(p):
    """Photo-pixel distance to the ellipse's rim (sampled every 0.05 px or so)."""
    from scipy.spatial import cKDTree
    t = np.linspace(0, 2 * np.pi, 8000, endpoint=False)
    return cKDTree(np.column_stack([CX + AX * np.cos(t), CY + AY * np.sin(t)])).query(p)[0]


def inside(pts, box, eps=1e-6):
    x0, y0, x1, y1 = box
    pts = np.asarray(pts).reshape(-1, 2)
    return bool(np.all((pts[:, 0] >= x0 - eps) & (pts[:, 0] <= x1 + eps)
                       & (pts[:, 1] >= y0 - eps) & (pts[:, 1] <= y1 + eps)))


@pytest.fixture(scope="module")
def filled(photo, mask):
    return make(photo, dots=40, work_size=0, subject=mask)


def test_a_small_subject_fills_the_page_centred_and_turns_it(filled):
    _, pz = filled
    # the subject is wide in a tall photo: auto turns the page to landscape (the photo's
    # whole frame on the page, as before, kept it portrait at a quarter of the width)
    assert pz.layout.size_mm == (297.0, 210.0)
    assert pz.n_dots == 40 and pz.subject["mode"] == "mask"
    x0, y0, x1, y1 = pz.layout.picture
    lo, hi = pz.path_mm.min(axis=0), pz.path_mm.max(axis=0)
    # it fills the drawing area along its limiting side: the width, less a number's room and
    # the subject's margin each side (3% of the box's side: 0.94 of it)
    fill = (hi - lo) / np.array([x1 - x0, y1 - y0])
    assert fill[0] == pytest.approx(0.88, abs=0.04) and fill[0] > fill[1]
    # centred both ways: the subject's box exactly, the line within the 1-4 px its outline
    # moves inside the mask's (snapped onto the photo's edges)
    bx0, by0, bx1, by1 = np.array(pz.subject["bbox"], float) - 0.5     # pixel centres
    centre = to_photo(pz, np.array([[(x0 + x1) / 2, (y0 + y1) / 2]]))[0]
    np.testing.assert_allclose(centre, [(bx0 + bx1) / 2, (by0 + by1) / 2], atol=0.05)
    mm_px = pz.stats["scale_mm_per_px"]
    np.testing.assert_allclose((lo + hi) / 2, [(x0 + x1) / 2, (y0 + y1) / 2], atol=2 * mm_px)
    # the photo's frame reaches past the page (its right and bottom)
    px0, py0, px1, py1 = pz.picture_mm
    assert px1 > 297.0 and py1 > 210.0


def test_the_contract_maps_the_page_back_to_the_photo(filled):
    d, pz = filled
    # the dots and the line, mapped back by the contract's formula, lie on the ellipse's rim
    # (its outline snapped onto the photo's edges, which lie up to 5 px inside the mask's)
    assert off_ellipse(to_photo(pz, pz.dots)).max() <= 6.0
    assert np.percentile(off_ellipse(to_photo(pz, pz.path_mm)), 50) <= 3.0
    js = result_json(d, puzzle=pz)
    assert js["page"]["picture_mm"] == list(pz.picture_mm)


def test_everything_printed_lies_in_the_drawing_area(filled):
    from dotpuzzle.drawing.curves import flatten
    _, pz = filled
    area = pz.layout.picture                      # inside the printable area (the margins)
    (w, h), (ml, mt, mr, mb) = pz.layout.size_mm, pz.layout.margins_mm
    assert area[0] >= ml and area[1] >= mt and area[2] <= w - mr and area[3] <= h - mb
    assert inside(pz.dots, area) and inside(pz.labels[:, :2], area)
    assert inside(pz.labels[:, 2:], area) and inside(pz.path_mm, area)
    assert inside(flatten(pz.line_mm, 0.25), area)          # the key's faint smooth line
    for d in pz.details_mm:
        assert inside(d, area)


def test_the_printed_box_holds_the_line_and_the_photo_maps_exactly(image):
    from dotpuzzle.drawing.curves import flatten
    # the whole photo's line with a subject's box far smaller than it: the box grows to hold
    # it, and the page's map is the contract's, exactly (at a working size under the photo's)
    drawing = dp.trace(dp.photo_from_array(image, path="tall.png", work_size=240))
    line = drawing.line(2)
    tpl = load_template("classroom")
    box = (100.0, 120.0, 130.0, 160.0)
    detail = np.array([[10.0, 230.0], [30.0, 230.0], [30.0, 236.0], [10.0, 230.0]])  # work px
    pz = layout_puzzle(line, drawing.to_source, tpl, 30, source_size=(W, H), subject_box=box,
                       details=(detail,))
    src = drawing.to_source(line.points)
    assert inside(src, printed_box(box, line, drawing.to_source))
    assert inside(pz.details_mm[0], pz.layout.picture)          # a given detail past the box
    assert inside(flatten(pz.line_mm, 0.25), pz.layout.picture)
    from scipy.spatial import cKDTree
    gap, _ = cKDTree(src).query(to_photo(pz, pz.path_mm))
    assert gap.max() <= 1.0                       # the flattened curves, within a pixel
    # where the line starts, to a hundredth of a pixel (picture_mm is given to the micrometre)
    np.testing.assert_allclose(to_photo(pz, pz.path_mm[:1])[0], src[0], atol=0.01)
    assert inside(pz.path_mm, pz.layout.picture) and inside(pz.dots, pz.layout.picture)


def test_the_whole_photo_keeps_its_whole_frame_on_the_page(photo):
    # all: the photo's whole frame prints (its line fitted as far as that allows), as before
    _, pz = make(photo, dots=30, work_size=0, subject="all")
    x0, y0, x1, y1 = pz.picture_mm
    pw, ph = pz.layout.size_mm
    assert 0 <= x0 < x1 <= pw and 0 <= y0 < y1 <= ph
    assert inside(pz.path_mm, pz.picture_mm) and inside(pz.path_mm, pz.layout.picture)


def test_a_given_orientation_is_kept_and_filled_across(photo, mask):
    _, pz = make(photo, dots=30, work_size=0, subject=mask, orientation="portrait")
    assert pz.layout.size_mm == (210.0, 297.0)
    x0, _, x1, _ = pz.layout.picture
    lo, hi = pz.path_mm.min(axis=0), pz.path_mm.max(axis=0)
    assert (hi - lo)[0] / (x1 - x0) == pytest.approx(0.86, abs=0.05)


def test_the_printed_part_is_the_subjects_box_and_none_for_the_whole_photo():
    from types import SimpleNamespace
    from dotpuzzle.puzzle.compose import _whole_photo, printed_subject
    from dotpuzzle.subject.find import find_subject
    half = SimpleNamespace(to_source=lambda xy: (np.asarray(xy) + 0.5) * 2.0 - 0.5)
    assert printed_subject(None, half) is None
    assert printed_subject(_whole_photo(40, 60), half) is None                  # all
    assert printed_subject(_whole_photo(40, 60, "no clear subject"), half) is None  # fallback
    m = np.zeros((40, 60), bool)
    m[10:20, 5:35] = True                      # pixels 5..34 x 10..19: their outer edges
    subject = find_subject(np.zeros((40, 60, 3), np.float32), "mask", mask=m)
    # at twice the working size: pixel edges 4.5 .. 34.5 -> 9.5 .. 69.5 (photo pixel centres)
    assert printed_subject(subject, half) == pytest.approx((9.5, 19.5, 69.5, 39.5))
