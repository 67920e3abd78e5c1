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


def _ring(cx, cy, r, n):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
    return np.vstack([p, p[:1]])


def test_contours_whose_jumps_take_too_much_of_the_walk_are_left_out():
    # an outline (a ring of radius 100) and six small rings 150 px away from it: walking
    # them all draws ~2 x 6 x 60 px of jumps against ~630 + 6 x 60 px of shape, so the walk
    # leaves out rings, the farthest first, until its jumps are within 9%, and keeps the
    # outline; two rings touching the outline cost no jump and stay
    from dotpuzzle.puzzle.compose import _walked
    from dotpuzzle.image.edges import Edges
    from dotpuzzle.timing import Timings
    near = [_ring(200 + 100 + 4, 200, 4, 16), _ring(200 - 100 - 4, 200, 4, 16)]
    far = [_ring(200 + 250 * np.cos(a), 200 + 250 * np.sin(a), 10, 24)
           for a in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
    segs = (_ring(200, 200, 100, 200),) + tuple(near) + tuple(far)
    edges = Edges(segments=segs, levels=np.ones(len(segs), int),
                  closed=np.ones(len(segs), bool), maps=np.zeros((1, 500, 500), bool),
                  shape=(500, 500))
    chosen, _, path = _walked(edges, Params(), (None, None), Timings(), share=0.09)
    st = path.stats
    assert st["auxiliary_length"] <= 0.09 * st["walk_length"]
    assert any(np.array_equal(s, segs[0]) for s in chosen.segments)       # the outline
    assert sum(any(np.array_equal(s, n) for s in chosen.segments) for n in near) == 2
    assert len(chosen.segments) < len(segs)
    # nothing to guard: everything stays
    same, _, _ = _walked(edges, Params(), (None, None), Timings(), share=np.inf)
    assert len(same.segments) == len(segs)


# -- the detail level with a subject --------------------------------------------------------

@pytest.fixture(scope="module")
def chelsea_subject(chelsea_drawing):
    from dotpuzzle.api import photo_subject
    return photo_subject(chelsea_drawing.photo, "auto")


@pytest.fixture(scope="module")
def astronaut():
    """A photo whose subject has inner contours of every level (at 640 px, for speed)."""
    import dotpuzzle as dp
    from conftest import SAMPLES
    from dotpuzzle.api import photo_subject
    drawing = dp.trace(dp.load_photo(SAMPLES / "astronaut.jpg", work_size=640))
    return drawing, photo_subject(drawing.photo, "auto")


def test_a_higher_level_draws_more_of_the_subjects_inner_detail(astronaut):
    from dotpuzzle.polyline import length
    from dotpuzzle.puzzle.layout import picture_scale
    from dotpuzzle.puzzle.template import load_template
    drawing, subject = astronaut
    edges, mask = drawing.edges, subject.mask
    x0, y0, x1, y1 = subject.bbox
    tol = Params().detail_tolerance_mm / picture_scale(load_template(None), (x1 - x0, y1 - y0))
    out = {lv: subject_contours(edges, mask, 150, tol, lv)[0] for lv in (1, 2, 3, None)}
    outline = mask_outline(mask, np.vstack(edges.segments))
    n = len(outline)
    inner = {}
    for lv, e in out.items():
        assert all(np.array_equal(a, b) for a, b in zip(e.segments[:n], outline))  # one outline
        assert np.all(e.levels[n:] <= (lv or 3))           # inner contours of the level or coarser
        inner[lv] = sum(length(s) for s in e.segments[n:])
    assert 0 < inner[1] < inner[2] < inner[3]              # 313 < 726 < 960 px at 640 px
    assert inner[3] == inner[None]                         # the top level draws what it did
    assert len(out[1].segments) < len(out[2].segments) < len(out[3].segments)
    # level 1: the top level's most significant inner contour of level 1 comes first
    top = [s for s, lv in zip(out[3].segments[n:], out[3].levels[n:]) if lv == 1]
    assert np.array_equal(out[1].segments[n], top[0])


def test_a_level_draws_its_share_of_the_top_levels_inner_contours():
    # a disc and six equal arcs of level 1 just inside its rim, their jumps lifted: the top
    # level (3 of 3) draws all six, level 2 four (2/3 of their dots), level 1 two, the most
    # significant first (the longer arcs); levels up to D chosen anew would draw six at each
    from dotpuzzle.image.edges import Edges
    yy, xx = np.mgrid[:400, :400]
    disc = np.hypot(xx - 200, yy - 200) <= 120
    arcs = []
    for i, a in enumerate(np.linspace(0, 2 * np.pi, 6, endpoint=False)):
        t = np.linspace(a, a + 0.5 + 0.01 * i, 40)            # later arcs a little longer
        arcs.append(np.column_stack([200 + 110 * np.cos(t), 200 + 110 * np.sin(t)]))
    segs = (_ring(200, 200, 121, 400),) + tuple(arcs)
    edges = Edges(segments=segs, levels=np.ones(len(segs), int), closed=np.zeros(len(segs), bool),
                  maps=np.zeros((3, 400, 400), bool), shape=(400, 400))
    drawn = {}
    for lv in (1, 2, 3):
        out, _ = subject_contours(edges, disc, 200, 2.0, lv, jump_share=np.inf)
        drawn[lv] = [next(i for i, a in enumerate(arcs) if np.array_equal(a, s))
                     for s in out.segments[1:]]
    assert drawn == {1: [5, 4], 2: [5, 4, 3, 2], 3: [5, 4, 3, 2, 1, 0]}


def test_a_lower_level_thins_the_top_levels_contours_as_drawn():
    # the six arcs again, the top level as walked lacking arc 4 (its jumps too long): a lower
    # level is thinned from what the top level drew, so arc 4 is drawn at none; thinned
    # before the walk, level 1 drew arcs 5 and 4, and the walk of level 3 drew 4 no more
    from dotpuzzle.image.edges import Edges
    yy, xx = np.mgrid[:400, :400]
    disc = np.hypot(xx - 200, yy - 200) <= 120
    arcs = []
    for i, a in enumerate(np.linspace(0, 2 * np.pi, 6, endpoint=False)):
        t = np.linspace(a, a + 0.5 + 0.01 * i, 40)
        arcs.append(np.column_stack([200 + 110 * np.cos(t), 200 + 110 * np.sin(t)]))
    segs = (_ring(200, 200, 121, 400),) + tuple(arcs)
    edges = Edges(segments=segs, levels=np.ones(len(segs), int), closed=np.zeros(len(segs), bool),
                  maps=np.zeros((3, 400, 400), bool), shape=(400, 400))
    full, _ = subject_contours(edges, disc, 200, 2.0, 3, jump_share=np.inf)
    keep = [not np.array_equal(s, arcs[4]) for s in full.segments]
    top = Edges(segments=tuple(s for s, k in zip(full.segments, keep) if k),
                levels=full.levels[keep], closed=full.closed[keep], maps=edges.maps,
                shape=edges.shape)
    drawn = {3: [next(i for i, a in enumerate(arcs) if np.array_equal(a, s))
                 for s in top.segments[1:]]}
    for lv in (1, 2):
        out, _ = subject_contours(edges, disc, 200, 2.0, lv, jump_share=np.inf, top=top)
        assert np.array_equal(out.segments[0], full.segments[0])      # the outline kept
        drawn[lv] = [next(i for i, a in enumerate(arcs) if np.array_equal(a, s))
                     for s in out.segments[1:]]
    assert drawn == {1: [5], 2: [5, 3, 2], 3: [5, 3, 2, 1, 0]}
    assert set(drawn[1]) <= set(drawn[2]) <= set(drawn[3])


def test_a_subjects_drawn_inner_contours_at_a_level_are_among_the_next_levels(astronaut):
    # after the walk and its jump guard (puzzle/compose.py), not only before it
    from dotpuzzle.polyline import length
    from dotpuzzle.puzzle.compose import subject_drawing
    from dotpuzzle.puzzle.template import load_template
    drawing, subject = astronaut
    outline = mask_outline(subject.mask, np.vstack(drawing.edges.segments))
    inner = {}
    for lv in (1, 2, 3):
        segs = subject_drawing(drawing, subject, 100, lv, load_template(None)).edges.segments
        inner[lv] = [s for s in segs if not any(len(s) == len(o) and np.array_equal(s, o)
                                                 for o in outline)]
    for lv in (1, 2):
        assert all(any(len(a) == len(b) and np.array_equal(a, b) for b in inner[lv + 1])
                   for a in inner[lv])
    assert 0 < sum(map(length, inner[1])) < sum(map(length, inner[2])) \
        < sum(map(length, inner[3]))


def test_a_subjects_puzzle_says_the_level_it_was_drawn_at(chelsea_drawing, chelsea_subject):
    # the level asked, else the template's (classroom 2, adult 3), in the puzzle and its JSON
    from dotpuzzle.api import make_puzzle, result_json
    for level, template, want in ((1, None, 1), (None, None, 2), (None, "adult", 3)):
        pz = make_puzzle(chelsea_drawing, level, difficulty="easy", template=template,
                         subject=chelsea_subject)
        assert pz.level == want and result_json(chelsea_drawing, puzzle=pz)["level"] == want


# -- found once: the outline and pieces of both levels' calls, on the mask's box -------------

def _blobs(seed, shape=(90, 120)):
    """A mask of a few discs and boxes, some cut by the frame, one with a hole."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    mask = np.zeros(shape, bool)
    for _ in range(3):
        cy, cx = rng.uniform(-10, shape[0] + 10), rng.uniform(-10, shape[1] + 10)
        mask |= np.hypot(yy - cy, xx - cx) <= rng.uniform(8, 30)
    y0, x0 = rng.integers(0, shape[0] - 20), rng.integers(0, shape[1] - 20)
    mask[y0:y0 + 18, x0:x0 + 18] = True
    mask[y0 + 6:y0 + 12, x0 + 6:x0 + 12] = False
    return mask


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("margin", [-1.0, 0.0, 0.5, 1.0, 1.5, 2.5, 3.6, 5.0, 7.2])
def test_the_inner_margin_on_the_masks_box_is_the_whole_photos(seed, margin):
    from scipy import ndimage as ndi
    from dotpuzzle.subject.contours import _inside
    mask = _blobs(seed)
    want = ndi.distance_transform_edt(mask) > margin
    assert np.array_equal(_inside(mask, margin), want)
    assert _inside(mask, margin).sum() < mask.sum() or margin < 1     # the margin bites
    for whole in (np.ones_like(mask), np.zeros_like(mask)):
        assert np.array_equal(_inside(whole, margin), ndi.distance_transform_edt(whole) > margin)
    # masks smaller than the margin: a corner's few pixels, one pixel, a thin line, a thin ring
    for box in ((slice(0, 2), slice(0, 3)), (slice(40, 41), slice(50, 51)),
                (slice(10, 11), slice(5, 100)), (slice(0, 90), slice(60, 62))):
        small = np.zeros_like(mask)
        small[box] = True
        assert np.array_equal(_inside(small, margin), ndi.distance_transform_edt(small) > margin)
    ring = np.zeros((9, 9), bool)
    ring[1:8, 1:8] = True
    ring[3:6, 3:6] = False
    assert np.array_equal(_inside(ring, margin), ndi.distance_transform_edt(ring) > margin)


@pytest.mark.parametrize("seed", range(8))
def test_the_outline_on_the_masks_box_is_the_whole_padded_masks(seed):
    from skimage.measure import find_contours
    mask = _blobs(seed)
    whole = [c[:, ::-1] - 1.0 for c in find_contours(np.pad(mask, 1).astype(np.uint8), 0.5)
             if len(c) >= 8]
    from dotpuzzle.subject import contours
    got = contours.mask_outline(mask, snap_px=0.0, min_share=0.0)
    # the rings as found, before the snap: the same points in the same order
    boxed = []
    orig = contours._snap_ring
    try:
        contours._snap_ring = lambda ring, tree, snap: boxed.append(ring) or ring
        contours.mask_outline(mask, snap_px=0.0, min_share=0.0)
    finally:
        contours._snap_ring = orig
    keep = [r for r in whole if contours.length(r) >= 24]
    assert len(boxed) == len(keep) == len(got) >= 1
    assert all(np.array_equal(a, b) for a, b in zip(boxed, keep))


def test_contour_parts_shared_by_calls_give_what_each_call_finds_anew(astronaut):
    from dotpuzzle.subject.contours import contour_parts
    drawing, subject = astronaut
    edges, mask = drawing.edges, subject.mask
    tol = 2.0
    parts = contour_parts(edges, mask, tol)
    top, _ = subject_contours(edges, mask, 150, tol)
    for lv in (1, 2, None):
        for above in (None, top):
            want = subject_contours(edges, mask, 150, tol, lv, details=3, top=above)
            got = subject_contours(edges, mask, 150, tol, lv, details=3, top=above, parts=parts)
            for a, b in ((want[0].segments, got[0].segments), (want[1], got[1])):
                assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
            assert np.array_equal(want[0].levels, got[0].levels)
    # the whole photo's pieces are of its level: parts of another level are refused
    every = np.ones(edges.shape, bool)
    one, three = contour_parts(edges, every, tol, 1), contour_parts(edges, every, tol, 3)
    assert len(one.pieces) < len(three.pieces)
    with pytest.raises(ValueError, match="contour parts"):
        subject_contours(edges, every, 150, tol, 3, parts=one)
    with pytest.raises(ValueError, match="contour parts"):
        subject_contours(edges, mask, 150, 2 * tol, parts=parts)      # another min_px


def _every_inner_piece(edges, mask, level, margin_px, min_px):
    """:func:`inner_pieces` segment by segment, the margin from the distance transform."""
    from scipy import ndimage as ndi
    from dotpuzzle.polyline import length
    inside = ndi.distance_transform_edt(mask) > margin_px
    h, w = inside.shape
    pieces, levels = [], []
    for seg, lv in zip(edges.segments, edges.levels):
        if lv > level:
            continue
        ins = inside[np.clip(np.rint(seg[:, 1]).astype(int), 0, h - 1),
                     np.clip(np.rint(seg[:, 0]).astype(int), 0, w - 1)]
        runs = np.flatnonzero(np.diff(np.concatenate([[0], ins.view(np.int8), [0]])))
        for a, b in zip(runs[::2], runs[1::2]):
            if b - a >= 2 and length(seg[a:b]) >= min_px:
                pieces.append(seg[a:b])
                levels.append(int(lv))
    return pieces, levels


@pytest.mark.parametrize("level,margin", [(1, 5.0), (2, 2.5), (3, 5.0), (3, 0.0)])
def test_inner_pieces_are_the_segment_by_segment_runs(astronaut, level, margin):
    from dotpuzzle.subject.contours import inner_pieces
    drawing, subject = astronaut
    got, got_levels = inner_pieces(drawing.edges, subject.mask, level, margin, 12.0)
    want, want_levels = _every_inner_piece(drawing.edges, subject.mask, level, margin, 12.0)
    assert len(got) == len(want) > 10
    assert all(np.array_equal(a, b) for a, b in zip(got, want))
    assert got_levels.tolist() == want_levels
