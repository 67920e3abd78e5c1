"""Dots added where the line has room for them and their numbers (puzzle/room.py): every rule of
the dots and of the numbers kept, the numbers renumbered at their new widths, none in a jump."""
import numpy as np
import pytest

from dotpuzzle.polyline import resample
from dotpuzzle.puzzle import room
from dotpuzzle.puzzle.labels import (dot_radii, line_cover, merged_pairs, misattached,
                                     place_labels)
from dotpuzzle.puzzle.layout import _label_sizes, ambiguous_pairs
from dotpuzzle.drawing.fonts import register_fonts

R = 0.45                     # the adult template's dots
PT = 7.0
MARKER = 1.9 * R
GAP = 2 * R + 0.502          # the contract's least gap, as layout keeps it
CLEAR = R + 0.3
AREA = (0.0, 0.0, 200.0, 120.0)


def _sizes(n):
    return _label_sizes(n, PT)


def _radii(n):
    return dot_radii(n, R, {0: MARKER, n - 1: MARKER})


def _hairpin_then_straight(step=0.25):
    """A hairpin whose two runs lie 1.6 mm apart (no number has room between them), then a
    straight run of 120 mm."""
    pts = [(20.0, 60.0), (60.0, 60.0), (60.0, 61.6), (20.0, 61.6), (20.0, 90.0), (140.0, 90.0)]
    q, _ = resample(np.array(pts), step)
    return q


def _puzzle(q, idx):
    """The numbers of the dots q[idx] placed as the layout places them; those placed kept."""
    n = len(idx)
    boxes, placed, on_line = place_labels(q[idx], _sizes(n), R, AREA, q, 0.25,
                                          {0: MARKER, n - 1: MARKER}, 0)
    return boxes, placed, on_line


def _added(q, idx, want, bare=None):
    boxes, placed, on_line = _puzzle(q, idx)
    assert placed.all()
    return room.add_dots(q, idx, boxes, placed, want, _sizes, R, _radii, AREA, q, GAP,
                         MARKER + R + 0.502, CLEAR, bare, None, on_line), boxes


def _assert_reads(q, idx, boxes, placed, on_line):
    """Every rule the contract's checker counts, held."""
    xy = q[idx]
    assert np.all(np.diff(idx) > 0)
    assert placed.all()
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 2 * R + 0.5
    assert not ambiguous_pairs(xy, R)
    a, b = boxes[:, None], boxes[None]
    over = (a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2]) & (a[..., 1] < b[..., 3]) \
        & (b[..., 1] < a[..., 3])
    np.fill_diagonal(over, False)
    assert not over.any()
    cx = np.clip(xy[None, :, 0], boxes[:, None, 0], boxes[:, None, 2])
    cy = np.clip(xy[None, :, 1], boxes[:, None, 1], boxes[:, None, 3])
    assert ((cx - xy[None, :, 0]) ** 2 + (cy - xy[None, :, 1]) ** 2 >= (R + 0.2) ** 2).all()
    assert not misattached(boxes, xy).any()
    assert len(merged_pairs(boxes)) == 0
    # numbers off the line: the labels' own count, and the flags kept with them
    assert not (line_cover(boxes, q, 0.25) > 0).any() and not on_line.any()
    sizes = _sizes(len(idx))
    assert np.allclose(boxes[:, 2:] - boxes[:, :2], sizes)


@pytest.fixture(autouse=True, scope="module")
def fonts():
    register_fonts()


def test_dots_go_where_the_line_runs_alone_and_every_number_reads_as_its_own():
    q = _hairpin_then_straight()
    # dots every 2.5 mm along the hairpin, 30 mm apart on the straight run
    s = np.arange(len(q)) * 0.25
    hair = np.flatnonzero(s <= 81.6)[::10]
    straight = np.flatnonzero(s > 81.6 + 28.4)[::120]
    idx = np.unique(np.r_[hair, straight, len(q) - 1])
    (new, boxes, placed, jump, on_line), before = _added(q, idx, len(idx) + 12)
    assert len(new) == len(idx) + 12
    added = np.setdiff1d(new, idx)
    assert len(added) == 12 and set(idx) <= set(new)
    # the crowded hairpin has no room: every dot added lies on the lone runs
    assert (s[added] > 81.6).all()
    assert not jump.any()
    _assert_reads(q, new, boxes, placed, on_line)
    # the numbers placed stay where they were, but for the few a new dot moved
    kept = np.isin(new, idx)
    same = np.all(np.isclose(boxes[kept], before), axis=1)
    assert same.sum() >= len(idx) - 2 * 12


def test_numbers_renumbered_past_99_take_their_new_widths():
    # 97 dots 3 mm apart, then a free run to the 98th: five added before the last take the
    # numbers after them from 2 digits to 3 (99 -> 104), and the last stays boxed (bold)
    q, _ = resample(np.array([(10.0, 20.0), (190.0, 20.0), (190.0, 40.0), (10.0, 40.0),
                              (10.0, 60.0), (190.0, 60.0)]), 0.25)
    idx = np.r_[np.arange(0, 97 * 12, 12), len(q) - 1]
    assert len(idx) == 98
    (new, boxes, placed, jump, on_line), _ = _added(q, idx, 103)
    assert len(new) == 103
    _assert_reads(q, new, boxes, placed, on_line)


