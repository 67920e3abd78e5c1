"""The subject stage on synthetic photos: found, fallen back, bounded by a rectangle, given."""
import numpy as np
import pytest
from PIL import Image

from dotpuzzle.errors import InputError, UsageError
from dotpuzzle.subject import find_subject, load_mask, save_mask
from dotpuzzle.subject.mask import clean_mask, judge

H, W = 300, 400


def _background(seed=0):
    """A textured, green-brown background: blurred noise plus stripes."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:H, :W]
    noise = rng.normal(0, 1, (H // 10 + 1, W // 10 + 1))
    coarse = np.kron(noise, np.ones((10, 10)))[:H, :W]
    tex = 0.08 * coarse + 0.04 * np.sin(xx / 3.0) + 0.03 * rng.normal(0, 1, (H, W))
    base = np.array([0.35, 0.42, 0.25])
    return np.clip(base + tex[..., None] * np.array([1.0, 1.0, 0.6]), 0, 1).astype(np.float32)


def _disc(cx, cy, r):
    yy, xx = np.mgrid[:H, :W]
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_bright_disc_is_found():
    img = _background()
    disc = _disc(210, 140, 60)
    img[disc] = (0.95, 0.85, 0.3)
    s = find_subject(img)
    assert not s.fallback and s.mode == "auto" and s.reason == ""
    assert s.mask.shape == (H, W) and s.mask.dtype == bool
    assert _iou(s.mask, disc) > 0.9
    x0, y0, x1, y1 = s.bbox
    assert abs(x0 - 150) <= 4 and abs(x1 - 271) <= 4 and abs(y0 - 80) <= 4 and abs(y1 - 201) <= 4
    assert s.area_share == pytest.approx(s.mask.mean())


@pytest.mark.parametrize("kind", ["flat", "noise", "texture"])
def test_no_subject_falls_back(kind):
    rng = np.random.default_rng(3)
    if kind == "flat":
        img = np.full((H, W, 3), 0.6, np.float32)
    elif kind == "noise":
        img = rng.uniform(0, 1, (H, W, 3)).astype(np.float32)
    else:
        img = _background(5)
    s = find_subject(img)
    assert s.fallback and s.mask.all() and s.area_share == 1.0
    assert s.reason.startswith("no clear subject")
    assert s.bbox == (0, 0, W, H)


def test_rectangle_selects_the_object_inside_it():
    img = _background(1)
    left, right = _disc(100, 150, 45), _disc(300, 150, 45)
    img[left] = (0.9, 0.2, 0.2)
    img[right] = (0.2, 0.3, 0.9)
    rect = (30, 80, 175, 225)
    s = find_subject(img, "rect", rect=rect)
    assert s.mode == "rect" and not s.fallback
    assert _iou(s.mask, left) > 0.85
    assert not (s.mask & right).any()
    assert s.mask.sum() < 0.6 * (175 - 30) * (225 - 80)       # the disc, not the rectangle
    other = find_subject(img, "rect", rect=(230, 80, 375, 225))
    assert _iou(other.mask, right) > 0.85


def test_auto_is_deterministic():
    img = _background(2)
    img[_disc(180, 160, 50)] = (0.9, 0.9, 0.8)
    a, b = find_subject(img), find_subject(img.copy())
    assert np.array_equal(a.mask, b.mask)
    assert a.bbox == b.bbox and a.reason == b.reason


def test_all_and_given_mask():
    img = _background()
    s = find_subject(img, "all")
    assert s.mask.all() and not s.fallback and s.mode == "all"
    small = np.zeros((30, 40), bool)
    small[10:20, 5:15] = True
    s = find_subject(img, "mask", mask=small)
    assert s.mode == "mask" and s.mask.shape == (H, W)
    assert s.bbox == (50, 100, 150, 200)


def test_mask_png_of_another_size_is_scaled(tmp_path):
    im = np.zeros((60, 80), np.uint8)
    im[15:45, 20:60] = 255
    path = tmp_path / "m.png"
    Image.fromarray(im).save(path)
    m = load_mask(path, (H, W))
    expect = np.zeros((H, W), bool)
    expect[75:225, 100:300] = True
    assert m.shape == (H, W) and _iou(m, expect) > 0.97


def test_bad_mask_files(tmp_path):
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    black = tmp_path / "black.png"
    Image.fromarray(np.zeros((10, 10), np.uint8)).save(black)
    for path, words in ((tmp_path / "missing.png", "no such file"),
                        (text, "not a readable mask image"), (black, "all black"),
                        (tmp_path, "folder")):
        with pytest.raises(InputError) as e:
            load_mask(path, (H, W))
        assert str(e.value).startswith(f"{path}: ") and words in str(e.value)


def test_bad_arguments():
    img = _background()
    for kwargs in (dict(mode="some"), dict(mode="rect"), dict(mode="rect", rect=(10, 10, 5, 20)),
                   dict(mode="rect", rect=(0, 0, W + 1, H)), dict(mode="mask"),
                   dict(mode="mask", mask=np.zeros((5, 5)))):
        with pytest.raises(UsageError):
            find_subject(img, **kwargs)


def test_judgement_rules():
    m = np.zeros((100, 100), bool)
    m[40:42, 40:42] = True
    assert "too small" in judge(m).reason
    assert "too large" in judge(np.ones((100, 100), bool)).reason
    frame = np.zeros((100, 100), bool)
    frame[:, :30] = True
    assert "edge" in judge(frame).reason
    spots = np.zeros((100, 100), bool)
    for k in range(5):
        spots[10 + 18 * k:20 + 18 * k, 45:55] = True
    assert "scattered" in judge(spots).reason
    top = np.zeros((100, 100), bool)
    top[:20, 10:60] = True
    assert "top edge" in judge(top).reason
    band = np.zeros((100, 100), bool)
    band[40:60, :] = True
    assert "side to side" in judge(band).reason
    # a band thinner at one side than the other (cloud over a horizon): 7 of 100 rows there
    thin = np.zeros((100, 100), bool)
    thin[30:60, :50] = True
    thin[40:47, 50:] = True
    assert "side to side" in judge(thin).reason
    thin[40:45, 50:] = False                 # 2 rows: a subject that grazes the side
    assert "side to side" not in judge(thin).reason
    ok = np.zeros((100, 100), bool)
    ok[30:70, 25:75] = True
    assert judge(ok).clear and judge(ok).reason == ""
    bust = _disc(50, 45, 25)[:100, :100]
    bust[60:85, 40:60] = True                # the neck
    bust[85:, :] = True                      # shoulders along the bottom, cut by the frame
    assert judge(bust).clear


def test_clean_fills_small_holes_and_drops_islands():
    m = np.zeros((100, 100), bool)
    m[20:80, 20:80] = True
    m[50, 50] = False                  # a speck of a hole
    m[30:50, 30:50] = False            # a large hole (between legs) stays
    m[90:92, 5:7] = True               # an island
    out = clean_mask(m)
    assert out[50, 50] and not out[40, 40] and not out[90, 5]


def test_min_cut_is_the_least_energy_labelling():
    """The max-flow's cut against every labelling of small random graphs."""
    import itertools

    from dotpuzzle.subject.graphcut import min_cut

    rng = np.random.default_rng(7)
    for trial in range(60):
        n = int(rng.integers(1, 8))
        pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        pick = rng.permutation(len(pairs))[:int(rng.integers(0, len(pairs) + 1))]
        i = np.array([pairs[k][0] for k in pick], int)
        j = np.array([pairs[k][1] for k in pick], int)
        w = rng.integers(0, 6, len(i)).astype(float)
        cost_fg, cost_bg = rng.integers(0, 10, (2, n)).astype(float)
        if trial % 4 == 0:
            cost_fg[rng.integers(n)] = np.inf

        def energy(lab):
            return np.where(lab, np.minimum(cost_fg, 1e6), cost_bg).sum() + (
                w * (lab[i] != lab[j])).sum()

        best = min(energy(np.array(lab, bool)) for lab in itertools.product((0, 1), repeat=n))
        assert energy(min_cut(cost_fg, cost_bg, i, j, w)) == pytest.approx(best)


