"""Puzzles that reveal their picture: the subject's contours, exactly K dots where the shape
turns, jumps, the solved key; on a synthetic photo whose answer is known."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

import dotpuzzle as dp
from dotpuzzle.api import make, result_json
from dotpuzzle.puzzle.layout import check_puzzle
from dotpuzzle.puzzle.page import instructions, strokes

W, H = 480, 360
CX, CY, R = 250, 180, 120
SQ = (205, 135, 245, 175)           # the "eye": x0, y0, x1, y1


@pytest.fixture(scope="module")
def photo():
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:H, :W]
    img = np.empty((H, W, 3))
    img[:] = (0.80, 0.85, 0.70)
    img += rng.normal(0, 0.02, img.shape)                      # a little texture
    disc = (xx - CX) ** 2 + (yy - CY) ** 2 <= R ** 2
    img[disc] = (0.55, 0.15, 0.12)
    eye = (xx >= SQ[0]) & (xx < SQ[2]) & (yy >= SQ[1]) & (yy < SQ[3])
    img[eye] = (0.95, 0.9, 0.3)
    return dp.photo_from_array(np.clip(img, 0, 1), path="disc.png")


def to_photo(puzzle, xy):
    x0, y0, x1, y1 = puzzle.picture_mm
    return np.column_stack([(xy[:, 0] - x0) * W / (x1 - x0), (xy[:, 1] - y0) * H / (y1 - y0)])


def off_shape(p):
    """Photo-pixel distance of each point to the disc's rim or the eye's border."""
    rim = abs(np.hypot(p[:, 0] - CX, p[:, 1] - CY) - R)
    dx = np.maximum(np.maximum(SQ[0] - p[:, 0], p[:, 0] - SQ[2]), 0)
    dy = np.maximum(np.maximum(SQ[1] - p[:, 1], p[:, 1] - SQ[3]), 0)
    inside = (dx == 0) & (dy == 0)
    border = np.where(inside, np.minimum.reduce([p[:, 0] - SQ[0], SQ[2] - p[:, 0],
                                                 p[:, 1] - SQ[1], SQ[3] - p[:, 1]]),
                      np.hypot(dx, dy))
    return np.minimum(rim, border)


@pytest.mark.parametrize("difficulty,k", [("easy", 30), ("medium", 75), ("hard", 150)])
def test_exactly_k_dots_on_the_subject(photo, difficulty, k):
    _, pz = make(photo, difficulty=difficulty, work_size=0)
    assert pz.n_dots == k
    assert pz.subject["mode"] == "auto" and not pz.subject["fallback"]
    x0, y0, x1, y1 = pz.subject["bbox"]
    assert abs(x0 - (CX - R)) <= 6 and abs(x1 - (CX + R)) <= 6
    assert abs(y0 - (CY - R)) <= 6 and abs(y1 - (CY + R)) <= 6
    # every dot lies on the picture's contours: none on the texture around it
    assert off_shape(to_photo(pz, pz.dots)).max() <= 6
    assert pz.stats["fidelity_p95_mm"] <= (4.0 if difficulty == "easy" else 2.0)
    # the page prints the subject's part of the photo (the contract's picture_mm may reach
    # past the page, and here does: the disc is half the photo's width, so its frame is twice
    # the page's drawing area across); the line lies in the photo and in the drawing area
    x0, y0, x1, y1 = pz.picture_mm
    pw, ph = pz.layout.size_mm
    assert x0 < 0 < pw < x1
    assert np.all(pz.path_mm >= [x0, y0]) and np.all(pz.path_mm <= [x1, y1])
    a0, b0, a1, b1 = pz.layout.picture
    assert np.all(pz.path_mm >= [a0, b0]) and np.all(pz.path_mm <= [a1, b1])


def test_the_eye_comes_with_enough_dots_and_jumps_lift(photo):
    _, few = make(photo, dots=12, work_size=0)
    inner = lambda pz: (off_shape(to_photo(pz, pz.dots))  # noqa: E731
                        [np.hypot(*(to_photo(pz, pz.dots) - [CX, CY]).T) < R - 30])
    assert len(inner(few)) == 0                               # the outline only
    _, many = make(photo, dots=60, work_size=0, jumps="lift")
    assert len(inner(many)) >= 4                               # the eye's corners
    assert many.lifted.sum() >= 1
    assert "Lift your pencil" in instructions(many)
    js = result_json(_, puzzle=many)
    assert sum(d.get("jump", False) for d in js["dots"]) == many.lifted.sum()
    # the key's bold strokes never run into a dot reached with the pencil lifted
    starts = {tuple(run[0]) for run in strokes(many)}
    for i in np.flatnonzero(many.lifted):
        assert tuple(many.dots[i]) in starts
    assert js["stats"]["auxiliary_length"] > 0


def test_all_is_the_whole_photo_and_json_says_so(photo):
    d, pz = make(photo, dots=40, work_size=0, subject="all")
    js = result_json(d, puzzle=pz)
    assert js["subject"] == {"mode": "all", "method": "all", "bbox": [0, 0, W, H],
                             "area_share": 1.0, "fallback": False}
    assert pz.n_dots == 40
    assert len(js["page"]["picture_mm"]) == 4


def test_a_rectangle_and_a_mask(photo, tmp_path):
    _, pz = make(photo, dots=30, work_size=0, subject=(CX - R - 20, CY - R - 20,
                                                      CX + R + 20, CY + R + 20))
    assert pz.subject["mode"] == "rect"
    assert off_shape(to_photo(pz, pz.dots)).max() <= 6
    from PIL import Image
    yy, xx = np.mgrid[:H // 2, :W // 2]
    m = ((xx - CX / 2) ** 2 + (yy - CY / 2) ** 2 <= (R / 2) ** 2).astype(np.uint8) * 255
    Image.fromarray(m).save(tmp_path / "m.png")                # half the photo's size
    _, pz = make(photo, dots=30, work_size=0, subject=str(tmp_path / "m.png"))
    assert pz.subject["mode"] == "mask"
    assert off_shape(to_photo(pz, pz.dots)).max() <= 6


def test_bad_subject_names_the_option(photo):
    with pytest.raises(dp.UsageError) as e:
        make(photo, subject="cat")
    assert e.value.param == "subject"
    with pytest.raises(dp.UsageError) as e:
        make(photo, subject="10,10,5,5")
    assert e.value.param == "subject"


def test_a_line_too_short_for_its_dots_gets_fewer_not_an_error(photo):
    # the disc and its eye carry a few hundred mm of line on the page: 1000 dots cannot lie
    # the contract's 2 radii + 0.5 mm apart on it, so the puzzle takes as many as fit, and
    # says how many it was asked
    _, pz = make(photo, dots=1000, work_size=0)
    assert pz.stats["dots_asked"] == 1000
    spacing = 2 * pz.dot_radius_mm + 0.5
    room = np.hypot(*np.diff(pz.path_mm, axis=0).T).sum() / spacing
    assert 0.6 * room <= pz.n_dots <= room + 1 < 1000
    near = cKDTree(pz.dots).query(pz.dots, k=2)[0][:, 1]    # any two dots, not only neighbours
    assert near.min() >= spacing - 1e-6
    assert check_puzzle(pz)["label_label_overlaps"] == 0


def test_dots_shrink_where_the_line_is_short_for_them_and_only_there(photo):
    # the classroom template's 0.9 mm dots: 2.3 mm apart, a few hundred mm of disc and eye
    # carry far fewer than 400 of them; smaller dots (never under the adult template's 0.45)
    # let more of the asked dots lie on the line, at the contract's spacing for their size
    from dotpuzzle.puzzle.layout import MIN_DOT_RADIUS_MM
    _, few = make(photo, dots=40, work_size=0)
    _, many = make(photo, dots=400, work_size=0)
    big = few.template.dot_radius_mm
    assert few.dot_radius_mm == big == 0.9
    assert MIN_DOT_RADIUS_MM <= many.dot_radius_mm < big
    length = np.hypot(*np.diff(many.path_mm, axis=0).T).sum()
    assert many.n_dots > length / (2 * big + 0.5)          # more than 0.9 mm dots could take
    spacing = 2 * many.dot_radius_mm + 0.5
    assert np.hypot(*np.diff(many.dots, axis=0).T).min() >= spacing - 1e-6
    assert check_puzzle(many)["label_label_overlaps"] == 0


def test_an_eye_too_small_for_the_dots_is_a_given_detail(photo, tmp_path):
    from dataclasses import replace as _replace
    from dotpuzzle.puzzle.page import svg_text
    from dotpuzzle.puzzle.template import load_template
    d, few = make(photo, dots=12, work_size=0)
    # the outline takes the 12 dots; the eye is printed as one thin closed line round it
    assert len(few.details_mm) == 1
    eye = to_photo(few, few.details_mm[0])
    assert off_shape(eye).max() <= 6
    assert np.all(np.hypot(*(eye - [CX, CY]).T) < R - 30)           # the eye's, not the rim's
    assert np.hypot(*(eye[0] - eye[-1])) <= 0.25 * np.hypot(*np.diff(eye, axis=0).T).sum()
    js = result_json(d, puzzle=few)
    assert len(js["details"]) == 1 and len(js["details"][0]) == len(few.details_mm[0])
    assert svg_text(few).count("<polyline") == 1
    # numbers keep off it
    x0, y0 = few.details_mm[0].min(axis=0)
    x1, y1 = few.details_mm[0].max(axis=0)
    for b in few.labels:
        assert b[2] < x0 or b[0] > x1 or b[3] < y0 or b[1] > y1
    # with dots enough and the pencil lifted for jumps the eye is drawn by dots, not given
    # (drawn, the jumps to it would be 17% of the line); a template can turn details off
    _, drawn = make(photo, dots=60, work_size=0)
    assert len(drawn.details_mm) == 1
    _, many = make(photo, dots=60, work_size=0, jumps="lift")
    assert many.details_mm == ()
    off = _replace(load_template("classroom"), given_details=0)
    _, none = make(photo, dots=12, work_size=0, template=off)
    assert none.details_mm == () and result_json(d, puzzle=none)["details"] == []


def test_expert_takes_fewer_dots_in_its_range_where_the_numbers_do_not_fit():
    from conftest import SAMPLES
    from dotpuzzle.puzzle.layout import fewest_dots
    assert fewest_dots("expert") == 300 and fewest_dots("easy") == 20
    assert fewest_dots(None, 120) == 120                       # asked for: exactly that
    # the classical stage's subject (the model's motorcycle carries its 450 dots clear)
    d, pz = make(SAMPLES / "motorcycle.jpg", difficulty="expert",
                 params=dp.Params(subject_method="saliency"))
    st = result_json(d, puzzle=pz)["stats"]
    # at 450 dots 12 numbers of the motorcycle's lie on the line even at 7 pt: fewer dots
    assert st["dots_asked"] == 450 and 300 <= pz.n_dots < 450
    assert pz.label_font_pt == 7.0
    on_line = round((1 - st["labels_clear_of_line"]) * pz.n_dots)
    assert st["labels_unplaced"] + on_line <= 0.02 * pz.n_dots


def test_an_auto_subject_too_small_for_its_dots_falls_back_only_when_that_does_better():
    from types import SimpleNamespace as NS
    from dotpuzzle.puzzle.compose import _fits, _outgrown
    from dotpuzzle.subject.find import Subject
    few = NS(n_dots=201, stats={"labels_unclear": 46, "dots_asked": 450})
    ok = NS(n_dots=300, stats={"labels_unclear": 3, "dots_asked": 450})
    assert _fits(ok, 300) > _fits(few, 300)
    auto = Subject(np.ones((4, 4), bool), (0, 0, 4, 4), 1.0, False, "", "auto")
    wider = _outgrown(auto, few, 300, (10, 20))
    assert wider.fallback and wider.mask.shape == (10, 20) and wider.mask.all()
    assert "450 dots" in wider.reason and "201" in wider.reason
    assert _outgrown(auto, ok, 300, (10, 20)) is None               # it fits: kept
    fewer = NS(n_dots=201, stats={"labels_unclear": 0, "dots_asked": 450})
    assert _outgrown(auto, fewer, 300, (10, 20)) is None            # fewer, clear: kept
    tiny = NS(n_dots=140, stats={"labels_unclear": 0, "dots_asked": 450})
    assert "140" in _outgrown(auto, tiny, 300, (10, 20)).reason     # under half: the photo
    rect = Subject(np.ones((4, 4), bool), (0, 0, 4, 4), 1.0, False, "", "rect")
    assert _outgrown(rect, few, 300, (10, 20)) is None              # the user's choice: kept


def test_more_jumps_than_dots_can_end_is_a_usage_error_and_no_fallback_breaks_on_it():
    # the whole of chelsea's photo at level 3, its contours by rank (the pencil lifted for the
    # jumps, so no group is grown), has some 160 jumps between its contours: their ends do not
    # all fit as dots 1.4 mm apart on the adult page at expert
    from conftest import SAMPLES
    from dotpuzzle.errors import UsageError
    with pytest.raises(UsageError) as e:
        make(SAMPLES / "chelsea.jpg", difficulty="expert", template="adult", subject="all",
             jumps="lift")
    assert e.value.param == "dots" and "jumps" in str(e.value)


def test_chelsea_at_expert_on_the_adult_page_keeps_the_range():
    # every number reads as its own (from 300 dots on, 1% may misread), and the dots whose
    # numbers found no room, dropped, are put back where the line has room (puzzle/room.py):
    # it was 299 dots of the whole photo and 248 of its subject, under the range's 300
    from conftest import SAMPLES
    # drawn jumps: a group of contours grown for short jumps (subject/group.py) has fewer
    _, pz = make(SAMPLES / "chelsea.jpg", difficulty="expert", template="adult", subject="all")
    assert 300 <= pz.n_dots <= 450
    # its numbers clear of the line too (55 of 299 were on it)
    assert pz.stats["labels_unclear"] <= 0.02 * pz.n_dots
    check = check_puzzle(pz)
    assert check["labels_misattached"] <= 3 and check["labels_merged"] <= 3
    # auto's subject is small for expert; it keeps its puzzle (this was an internal error
    # while the whole photo tried in its place could not be laid out), in the range
    _, pz = make(SAMPLES / "chelsea.jpg", difficulty="expert", template="adult")
    assert not pz.subject["fallback"] and 300 <= pz.n_dots <= 450
    assert pz.stats["labels_unclear"] <= 0.02 * pz.n_dots
    check = check_puzzle(pz)
    assert check["labels_misattached"] <= 3 and check["labels_merged"] <= 3
    assert check["label_label_overlaps"] == 0 and check["label_dot_overlaps"] == 0
