"""The model-backed subject stage: inference, the session, rect mode, the verdict, fallbacks."""
import hashlib
import sys

import numpy as np
import pytest
import skimage.data

from dotpuzzle.errors import UsageError
from dotpuzzle.params import ParameterError, Params
from dotpuzzle.subject import find, find_subject, model
from dotpuzzle.subject.mask import judge, judge_saliency, unsure_share
from dotpuzzle.subject.zoo import shipped_model

from test_subject import H, W, _background, _disc, _iou


@pytest.fixture(scope="module")
def chelsea():
    return skimage.data.chelsea().astype(np.float32) / 255


def _digest(mask):
    return hashlib.sha256(np.packbits(mask).tobytes()).hexdigest()[:16]


def test_saliency_of_a_real_photo(chelsea):
    """The cat (skimage's chelsea fills most of the frame) is salient, the corners are not."""
    sal = model.model_saliency(chelsea)
    assert sal.shape == chelsea.shape[:2] and sal.dtype == np.float32
    assert sal.min() == 0.0 and sal.max() == pytest.approx(1.0, abs=1e-3)
    s = find_subject(chelsea)
    assert s.method == "model:u2netp" and s.mode == "auto" and not s.fallback
    assert s.mask[100:200, 150:300].all()                       # the cat's face
    for corner in (s.mask[:30, :30], s.mask[:30, -30:], s.mask[-30:, :30], s.mask[-30:, -30:]):
        assert not corner.any()
    assert 0.4 < s.area_share < 0.8


def test_a_disc_on_texture_is_found_by_the_model():
    img = _background()
    disc = _disc(210, 140, 60)
    img[disc] = (0.95, 0.85, 0.3)
    s = find_subject(img)
    assert s.method == "model:u2netp" and not s.fallback
    assert _iou(s.mask, disc) > 0.9


def test_the_session_is_made_once():
    path = shipped_model().path
    assert model.session(path) is model.session(path)
    made = []
    real = model._session
    model._session = lambda *a: made.append(a) or real(*a)
    try:
        img = _background(1)
        find_subject(img)
        find_subject(img)
    finally:
        model._session = real
    assert made == []


def test_deterministic(chelsea):
    a, b = find_subject(chelsea), find_subject(chelsea)
    assert np.array_equal(a.mask, b.mask)


def test_rect_is_the_model_on_the_box():
    """Two discs; a box round one: the mask is that disc, inside the box, made by the model."""
    img = _background(2)
    left, right = _disc(110, 150, 50), _disc(300, 150, 50)
    img[left] = (0.9, 0.3, 0.25)
    img[right] = (0.95, 0.85, 0.3)
    box = (230, 80, 370, 220)
    s = find_subject(img, "rect", rect=box)
    assert s.mode == "rect" and s.method == "model:u2netp" and not s.fallback
    x0, y0, x1, y1 = s.bbox
    assert box[0] <= x0 and box[1] <= y0 and x1 <= box[2] and y1 <= box[3]
    assert _iou(s.mask, right) > 0.85 and not (s.mask & left).any()


def test_rect_on_chelsea_is_bounded(chelsea):
    """A box round the cat (as a user drags it: the cat is cut off on its right), the cat."""
    box = (0, 0, 380, 300)
    s = find_subject(chelsea, "rect", rect=box)
    inside = np.zeros(s.mask.shape, bool)
    inside[0:300, 0:380] = True
    assert s.mask.any() and not (s.mask & ~inside).any()
    assert s.mask[120:200, 160:300].mean() > 0.95                # the face, not a part of it


@pytest.mark.parametrize("kind", ["flat", "noise", "brick", "gravel"])
def test_no_subject_falls_back(kind):
    rng = np.random.default_rng(4)
    if kind == "flat":
        img = np.full((H, W, 3), 0.4, np.float32)
    elif kind == "noise":
        img = rng.uniform(0, 1, (H, W, 3)).astype(np.float32)
    else:
        g = getattr(skimage.data, kind)().astype(np.float32) / 255
        img = np.repeat(g[..., None], 3, -1)
    s = find_subject(img)
    assert s.fallback and s.mask.all() and s.method == "all"
    assert s.reason.startswith("no clear subject")


