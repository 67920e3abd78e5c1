"""The whole photo's group of contours (subject/group.py): short jumps, exactly K dots."""
import numpy as np
import pytest

import dotpuzzle as dp
from dotpuzzle.api import make, result_json
from dotpuzzle.puzzle.layout import check_puzzle
from dotpuzzle.subject.group import grow_group

W, H = 480, 360


def _run(x0, y, n=50):
    return np.column_stack([np.arange(x0, x0 + n + 1, 1.0), np.full(n + 1, float(y))])


@pytest.fixture
def chain_and_strays():
    # three strays far apart ranked first, then a chain of five runs 2 px apart
    strays = [_run(0, 0, 60), _run(400, 300, 60), _run(0, 600, 60)]
    chain = [_run(300 + 52 * i, 100) for i in range(5)]
    pieces = strays + chain
    score = np.array([10, 9, 8, 5, 4, 3, 2, 1], float)
    return pieces, score, np.full(len(pieces), 2)


def test_the_group_is_the_chain_not_the_strays_ranked_first(chain_and_strays):
    pieces, score, costs = chain_and_strays
    chosen, share = grow_group(pieces, score, costs, 100, 0.05, least_px=200)
    assert sorted(chosen) == [3, 4, 5, 6, 7]          # the chain, whichever run seeded it
    assert share == 0.05                              # reached without relaxing
    # one seed only, the first stray: nothing near it, the share relaxed to reach the line
    alone, relaxed = grow_group(pieces, score, costs, 100, 0.05, least_px=200, seeds=1)
    assert alone[0] == 0 and relaxed > 0.05
    assert sum(len(pieces[i]) - 1 for i in alone) >= 200


def test_the_share_relaxes_only_as_far_as_the_line_needs(chain_and_strays):
    pieces, score, costs = chain_and_strays
    chosen, share = grow_group(pieces, score, costs, 100, 0.05, least_px=300)
    line = sum(len(pieces[i]) - 1 for i in chosen)
    assert line >= 300 and share > 0.05
    assert set(chosen) >= {3, 4, 5, 6, 7}             # the chain first, then a stray
    assert len(chosen) == 6                           # one stray is enough: no more
    # the dot budget holds whatever the line asks: four contours of two dots each
    few, _ = grow_group(pieces, score, costs, 8, 0.05, least_px=10_000)
    assert len(few) == 4


def test_no_contour_fits_the_budget():
    assert grow_group([_run(0, 0)], np.ones(1), np.array([5]), 4, 0.05) == ([], 0.05)


@pytest.fixture(scope="module")
def shapes():
    """A disc with two squares beside it on the left, two small discs far off on the right."""
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[:H, :W]
    img = np.empty((H, W, 3))
    img[:] = (0.85, 0.85, 0.8)
    img += rng.normal(0, 0.02, img.shape)
    for inside, colour in [
            ((xx - 110) ** 2 + (yy - 180) ** 2 <= 55 ** 2, (0.2, 0.25, 0.6)),
            ((abs(xx - 215) <= 35) & (abs(yy - 130) <= 35), (0.6, 0.2, 0.15)),
            ((abs(xx - 215) <= 35) & (abs(yy - 230) <= 35), (0.15, 0.5, 0.2)),
            ((xx - 410) ** 2 + (yy - 60) ** 2 <= 30 ** 2, (0.1, 0.1, 0.1)),
            ((xx - 420) ** 2 + (yy - 300) ** 2 <= 28 ** 2, (0.5, 0.1, 0.5))]:
        img[inside] = colour
    return dp.photo_from_array(np.clip(img, 0, 1), path="shapes.png")


@pytest.mark.parametrize("k", [20, 30])
def test_the_whole_photo_keeps_its_jumps_short_and_its_dots(shapes, k):
    # by rank alone (0.2.0) the line jumped between the two sides: 17% and 33% auxiliary
    d, pz = make(shapes, dots=k, work_size=0, subject="all")
    st = result_json(d, puzzle=pz)["stats"]
    assert pz.n_dots == k
    assert st["auxiliary_length"] / st["path_length"] <= 0.10
    assert st["fidelity_p95_mm"] <= 2.0
    # the line comes back to the disc it left for the squares: its last dot stops short of
    # its first (it lay on it), and no dot lies on a jump's chord
    checked = check_puzzle(pz)
    assert checked["min_dot_gap_mm"] >= 2 * pz.dot_radius_mm + 0.5
    assert checked["ambiguous"] == 0
    # the group is the left side's: the disc and its squares
    x0, _, x1, _ = pz.picture_mm
    assert np.all((pz.dots[:, 0] - x0) * W / (x1 - x0) < 300)