@pytest.mark.parametrize("shape", [(1, 1), (3, 500), (500, 3), (20, 30)])
def test_tiny_and_thin_images_fall_back_quietly(shape):
    import warnings

    rng = np.random.default_rng(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = find_subject(rng.uniform(0, 1, shape + (3,)))
    assert s.mask.shape == shape and s.fallback and s.mask.all()


def test_saved_mask_loads_back(tmp_path):
    m = _disc(200, 150, 80)
    save_mask(m, tmp_path / "subject.png", size=(800, 600))
    assert Image.open(tmp_path / "subject.png").size == (800, 600)
    assert _iou(load_mask(tmp_path / "subject.png", (H, W)), m) > 0.99


def test_max_flow_equals_scipy_on_a_grid():
    """Boykov-Kolmogorov's cut costs what scipy's maximum flow (Dinic) carries, on an
    8-connected grid like GrabCut's, and a graph built once cuts like a fresh one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import maximum_flow

    from dotpuzzle.subject import maxflow

    rng = np.random.default_rng(3)
    h, w = 30, 40
    n = h * w
    idx = np.arange(n).reshape(h, w)
    i = np.concatenate([idx[:, :-1].ravel(), idx[:-1].ravel(), idx[:-1, :-1].ravel()])
    j = np.concatenate([idx[:, 1:].ravel(), idx[1:].ravel(), idx[1:, 1:].ravel()])
    cap = rng.integers(0, 30, len(i))
    graph = maxflow.arcs(n, i, j, cap)
    for trial in range(3):
        t_src = rng.integers(0, 40, n) * (rng.random(n) < 0.5)
        t_snk = rng.integers(0, 40, n) * (rng.random(n) < 0.5)
        side = maxflow.min_cut_arcs(graph, t_src, t_snk)
        assert np.array_equal(side, maxflow.min_cut_nodes(n, i, j, cap, t_src, t_snk))
        value = t_src[~side].sum() + t_snk[side].sum() + cap[side[i] != side[j]].sum()
        s, t = n, n + 1
        rows = np.concatenate([i, j, np.full(n, s), np.arange(n)])
        cols = np.concatenate([j, i, np.arange(n), np.full(n, t)])
        caps = np.concatenate([cap, cap, t_src, t_snk]).astype(np.int32)
        flow = maximum_flow(coo_matrix((caps, (rows, cols)), shape=(n + 2, n + 2)).tocsr(), s, t)
        assert value == flow.flow_value


def _bust():
    """A head and shoulders standing on the bottom edge, on the textured background."""
    img = _background(4)
    body = _disc(200, 130, 55)
    body[200:, 110:290] = True
    img[body] = (0.85, 0.55, 0.45)
    return img, body


def test_saliency_of_a_subject_on_the_frame():
    """MB+'s backgroundness and manifold ranking each leave out the one side a subject
    touches (sum less the largest; the product over the four sides)."""
    from dotpuzzle.image.lab import rgb_to_lab_planes
    from dotpuzzle.subject import saliency
    from dotpuzzle.subject.superpixels import superpixels

    img, body = _bust()
    lab = np.moveaxis(rgb_to_lab_planes(img), 0, -1)
    bc = saliency.border_contrast(lab)
    regions = superpixels(lab, 300)
    mr = saliency.manifold_ranking(regions)[regions.labels]
    for s in (bc, mr):
        assert s.min() >= 0 and s.max() == pytest.approx(1.0)
        assert s[body].mean() > 0.5 > 3 * s[~body].mean()


def test_pixel_iterations_put_the_edge_on_the_photo():
    """From a blocky start (superpixels), the pixel iterations hug the subject inside the box
    they may change, and hold every pixel outside it."""
    from dotpuzzle.image.lab import rgb_to_lab_planes
    from dotpuzzle.subject import graphcut

    img = _background(6)
    disc = _disc(200, 150, 60)
    img[disc] = (0.9, 0.8, 0.25)
    lab = np.moveaxis(rgb_to_lab_planes(img), 0, -1)
    start = np.zeros((H, W), bool)
    start[80:225, 130:275] = True                   # the disc's box, 5 px too big
    start[5:15, 5:15] = True                        # a speck outside the box: held
    free = np.zeros((H, W), bool)
    free[60:240, 110:290] = True
    out = graphcut.grabcut_pixels(lab, start, graphcut.pixel_pairs(lab), free,
                                  prior=np.where(start, 0.7, 0.3))
    assert _iou(start[free], disc[free]) < 0.8 < 0.97 < _iou(out[free], disc[free])
    assert np.array_equal(out[~free], start[~free])


def test_a_small_subject_is_still_a_subject():
    """A subject of 1.4% of the photo (a coyote far off on snow) is kept; under 1% is not."""
    m = np.zeros((100, 100), bool)
    m[40:52, 40:52] = True
    assert judge(m).clear
    m[:] = False
    m[40:49, 40:49] = True
    assert "too small" in judge(m).reason


def test_the_zoomed_square_is_built_at_the_models_size_with_the_same_saliency(monkeypatch):
    """The zoomed pass's square round a box, much larger than the model's input and partly off
    the image (its edge pixels repeated): the model is given an image of its own input size
    (not the square at full resolution: gigabytes on a wide photo), and the saliency is the
    full-resolution square's, shrunk and grown as the model's input and output are."""
    from dotpuzzle.subject import find, model as learned
    from dotpuzzle.subject.zoo import SubjectModel

    rng = np.random.default_rng(3)
    image = rng.random((500, 900, 3)).astype(np.float32)
    image[:, 300:600] *= 0.3
    box, margin, n = (250, 60, 700, 490), 0.25, 64

    def fake(img, model, peak=False):        # box-shrunk to n, smoothed, grown back (bilinear)
        seen.append(img.shape[:2])
        x = learned.model_input(img, model)[0].mean(0)
        x = (x - x.min()) / (x.max() - x.min())
        return np.clip(np.asarray(Image.fromarray(x.astype(np.float32)).resize(
            (img.shape[1], img.shape[0]), Image.BILINEAR), np.float32), 0, 1)

    model = SubjectModel(name="fake", path="fake.onnx", size=n)
    monkeypatch.setattr(learned, "model_saliency", fake)
    seen = []
    got = find._square_saliency(image, box, margin, model)
    assert seen and max(seen[0]) <= n
    # the square at full resolution, as the pass was built before
    side = max(450 * 1.5, 430 * 1.5)
    sx0, sy0 = int(round(475 - side / 2)), int(round(275 - side / 2))
    sx1, sy1 = int(round(475 + side / 2)), int(round(275 + side / 2))
    sq = image[np.clip(np.arange(sy0, sy1), 0, 499)][:, np.clip(np.arange(sx0, sx1), 0, 899)]
    want = np.zeros((500, 900), np.float32)
    want[max(0, sy0):sy1, max(0, sx0):sx1] = fake(sq, model)[-min(0, sy0):500 - sy0,
                                                            -min(0, sx0):900 - sx0]
    assert got.shape == want.shape and np.abs(got - want).max() < 1e-4
    assert (got[:, :max(0, sx0)] == 0).all() and got[200:300, 400:500].max() > 0