def test_a_long_subject_touching_the_frame_is_a_subject():
    """A jet across the photo: the extent rules call it a band of landscape, the model's
    confidence a subject."""
    sal = np.zeros((200, 300), np.float32)
    sal[80:120, :] = 1.0                                       # the fuselage, edge to edge
    sal[60:140, 120:160] = 1.0                                 # the wings
    mask = sal >= 0.5
    assert "spans the photo" in judge(mask).reason
    v = judge_saliency(sal, mask, peak=0.99)
    assert v.clear and v.reason == ""


def test_verdict_rules_of_confidence():
    sal = np.zeros((100, 100), np.float32)
    sal[40:60, 40:60] = 1.0
    mask = sal >= 0.5
    assert judge_saliency(sal, mask, 0.99).clear
    assert "nothing stands out" in judge_saliency(sal, mask, 0.3).reason
    spread = sal.copy()
    spread[5:25, 5:25] = spread[75:95, 5:25] = spread[5:25, 75:95] = 1.0
    assert "scattered" in judge_saliency(spread, mask, 0.99).reason     # mask holds 25%
    unsure = sal.copy()
    unsure[70:77, :] = 0.21            # 700 px half-sure for 400 sure; the mask holds 73%
    assert "clearly" in judge_saliency(unsure, mask, 0.99).reason
    tiny = np.zeros((100, 100), bool)
    tiny[50:52, 50:52] = True
    assert "too small" in judge_saliency(tiny.astype(np.float32), tiny, 0.99).reason


def test_saliency_method_gives_the_old_masks(chelsea):
    """``method="saliency"`` is the classical stage, mask for mask as before the model (the
    digests were taken from main before this change)."""
    s = find_subject(chelsea, method="saliency")
    assert s.method == "saliency" and s.bbox == (134, 85, 345, 266)
    assert _digest(s.mask) == "b43cd8aca700c8e1"
    r = find_subject(chelsea, "rect", rect=(60, 20, 300, 290), method="saliency")
    assert r.method == "saliency" and _digest(r.mask) == "d550c97066a72b72"


def test_without_onnxruntime_the_classical_stage_runs(monkeypatch, capsys, chelsea):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)     # import raises ImportError
    monkeypatch.setattr(find, "_told", [])
    assert not model.available()
    s = find_subject(chelsea)
    t = find_subject(chelsea)
    err = capsys.readouterr().err
    assert s.method == t.method == "saliency" and _digest(s.mask) == "b43cd8aca700c8e1"
    assert err.count("\n") == 1 and "subject model cannot run here" in err and "Traceback" not in err


def test_method_and_params():
    with pytest.raises(UsageError) as e:
        find_subject(_background(), method="magic")
    assert e.value.param == "subject_method"
    assert Params().subject_method == "model"
    assert Params().replace_from_strings({"subject_method": "saliency"}).subject_method \
        == "saliency"
    with pytest.raises(ParameterError):
        Params().replace_from_strings({"subject_method": "grabcut"})


def test_methods_of_the_other_modes():
    img = _background()
    assert find_subject(img, "all").method == "all"
    m = np.zeros((H, W), bool)
    m[50:100, 50:100] = True
    assert find_subject(img, "mask", mask=m).method == "mask"


def test_subject_json_says_the_method(chelsea):
    import inspect

    from dotpuzzle.api import photo_subject
    from dotpuzzle.image.load import Photo
    from dotpuzzle.results import subject_json

    assert "model" in inspect.signature(photo_subject).parameters
    photo = Photo("chelsea.png", chelsea.shape[1], chelsea.shape[0], chelsea)
    out = subject_json(photo_subject(photo, "auto"), photo)
    assert out["method"] == "model:u2netp" and out["mode"] == "auto"
    out = subject_json(photo_subject(photo, "auto", method="saliency"), photo)
    assert out["method"] == "saliency"
    assert subject_json(None, photo)["method"] == "all"