def test_no_dot_goes_inside_a_jump():
    q = _hairpin_then_straight()
    s = np.arange(len(q)) * 0.25
    idx = np.r_[0, np.flatnonzero(s > 120)[::160], len(q) - 1]
    idx = np.unique(idx)
    bare = (s > 0.0) & (s < 110.0)          # the whole hairpin a jump
    (new, boxes, placed, _, on_line), _ = _added(q, idx, len(idx) + 8, bare)
    assert len(new) == len(idx) + 8
    assert not bare[np.setdiff1d(new, idx)].any()
    _assert_reads(q, new, boxes, placed, on_line)


def test_dots_added_beside_a_tight_zigzag_keep_every_rule():
    # runs 1.6 mm apart: a number between two of them would sit nearer a dot of the other run
    # (misattached) or on the line; dots are added only on the outer runs and at the turns
    pts = [(10.0 + 30.0 * (i % 2), 20.0 + 1.6 * i) for i in range(12)]
    q, _ = resample(np.array(pts), 0.25)
    idx = np.r_[np.arange(0, len(q) - 60, 120), len(q) - 1]
    boxes, placed, on_line = _puzzle(q, idx)
    assert placed.all() and not on_line.any()
    new, boxes, placed, _, on_line = room.add_dots(
        q, idx, boxes, placed, len(idx) + 40, _sizes, R, _radii, AREA, q, GAP,
        MARKER + R + 0.502, CLEAR, None, None, on_line)
    assert len(idx) < len(new) < len(idx) + 40          # some room, not for forty
    _assert_reads(q, new, boxes, placed, on_line)


def test_a_number_on_the_line_is_placed_again_off_it():
    q, _ = resample(np.array([(10.0, 40.0), (150.0, 40.0)]), 0.25)
    idx = np.r_[np.arange(0, len(q) - 20, 40), len(q) - 1]
    boxes, placed, on_line = _puzzle(q, idx)
    assert placed.all() and not on_line.any()
    n = len(idx)
    w, h = _sizes(n)[5]
    x, y = q[idx[5]]
    boxes[5] = (x + 0.8, y - h / 2, x + 0.8 + w, y + h / 2)      # across the line, beside it
    on_line[5] = True
    assert line_cover(boxes[5:6], q, 0.25)[0] > 0
    boxes, placed, on_line = room.clear_numbers(q[idx], boxes, placed, on_line, _sizes(n), R,
                                                _radii(n), AREA, q)
    assert not on_line.any()
    _assert_reads(q, idx, boxes, placed, on_line)


def _every_segment(xy, clear):
    """(segment i, dot j) for every dot within ``clear`` of every segment, in order."""
    want = []
    for i in range(len(xy) - 1):
        a, ab = xy[i], xy[i + 1] - xy[i]
        t = np.clip(((xy - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
        dist = np.hypot(*(a + t[:, None] * ab - xy).T)
        dist[[i, i + 1]] = np.inf
        want += [(i, int(j)) for j in np.flatnonzero(dist < clear)]
    return want


@pytest.mark.parametrize("seed", [0, 1])
def test_ambiguous_pairs_against_every_segment(seed):
    """Only the segments a dot comes near are measured: the same (segment, dot) pairs, in
    the same order, as measuring every dot against every segment; repeated dots too."""
    rng = np.random.default_rng(seed)
    xy = np.round(np.cumsum(rng.normal(0, 1.2, (300, 2)), axis=0) * 2) / 2
    xy[[40, 41]] = xy[[10, 11]]
    want = _every_segment(xy, 0.5)
    assert ambiguous_pairs(xy, 0.5) == want and len(want) > 20
    assert ambiguous_pairs(xy[:2], 0.5) == [] and ambiguous_pairs(xy[:0], 0.5) == []


def test_ambiguous_pairs_finds_dots_just_inside_the_clearance_past_an_end():
    """Dots a hair inside the clearance of a segment, on its line past either end and
    square to it at an end: the farthest from its middle a dot can touch it (its half
    length and the clearance), found as measuring every segment finds them."""
    clear = 0.5
    rng = np.random.default_rng(5)
    # a path of long steps far apart, so that only the probes come near a segment
    path = np.column_stack([np.arange(12) * 9.0, 20 * (np.arange(12) % 2)])
    probes, touched = [], []
    for i in range(0, 11, 2):
        a, b = path[i], path[i + 1]
        u = (b - a) / np.hypot(*(b - a))
        n = np.array([-u[1], u[0]])
        inside = clear * (1 - rng.uniform(1e-3, 1e-2, 3))
        probes += [b + u * inside[0], a - u * inside[1], b + n * inside[2]]
        touched += [i] * 3
    # the probes after the path, each far from the next (their own segments cross nothing)
    probes = np.array(probes)
    xy = np.vstack([path, probes])
    want = _every_segment(xy, clear)
    assert ambiguous_pairs(xy, clear) == want
    assert {(i, len(path) + j) for j, i in enumerate(touched)} <= set(want)
