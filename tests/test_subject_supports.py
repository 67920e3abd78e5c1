"""Supports: a long thin part only the whole photo's pass holds, reaching the frame, goes."""
import numpy as np

from dotpuzzle.subject import find, find_subject, model
from dotpuzzle.subject.supports import drop_supports

from test_subject import H, W, _background, _disc, _iou

DISC = _disc(200, 120, 50)
BAR = np.zeros((H, W), bool)
BAR[160:172, 0:200] = True                  # a branch under the bird, out to the left edge


def _zoomed(mask):
    return mask.astype(np.float32)


def test_a_bar_reaching_the_frame_that_the_zoomed_pass_drops_goes():
    mask = DISC | BAR
    out = drop_supports(mask, mask, _zoomed(DISC))
    assert _iou(out, DISC) > 0.97
    assert not out[160:172, :120].any()                          # the bar is gone
    assert out[DISC].mean() > 0.99                               # the disc is whole


def test_a_bar_the_zoomed_pass_holds_stays():
    mask = DISC | BAR
    assert drop_supports(mask, mask, _zoomed(mask)) is mask


def test_thin_legs_inside_the_photo_stay():
    """Legs end in the picture: not a support, though the zoomed pass misses them."""
    legs = np.zeros((H, W), bool)
    legs[150:260, 180:186] = legs[150:260, 214:220] = True
    mask = DISC | legs
    assert drop_supports(mask, mask, _zoomed(DISC)) is mask


def test_a_bar_cut_short_but_run_to_the_frame_by_the_first_pass_goes():
    """The averaged mask's branch may stop short of the frame; the first pass carries it."""
    short = BAR.copy()
    short[:, :40] = False
    out = drop_supports(DISC | short, DISC | BAR, _zoomed(DISC))
    assert _iou(out, DISC) > 0.97
    assert drop_supports(DISC | short, DISC | short, _zoomed(DISC)).sum() == (DISC | short).sum()


def test_a_long_subject_is_its_own_body():
    """A jet across the photo: the opening keeps the fuselage, nothing is a support."""
    jet = np.zeros((H, W), bool)
    jet[130:170, :] = True
    jet[90:210, 180:220] = True
    assert drop_supports(jet, jet, np.zeros((H, W), np.float32)) is jet


def test_the_stage_drops_the_branch(monkeypatch):
    """Through find_subject: a model that sees the disc and its bar on the whole photo and
    only the disc once zoomed gives the disc; the verdict is the one before the drop."""
    img = _background(4)
    img[BAR] = (0.4, 0.25, 0.1)
    img[DISC] = (0.95, 0.85, 0.3)

    def fake(image, *a, peak=False, **k):
        whole = image.shape[:2] == (H, W)
        sal = np.abs(image - np.array([0.95, 0.85, 0.3], np.float32)).sum(-1) < 0.05
        if whole:
            sal |= np.abs(image - np.array([0.4, 0.25, 0.1], np.float32)).sum(-1) < 0.05
        sal = sal.astype(np.float32)
        return (sal, 0.99) if peak else sal
    monkeypatch.setattr(model, "model_saliency", fake)
    monkeypatch.setattr(find, "SURE_UNSURE", -1.0)      # a 0/1 saliency is sure: zoom anyway
    judged = []
    real_judge = find.judge_saliency
    monkeypatch.setattr(find, "judge_saliency",
                        lambda sal, mask, *a: judged.append(mask) or real_judge(sal, mask, *a))
    s = find_subject(img)
    assert not s.fallback and s.method == "model:u2netp"
    assert judged[-1][BAR].mean() > 0.9                  # judged with the branch still on
    assert _iou(s.mask, DISC) > 0.95
    monkeypatch.setattr(find, "drop_supports", lambda mask, first, zoomed: mask)
    assert _iou(find_subject(img).mask, DISC) < 0.85             # the branch without the rule


def test_a_flat_support_leaves_no_hair_behind():
    """The parts are found on a small copy: where a level bar's edge covers less than half a
    small pixel, its full-size rows once stayed as a line one or two pixels thick along it."""
    h, w = 1000, 1500
    mask = np.zeros((h, w), bool)
    mask[333:666, 375:750] = True
    body = mask.copy()
    mask[500:517, :375] = True
    out = drop_supports(mask, mask, body.astype(np.float32))
    assert not out[:, :370].any()
    assert out[body].mean() > 0.99
