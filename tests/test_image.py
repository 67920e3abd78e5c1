import math
import os
import numpy as np
import pytest
from scipy import ndimage as ndi
from skimage.color import rgb2lab
from skimage.morphology import thin as skimage_thin

from dotpuzzle.image.bilateral import bilateral_separable
from dotpuzzle.image.classify import classify_by_maps, promote_long
from dotpuzzle.image.edges import detect_edges, level_sigmas
from dotpuzzle.image.fdog import edge_tangent_flow, fdog_edges, fdog_response
from dotpuzzle.image.lab import rgb_to_lab_planes
from dotpuzzle.params import Params
from dotpuzzle.image.thin import thin
from dotpuzzle.image.chains import prune_and_join, trace_chains
from dotpuzzle.polyline import length as chain_length


def test_level_sigmas_follow_the_paper():
    p = Params()
    assert [level_sigmas(p, i) for i in (1, 2, 3)] == [(7, 30), (4, 20), (1, 10)]


def test_bilateral_keeps_a_step_and_removes_noise():
    rng = np.random.default_rng(0)
    img = np.zeros((64, 96, 3), np.float32)
    img[:, 48:] = 60.0
    noisy = img + rng.normal(0, 3, img.shape).astype(np.float32)
    out = bilateral_separable(noisy, 3.0, 15.0, iterations=5)
    flat = (slice(None), slice(5, 40))
    assert out[flat].std() < noisy[flat].std() / 4          # noise removed
    step = out[:, 52:, 0].mean() - out[:, :44, 0].mean()
    assert step > 0.97 * 60                                 # the step kept
    # and sharp: within two pixels of the step the value is already 90% across
    assert out[:, 50, 0].mean() > 0.9 * 60 and out[:, 46, 0].mean() < 0.1 * 60


@pytest.mark.parametrize("mode,tau,sampling,flow", [("tanh", 0.35, "nearest", "nearest"),
                                                    ("tanh", 0.35, "bilinear", "nearest"),
                                                    ("tanh", 0.35, "bilinear", "subpixel"),
                                                    ("tanh", 0.35, "bilinear", "bilinear"),
                                                    ("minmax", 0.5, "bilinear", "nearest")])