def test_guided_filter_moves_an_edge_onto_the_guide():
    """A ramp centred 6 px off the guide's edge: the output steps where the guide does and
    crosses 0.5 nearer to it; a constant input stays constant (He et al. 2010: q = a I + b,
    a = 0 where p is flat)."""
    from dotpuzzle.subject.guided import guided_filter

    guide = np.zeros((40, 80, 3), np.float32)
    guide[:, 40:] = 1.0
    x = np.arange(80)
    p = np.tile(np.clip((x - 46 + 8) / 16, 0, 1), (40, 1)).astype(np.float32)
    q = guided_filter(guide, p, 8, 1e-3)
    assert np.all(q[:, 40] - q[:, 39] > 0.3) and np.all(p[:, 40] - p[:, 39] < 0.1)
    assert np.all(q[:, :40] < 0.05)
    cross_p, cross_q = (np.argmax(a[0] >= 0.5) for a in (p, q))
    assert cross_p == 46 and 40 <= cross_q <= 44
    flat = guided_filter(guide, np.full((40, 80), 0.3, np.float32), 8, 1e-3)
    assert np.allclose(flat, 0.3, atol=1e-4)


def _model_runs(monkeypatch):
    """The shapes of the images the model is run on from now, in order."""
    seen = []
    real = model.model_saliency

    def spy(image, *a, **k):
        seen.append(image.shape[:2])
        return real(image, *a, **k)
    monkeypatch.setattr(model, "model_saliency", spy)
    return seen


def _long_bar():
    img = _background(3)
    bar = np.zeros((H, W), bool)
    bar[130:170, 20:380] = True                     # a long subject, near the left side
    img[bar] = (0.95, 0.85, 0.3)
    return img, bar


def test_the_zoomed_passes_see_square_crops(monkeypatch):
    """auto's second pass and rect's second crop are squares round the box (the model's
    square input does not squash a long subject), edge pixels repeated where the square
    leaves the photo; rect's first crop is the box + RECT_MARGIN, in its own shape."""
    img, bar = _long_bar()
    seen = _model_runs(monkeypatch)
    monkeypatch.setattr(find, "SURE_UNSURE", -1.0)  # the bar is sure at once: zoom anyway
    s = find_subject(img)
    assert not s.fallback and _iou(s.mask, bar) > 0.8
    assert seen[0] == (H, W) and len(seen) == 2
    n = shipped_model().size                         # wider than the photo: padded, and
    assert seen[1] == (n, n) and W > n               # built at the model's size, not its own
    seen.clear()
    box = (10, 100, 390, 200)
    s = find_subject(img, "rect", rect=box)
    assert s.mask.any() and not s.fallback
    assert seen[0] == (100 + 2 * 20, W)             # the box + 20% each side, cut by the photo
    assert seen[1] == (n, n)                         # its long side + 5% each side (418 px)


def test_unsure_is_half_sure_over_sure_area():
    sal = np.zeros((10, 20), np.float32)
    sal[:5] = 1.0                                    # 100 sure pixels
    sal[5, :10] = 0.5                                # 10 at the threshold: sure, half-sure
    sal[6, :8] = 0.3                                 # 8 half-sure
    sal[7, :8] = 0.85                                # 8 sure, not half-sure
    sal[8, :8] = 0.15                                # neither
    assert unsure_share(sal) == pytest.approx(18 / 118)
    assert unsure_share(np.zeros((4, 4), np.float32)) == 0.0


def test_one_pass_where_the_first_is_sure(monkeypatch, chelsea):
    """A first pass the model is sure of (the disc on texture: half-sure area 0.04 of its
    sure area), its square smaller than the photo, is the mask: the model run once. Run
    twice: the long bar, as sure, whose square is wider than the photo, and chelsea, less
    sure (0.14), its mask the same as with the zoomed pass always run."""
    img = _background()
    disc = _disc(210, 140, 60)
    img[disc] = (0.95, 0.85, 0.3)
    seen = _model_runs(monkeypatch)
    s = find_subject(img)
    assert seen == [(H, W)] and not s.fallback and _iou(s.mask, disc) > 0.9
    sal, peak = model.model_saliency(img, shipped_model(), peak=True)
    assert unsure_share(sal) < find.SURE_UNSURE
    first = find.clean_mask(sal >= find.THRESHOLD)
    assert np.array_equal(s.mask, first) and judge_saliency(sal, first, peak).clear
    bar, _ = _long_bar()
    sal = model.model_saliency(bar, shipped_model())
    assert unsure_share(sal) < find.SURE_UNSURE
    seen.clear()
    assert not find_subject(bar).fallback and len(seen) == 2
    seen.clear()
    s = find_subject(chelsea)
    assert len(seen) == 2 and not s.fallback
    monkeypatch.setattr(find, "SURE_UNSURE", -1.0)
    assert np.array_equal(find_subject(chelsea).mask, s.mask)