def test_fdog_finds_the_rim_of_a_disk(disk, mode, tau, sampling, flow):
    img, d = disk
    light = img[..., 0] * 100
    tx, ty = edge_tangent_flow(light)
    edges, _ = fdog_edges(light, tx, ty, sigma_c=2.0, tau=tau, mode=mode, sampling=sampling,
                          flow_sampling=flow)
    assert edges.sum() > 2 * np.pi * 40                     # the whole rim, about
    off = np.abs(d[edges] - 40)
    assert np.percentile(off, 99) <= 1.5
    # it goes all round: every 10-degree sector has edge pixels
    yy, xx = np.nonzero(edges)
    ang = np.degrees(np.arctan2(yy - 63.5, xx - 63.5)) % 360
    assert len(np.unique((ang // 10).astype(int))) == 36


def _filtered_anew(light, tx, ty, sigma_c, sigma_m, rounds=3, **options):
    """Iterated FDoG the slow way: every round filters the pasted image whole (tau 0.5,
    rho 0.99); the last round's response."""
    img, ref = light, None
    for _ in range(rounds):
        ref = fdog_response(img, tx, ty, sigma_c, sigma_m, 0.99, **options)
        img = np.where(ref < math.atanh(0.5 - 1), np.float32(0), light)
    return ref


@pytest.mark.parametrize("sampling", ["bilinear", "nearest"])
def test_iterated_fdog_recomputes_only_near_changed_edges_with_the_same_bytes(sampling):
    # each round of fdog_edges computes the DoG again only in the tiles near the edges that
    # changed; the answer must be the one of filtering the pasted image anew every round
    rng = np.random.default_rng(3)
    light = (ndi.gaussian_filter(rng.random((90, 130)), 3) * 400).astype(np.float32)
    light[30:60, 40:90] -= 25                       # a dark block: edges far from the rest
    tx, ty = edge_tangent_flow(light)
    edges, hres = fdog_edges(light, tx, ty, sigma_c=1.5, tau=0.5, iterations=3,
                             sampling=sampling)
    ref = _filtered_anew(light, tx, ty, 1.5, 3.0, sampling=sampling)
    assert np.array_equal(hres, ref)
    assert np.array_equal(edges, ref < math.atanh(0.5 - 1))
    assert 0.01 < edges.mean() < 0.5                # edges to paste, and tiles left alone
    from dotpuzzle.image.fdog import changed_tiles
    tiles = changed_tiles(edges, 11)
    assert 0 < tiles.mean() < 1


@pytest.mark.parametrize("flow", ["nearest", "subpixel", "bilinear"])
@pytest.mark.parametrize("shape", [(90, 130), (5, 9)])
def test_iterated_fdog_integrates_again_only_where_the_dog_changed_with_the_same_bytes(
        flow, shape, monkeypatch):
    # rounds 2 and 3 integrate along the flow only at the pixels whose curve reads an F that
    # changed; the answer must be the one of integrating anew every round, bit for bit (the
    # tiny image: its arrays would lie close enough to turn vectorised division scalar)
    from dotpuzzle.image import fdog
    marked = []
    integrate = fdog._integrate

    def spy(f, steps, sigma_m, flow_sampling, sums=None, tiles=None):
        marked.append(None if tiles is None else tiles.mean())
        return integrate(f, steps, sigma_m, flow_sampling, sums, tiles)

    rng = np.random.default_rng(4)
    h, w = shape
    light = (ndi.gaussian_filter(rng.random(shape), 3) * 400).astype(np.float32)
    light[h // 3:2 * h // 3, w // 3:2 * w // 3] -= 25
    tx, ty = edge_tangent_flow(light)
    monkeypatch.setattr(fdog, "_integrate", spy)
    edges, hres = fdog_edges(light, tx, ty, sigma_m=2.0, tau=0.5, iterations=3,
                             flow_sampling=flow)
    monkeypatch.undo()
    ref = _filtered_anew(light, tx, ty, 1.0, 2.0, flow_sampling=flow)
    assert np.array_equal(hres, ref)
    assert np.array_equal(edges, ref < math.atanh(0.5 - 1))
    assert marked[0] is None and len(marked) == 3
    if shape == (90, 130):
        assert all(0 < m < 1 for m in marked[1:])      # some pixels integrated, some kept


def _oblique_step(degrees, dark, bright, shift=0.0, size=112):
    # a step of lightness blurred by 1 px, through the centre at `degrees` from the x axis
    from scipy.special import erf
    yy, xx = np.mgrid[:size, :size].astype(float)
    t = np.radians(degrees)
    d = (xx - size / 2) * -np.sin(t) + (yy - size / 2 - shift) * np.cos(t)
    return (dark + (bright - dark) * 0.5 * (1 + erf(d / np.sqrt(2)))).astype(np.float32)


def _peak(light, flow):
    p = Params()
    tx, ty = edge_tangent_flow(light, p.etf_radius, p.etf_iterations, p.etf_eta)
    h = fdog_response(light, tx, ty, p.sigma_c, p.sigma_m, p.rho, truncate=p.dog_truncate,
                      flow_sampling=flow)
    return -h[24:-24, 24:-24].min()                       # the response on the dark side


@pytest.mark.parametrize("dark,bright", [(20, 80), (60, 85), (74, 85)])
def test_subpixel_flow_keeps_an_oblique_edges_response(dark, bright):
    # nearest steps snap the flow curve to pixel centres, so along an edge 20-29 degrees off
    # an axis it drifts off the edge; sub-pixel steps stay on it. The axis-aligned edge, at
    # four sub-pixel places, is the reference. A faint edge (H near 0, the surround's offset
    # 1 - rho of L* nearly cancelling it) magnifies every loss.
    ratio = {}
    for flow in ("nearest", "subpixel", "bilinear"):
        ref = np.mean([_peak(_oblique_step(0, dark, bright, s), flow) for s in (0, .25, .5, .75)])
        ratio[flow] = min(_peak(_oblique_step(a, dark, bright), flow) / ref
                          for a in (20, 23, 26, 29))
    if bright - dark >= 25:
        assert ratio["bilinear"] > 0.95 and ratio["subpixel"] > 0.95      # within 5 %
        assert ratio["nearest"] < 0.93                                    # loses 7-11 %
    else:
        assert ratio["nearest"] < 0.6                                     # loses about half
        for flow in ("subpixel", "bilinear"):
            assert 1 - ratio[flow] < (1 - ratio["nearest"]) / 3


def test_flow_sampling_reaches_the_edge_stage(shapes_photo):
    near = detect_edges(shapes_photo.image, Params())
    for flow in ("subpixel", "bilinear"):
        sub = detect_edges(shapes_photo.image, Params(flow_sampling=flow))
        same = len(near.segments) == len(sub.segments) and all(
            np.array_equal(a, b) for a, b in zip(near.segments, sub.segments))
        assert len(sub.segments) and not same


def test_thinning_gives_scikit_images_pixels(disk):
    rng = np.random.default_rng(3)
    maps = [rng.random(rng.integers(1, 48, 2)) < rng.uniform(0.05, 0.95) for _ in range(150)]
    img, _ = disk
    light = img[..., 0] * 100
    tx, ty = edge_tangent_flow(light)
    maps.append(fdog_edges(light, tx, ty)[0])               # thick FDoG lines
    maps += [np.ones((9, 13), bool), np.zeros((4, 4), bool), np.ones((1, 7), bool)]
    for m in maps:
        assert np.array_equal(thin(m), skimage_thin(m))


def test_lab_planes_agree_with_scikit_image():
    rng = np.random.default_rng(4)
    rgb = rng.random((64, 80, 3)).astype(np.float32)
    rgb[0, :8] = [[0, 0, 0], [1, 1, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0],
                  [0.04, 0.04, 0.04], [0.5, 0.5, 0.5]]          # corners and the curve's knee
    ref = np.moveaxis(rgb2lab(rgb), 2, 0)
    assert np.abs(rgb_to_lab_planes(rgb) - ref).max() < 1e-3
    assert np.allclose(rgb_to_lab_planes(rgb, 2.55), 2.55 * rgb_to_lab_planes(rgb), atol=1e-4)


def test_thinning_and_tracing_keep_every_pixel_in_order(disk):
    img, _ = disk
    light = img[..., 0] * 100
    tx, ty = edge_tangent_flow(light)
    edges, _ = fdog_edges(light, tx, ty)
    skel = thin(edges)
    # one pixel wide: no 2x2 block is full
    s = skel.astype(int)
    assert not np.any(s[:-1, :-1] + s[1:, :-1] + s[:-1, 1:] + s[1:, 1:] == 4)
    chains, closed = trace_chains(skel)
    covered = np.zeros_like(skel)
    for c in chains:
        covered[c[:, 1], c[:, 0]] = True
        step = np.abs(np.diff(c, axis=0)).max(axis=1)
        assert np.all(step == 1)                              # 8-neighbours, in order
    assert np.array_equal(covered, skel)
    assert closed.any()                                       # the rim is a closed loop


def test_tracing_a_cross_gives_four_arms():
    skel = np.zeros((21, 21), bool)
    skel[10, 2:19] = True
    skel[2:19, 10] = True
    chains, closed = trace_chains(skel)
    assert not closed.any()
    assert sorted(len(c) for c in chains) == [9, 9, 9, 9]     # each arm ends at the centre
    assert all((10, 10) in {tuple(c[0]), tuple(c[-1])} for c in chains)


def test_spurs_are_pruned_and_arms_rejoined():
    skel = np.zeros((30, 40), bool)
    skel[15, 2:38] = True
    skel[12:15, 20] = True                                    # a 3 px spur
    chains, closed = trace_chains(skel)
    assert len(chains) == 3
    chains, closed = prune_and_join(chains, closed, min_length=5)
    assert len(chains) == 1 and chain_length(chains[0]) == 35


def test_classification_by_maps_and_tolerance():
    seg = np.array([[x, 10] for x in range(5, 25)])
    m1 = np.zeros((20, 30), bool)
    m1[11, 5:25] = True                                       # one pixel off
    m2 = np.ones((20, 30), bool)
    assert classify_by_maps([seg], [m1, m2], 0.8, tolerance=1)[0] == 1
    assert classify_by_maps([seg], [m1, m2], 0.8, tolerance=0)[0] == 2
    m1[11, 5:11] = False                                      # 75% covered: not enough
    assert classify_by_maps([seg], [m1, m2], 0.8, tolerance=1)[0] == 2


def test_length_rule_moves_exactly_the_long_ones():
    lengths = np.array([10, 10, 10, 10, 50, 12, 100, 11], float)
    levels = np.array([3, 3, 3, 3, 3, 2, 2, 2])
    out = promote_long(lengths, levels, 3)
    l3 = lengths[levels == 3]
    eta3 = l3.mean() + l3.std()
    assert eta3 < 50 and np.all(out[[0, 1, 2, 3]] == 3) and out[4] == 2
    l2 = np.array([50, 12, 100, 11])                          # L_2 after the promotion
    eta2 = l2.mean() + l2.std()
    assert 50 < eta2 < 100
    assert out[6] == 1 and out[4] == 2 and out[5] == 2 and out[7] == 2


def test_strong_contour_is_level_one_and_faint_one_finest(shapes_photo):
    e = detect_edges(shapes_photo.image)
    assert len(e.segments) > 0
    n = e.n_levels
    bar, disk = [], []
    for s, lv in zip(e.segments, e.levels):
        c = s.mean(axis=0)
        (bar if c[1] < 150 else disk).append((lv, len(s)))
    assert bar and disk
    # by length: the bar's contour is level 1 (a junction's few pixels aside), the disk's
    # no part of level 1 and some of level n
    bar_len = sum(k for _, k in bar)
    assert sum(k for lv, k in bar if lv == 1) >= 0.95 * bar_len
    assert all(lv != 1 for lv, _ in disk) and any(lv == n for lv, _ in disk)


def test_contrast_pruning_keeps_boundaries_and_drops_lines():
    from dotpuzzle.image.contrast import segment_contrast
    h, w = 160, 240
    img = np.zeros((h, w, 3), np.float32)
    img[:] = (0.3, 0.6, 0.3)
    yy, xx = np.mgrid[:h, :w]
    img[(yy - 80) ** 2 + (xx - 70) ** 2 < 45 ** 2] = (0.7, 0.1, 0.1)   # a red disk: a boundary
    img[40:120, 168:171] = (0.15, 0.3, 0.15)                          # a dark line: no boundary
    planes = rgb_to_lab_planes(img)
    across = np.stack([np.full(50, 25.0), np.arange(55, 105.0)], axis=1)  # on the disk's rim
    inside = across + [175, 0]                                            # on flat green
    red, green = planes[:, 80, 70], planes[:, 10, 10]
    c = segment_contrast([across, inside], planes, radius=8)
    assert c[0] == pytest.approx(np.linalg.norm(red - green), rel=1e-6) and c[1] == 0

    def near_line(e):
        return [s for s in e.segments if abs(s[:, 0].mean() - 169) < 3]
    paper = detect_edges(img, Params())
    pruned = detect_edges(img, Params(min_significance=22, min_kept_share=0))
    assert near_line(paper) and not near_line(pruned)
    rim = max((s for s in paper.segments if s[:, 0].mean() < 130), key=len)   # the disk's
    assert any(np.array_equal(rim, s) for s in pruned.segments)
    assert len(pruned.segments) == len(paper.segments) - len(near_line(paper))


def test_the_edge_stage_compiles_nothing_on_a_first_run(tmp_path):
    # its kernels are built with the package (Cython): a first run after an install never
    # imports numba, and two runs give the same bytes on every path of the FDoG
    import subprocess
    import sys
    code = """
import hashlib, sys, numpy as np
from dotpuzzle.image.edges import detect_edges
from dotpuzzle.image.bilateral import bilateral_planar
from dotpuzzle.image.fdog import edge_tangent_flow, fdog_edges
from dotpuzzle.image.lab import rgb_to_lab_planes
from dotpuzzle.image.thin import thin
from dotpuzzle.params import Params
rng = np.random.default_rng(0)
rgb = rng.random((96, 128, 3)).astype(np.float32)
e = detect_edges(rgb, Params())
f = bilateral_planar(rgb_to_lab_planes(rgb, 2.55), 4.0, 20.0, 2)
tx, ty = edge_tangent_flow(f[0])
m, h = fdog_edges(f[0], tx, ty)
h2 = fdog_edges(f[0], tx, ty, flow_sampling="bilinear", sampling="nearest")[1]
h3 = fdog_edges(f[0], tx, ty, flow_sampling="subpixel", mode="minmax")[1]
for a in (e.maps, f, tx, h, thin(m), h2, h3):
    print(hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest())
print("numba" in sys.modules)
"""
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout for _ in range(2)]
    assert runs[0] == runs[1] and runs[0].count("\n") == 8
    assert runs[0].splitlines()[-1] == "False"                 # numba never imported


def test_nan_in_the_kernels_inputs_reads_inside_the_image():
    # <int>NaN is INT_MIN: an unguarded clamp let it index far outside the buffer (a segfault,
    # hence a subprocess); every kernel clamps NaN to the image, and its output stays finite
    import subprocess
    import sys
    code = """
import numpy as np
from dotpuzzle.image.fdog import dog_across, dog_kernel, flow_samples
from dotpuzzle.image.lab import rgb_to_lab_planes
img = np.random.default_rng(0).random((64, 64)).astype(np.float32)
nan = np.full_like(img, np.nan)
tx = np.where(np.arange(64) % 2 == 0, nan, np.float32(0.6))
k = dog_kernel(1.0, 0.99)
outs = [dog_across(img, tx, nan, k, sampling=s) for s in ("bilinear", "nearest")]
idx = [flow_samples(tx, nan, reads=r)[0] for r in ("bilinear", "rounded")]
lab = rgb_to_lab_planes(np.dstack([nan, img, img]))
print(all(np.isfinite(o).all() for o in outs + [lab]),
      all(((i >= -1) & (i < img.size)).all() for i in idx))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-500:]
    assert run.stdout.split() == ["True", "True"]


def test_a_float_photo_with_nan_or_inf_loads_finite(tmp_path):
    from PIL import Image
    from dotpuzzle.image.load import load_photo, photo_from_array
    a = np.full((40, 60), 0.8, np.float32)
    a[10:20, 10:30] = np.nan
    a[25:30, 40:50] = np.inf
    a[30:35, 5:15] = -np.inf
    Image.fromarray(a, mode="F").save(tmp_path / "nan.tif")
    for photo in (load_photo(tmp_path / "nan.tif", work_size=0),
                  load_photo(tmp_path / "nan.tif", work_size=90), photo_from_array(a)):
        assert np.isfinite(photo.image).all()
        assert photo.image[2, 2, 0] == np.float32(0.8) and photo.image.min() == 0


@pytest.mark.parametrize("shape", [(1, 150), (150, 1)])
def test_one_row_or_column_images_read_only_their_own_pixels(shape):
    # each array is followed in memory by huge values: a read past its last pixel shows
    from dotpuzzle.image.fdog import _integrate, dog_across, dog_kernel, flow_samples

    def padded(a):
        buf = np.full(a.size + 64, 1e30, np.float32)
        buf[:a.size] = a.ravel()
        return buf[:a.size].reshape(a.shape)

    rng = np.random.default_rng(1)
    img = padded(rng.random(shape, np.float32) * 100)
    ang = rng.random(shape) * 2 * np.pi
    tx, ty = padded(np.cos(ang)), padded(np.sin(ang))
    k = dog_kernel(1.0, 0.99)
    bound = np.abs(k).sum() * 100
    for s in ("bilinear", "nearest"):
        runs = [dog_across(img, tx, ty, k, s) for _ in range(2)]
        assert np.array_equal(runs[0], runs[1]) and np.abs(runs[0]).max() <= bound
    for reads in ("bilinear", "rounded"):
        steps = flow_samples(tx, ty, reads=reads)
        runs = [_integrate(img, steps, 3.0, "bilinear" if reads == "bilinear" else "subpixel")[0]
                for _ in range(2)]
        # a weighted mean of values in [0, 100]
        assert np.array_equal(runs[0], runs[1]) and np.all((runs[0] >= 0) & (runs[0] <= 100))
    # bilinear reads with no neighbour are the pixel itself: as the image with its row or
    # column repeated
    two = tuple(2 if n == 1 else n for n in shape)
    wide = [np.ascontiguousarray(np.broadcast_to(a, two)) for a in (img, tx, ty)]
    assert np.array_equal(dog_across(img, tx, ty, k),
                          dog_across(*wide, k)[:shape[0], :shape[1]])