@pytest.mark.parametrize("radius, runs", [(30, 1), (8, 2)])
def test_a_sure_first_pass_judged_unclear_is_zoomed_on(monkeypatch, radius, runs):
    """A first pass sure of a subject too small to be clear (a disc of radius 8: 0.17% of the
    photo) still gets its zoomed pass, which may save it; a larger one (radius 30) is not
    zoomed on. The model is a fake: 1 on the disc's colour, 0 elsewhere (sure everywhere)."""
    img = _background()
    img[_disc(210, 140, radius)] = (0.95, 0.85, 0.3)

    def fake(image, *a, peak=False, **k):
        sal = (np.abs(image - np.array([0.95, 0.85, 0.3], np.float32)).sum(-1) < 0.05)
        sal = sal.astype(np.float32)
        return (sal, 0.99) if peak else sal
    monkeypatch.setattr(model, "model_saliency", fake)
    seen = _model_runs(monkeypatch)
    s = find_subject(img)
    assert len(seen) == runs and s.fallback == (radius == 8)


def test_thread_counts_give_the_same_bytes(chelsea):
    """The session's threads (the cores, at most MAX_THREADS) leave the outputs as one
    thread's, bit for bit: the masks do not depend on the machine's cores."""
    import onnxruntime as ort
    m = shipped_model()
    x = model.model_input(chelsea, m)
    outs = []
    for n in (1, 2):
        o = ort.SessionOptions()
        o.intra_op_num_threads = n
        o.log_severity_level = 3
        sess = ort.InferenceSession(m.path, o, providers=["CPUExecutionProvider"])
        outs.append(sess.run(None, {sess.get_inputs()[0].name: x})[0])
    ours = model.session(m.path)
    outs.append(ours.run(None, {ours.get_inputs()[0].name: x})[0])
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])
    assert 1 <= model.threads() <= model.MAX_THREADS


@pytest.mark.parametrize("env, want", [("1", 1), ("64", model.MAX_THREADS)])
def test_session_threads_follow_the_kernels_thread_count(monkeypatch, env, want):
    # a batch worker that sets one thread (DOTPUZZLE_THREADS=1) gets one ORT thread too
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setenv("DOTPUZZLE_THREADS", env)
    monkeypatch.setattr(model, "free_cores", lambda: 8.0)
    assert model.threads() == want


@pytest.mark.parametrize("free, want", [(4.0, 2), (3.0, 2), (2.9, 1), (2.0, 1), (0.5, 1),
                                        (-7.0, 1)])
def test_session_threads_leave_a_busy_machine_one(monkeypatch, free, want):
    # half the free cores (the kernels beside it take the rest): a second thread only when
    # at least three are free
    monkeypatch.setenv("DOTPUZZLE_THREADS", "2")
    monkeypatch.setattr(model, "free_cores", lambda: free)
    assert model.threads(beside=True) == want


def test_the_session_is_made_once_when_two_threads_ask_at_once(monkeypatch):
    """make asks for the session early on a thread of its own while the subject's thread may
    ask too: one session, the second asker waiting for the first's."""
    import threading
    import time
    made = []

    def slow(path, n):
        made.append(path)
        time.sleep(0.05)
        return object()
    monkeypatch.setattr(model, "_session", slow)
    monkeypatch.setattr(model, "_SESSIONS", {})
    got = []
    ts = [threading.Thread(target=lambda: got.append(model.session("x.onnx")))
          for _ in range(3)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert made == ["x.onnx"] and len(got) == 3 and got[0] is got[1] is got[2]
