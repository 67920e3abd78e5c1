"""The subject stage: speed, and quality against ground-truth masks; a contact sheet.

  python benchmarks/subject.py --images DIR [--truth DIR] [--out DIR] [--sheet FILE.jpg]
                               [--runs 5] [--set name=value ...]

- ``--images``: photos (``ID.jpg``/``.png``); each is loaded as ``make`` loads it (working size
  1024 px long side) and run through ``find_subject(mode="auto")``.
- ``--truth``: ground-truth masks ``ID.png`` (255 = subject); the photos with one are scored
  (IoU at the photo's size: mean, how many >= 0.5 and >= 0.7, and per half: alternate IDs,
  a tuning half and a held-out half); the others are only run.
- ``--out``: writes each mask as ``ID.png`` at the photo's size (a fallback writes none, which
  scorers read as the whole frame).
- ``--sheet``: a contact sheet, every photo with its mask's outline (red; a fallback gets the
  rejected candidate's outline in yellow and a yellow frame), thumbnails in a grid.
- ``--rect-margin M``: ``rect`` mode instead of ``auto`` on the photos with ground truth (the
  others are skipped), the rectangle being the true mask's box grown by M (a share of the
  photo's width and height, e.g. 0.05) on each side: what a user who drags a box gets.
- ``--runs``: timing runs per photo on the first five photos (median reported).
- ``--set``: a keyword of ``find_subject`` (method=model|saliency; the classical stage's size,
  segments, iterations, gamma, prior, pixel_iterations).
- ``--model NAME|FILE.onnx``: the model (as ``--subject-model`` takes it; default the shipped
  one), e.g. the official ``u2net.onnx`` in a folder of one's own.
- ``--refinements``: instead, on the photos with ground truth, the model's saliency and each
  way tried to put its outline on the photo's edges (thresholds, He et al.'s guided filter,
  GrabCut's pixel iterations with the saliency as prior, a flipped copy, the zoomed second
  pass): mean IoU, count >= 0.5 and boundary F, tune | held out | all.
- ``--supports``: instead, the same table for the evening's round (docs/subject.md,
  2026-12-24): the stage with and without its supports dropped, the rule without its frame
  condition, and the core's zoomed pass (the square round the opening's largest piece)
  instead of the stage's square pass (one more model run a photo).
- ``--one-pass``: instead, on every photo (the 40 with ground truth scored, all counted for
  fallbacks), the stage's two passes against rules that skip the zoomed pass: when the
  zoomed square's side is at least X of the photo's long side, or when the first pass is
  sure by :func:`judge_saliency`'s own figures (held, unsure), or both, or sure and the square
  under X (the stage's rule, ``SURE_UNSURE`` and ``SURE_SQUARE``; docs/subject.md, "One pass
  where the second adds nothing"): mean IoU, count >= 0.5, boundary F, fallbacks, skips.
  With ``--rect-margin M``, the same for ``rect`` on the true boxes: the rectangle's crop
  (grown by ``RECT_MARGIN``) alone against the stage's two crops averaged, when the box is
  near square or that crop's saliency is sure.
- ``--one-pass-time``: instead, the CPU time of ``model_mask`` (auto) on every photo with the
  stage's one-pass rule and without it (``SURE_UNSURE`` < 0), alternated in one process,
  ``--runs`` rounds: medians, totals, the photos that skip.
- ``--candidates``: instead, the study of docs/subject.md's third round on the photos with
  ground truth: several candidate masks per photo (today's cut; GrabCut seeded at 0.7 and 1.4
  x Otsu; GrabCut in the middle 90% and 70% rectangles, with and without the saliency prior;
  from each of the three most salient connected regions, in their box; a second subject with
  the first forbidden), each candidate's IoU per half and the oracle of choosing per photo,
  and, for each selection score computed from the photo alone (how much of the outline lies
  on strong edges, compactness, solidity, distance from the centre, colour separation of
  inside and outside, saliency contrast, area), the rule "take candidate X instead of
  today's when its score exceeds today's by t", t fitted on the tuning half and applied to
  the held-out half.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage as ndi
from skimage.morphology import convex_hull_image

from dotpuzzle.image.lab import rgb_to_lab_planes
from dotpuzzle.image.load import load_photo
from dotpuzzle.subject import find_subject, graphcut, subject_mask
from dotpuzzle.subject import find as find_mod, supports
from dotpuzzle.subject.find import (BOX_MARGIN, THRESHOLD, ZOOM_MARGIN, _box_around, _grown,
                                    _shrink, _square_saliency, _square_side, _threshold,
                                    model_mask, saliency_map)
from dotpuzzle.subject.mask import unsure_share
from dotpuzzle.subject.supports import drop_supports
from dotpuzzle.subject.zoo import resolve_model, shipped_model
from dotpuzzle.subject.guided import guided_filter
from dotpuzzle.subject.mask import Verdict, clean_mask, judge, judge_saliency, resize_mask
from dotpuzzle.subject.model import model_saliency
from dotpuzzle.subject.superpixels import superpixels

THUMB = 150          # the long side of a thumbnail, pixels


def _iou(a, b):
    return float((a & b).sum() / max((a | b).sum(), 1))


def _at(mask, size):
    return np.asarray(Image.fromarray(mask).resize(size, Image.NEAREST))


def _thumb(photo, subject, candidate, iou):
    h, w = subject.mask.shape
    scale = THUMB / max(h, w)
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    im = Image.fromarray((photo.image * 255 + 0.5).astype(np.uint8)).resize((tw, th), Image.BOX)
    arr = np.asarray(im).copy()
    mask = candidate if subject.fallback else subject.mask
    small = _at(mask.astype(np.uint8) * 255, (tw, th)) >= 128
    edge = small & ~ndi.binary_erosion(small, border_value=0)
    colour = (255, 220, 0) if subject.fallback else (255, 30, 30)
    arr[ndi.binary_dilation(edge)] = colour
    im = Image.fromarray(arr)
    draw = ImageDraw.Draw(im)
    label = Path(photo.path).stem + ("  F" if subject.fallback else "")
    if iou is not None:
        label += f"  {iou:.2f}"
    draw.rectangle((0, 0, 6 * len(label) + 4, 11), fill=(0, 0, 0))
    draw.text((2, 0), label, fill=(255, 255, 255))
    if subject.fallback:
        draw.rectangle((0, 0, tw - 1, th - 1), outline=(255, 220, 0), width=3)
    return im


def _sheet(thumbs, path, columns=10):
    rows = (len(thumbs) + columns - 1) // columns
    cell = THUMB + 4
    sheet = Image.new("RGB", (columns * cell, rows * cell), (255, 255, 255))
    for k, t in enumerate(thumbs):
        x, y = (k % columns) * cell, (k // columns) * cell
        sheet.paste(t, (x + (cell - t.size[0]) // 2, y + (cell - t.size[1]) // 2))
    sheet.save(path, quality=82, optimize=True)


def _options(pairs):
    out = {}
    for p in pairs or []:
        k, v = p.split("=", 1)
        try:
            out[k] = float(v) if "." in v else int(v)
        except ValueError:
            out[k] = v              # method=saliency
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", required=True, type=Path)
    ap.add_argument("--truth", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--sheet", type=Path)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--set", action="append")
    ap.add_argument("--model", help="NAME or FILE.onnx, as --subject-model takes it")
    ap.add_argument("-v", action="store_true", help="one line a photo")
    ap.add_argument("--candidates", action="store_true", help="the candidate-selection study")
    ap.add_argument("--rect-margin", type=float, help="rect mode: the true box + this share")
    ap.add_argument("--supports", action="store_true",
                    help="the supports study (IoU and boundary F per candidate)")
    ap.add_argument("--refinements", action="store_true",
                    help="the model's refinements study (IoU and boundary F per candidate)")
    ap.add_argument("--one-pass", action="store_true",
                    help="the one-pass study: rules that skip the zoomed pass")
    ap.add_argument("--one-pass-time", action="store_true",
                    help="the model stage's CPU with and without the one-pass rule")
    args = ap.parse_args(argv)
    opts = _options(args.set)
    if args.model:
        opts["model"] = resolve_model(args.model)
    photos = sorted(p for p in args.images.iterdir() if p.suffix.lower() in (".jpg", ".png"))
    if args.candidates:
        return candidate_study(photos, args.truth)
    if args.refinements:
        return refinement_study(photos, args.truth)
    if args.supports:
        return refinement_study(photos, args.truth, supports_candidates)
    if args.one_pass and args.rect_margin is not None:
        return rect_one_pass_study(photos, args.truth, args.rect_margin)
    if args.one_pass:
        return one_pass_study(photos, args.truth)
    if args.one_pass_time:
        return one_pass_timing(photos, args.runs)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
    ious, fallbacks, thumbs, times = {}, [], [], []
    if args.rect_margin is not None:
        photos = [p for p in photos if args.truth and (args.truth / f"{p.stem}.png").exists()]
    for k, path in enumerate(photos):
        photo = load_photo(path)
        runs = args.runs if k < 5 else 1
        how = {"mode": "auto"}
        if args.rect_margin is not None:
            how = {"mode": "rect", "rect": _true_box(args.truth / f"{path.stem}.png",
                                                     photo, args.rect_margin)}
        for _ in range(runs):
            t, c = time.perf_counter(), time.process_time()
            subject = find_subject(photo.image, **how, **opts)
            if k < 5:
                times.append((time.perf_counter() - t, time.process_time() - c))
        truth = args.truth / f"{path.stem}.png" if args.truth else None
        iou = None
        if truth is not None and truth.exists():
            gt = np.asarray(Image.open(truth).convert("L")) >= 128
            iou = ious[path.stem] = _iou(_at(subject.mask, gt.shape[::-1]), gt)
        if subject.fallback:
            fallbacks.append((path.stem, subject.reason))
        elif args.out:
            Image.fromarray(_at(subject.mask.astype(np.uint8) * 255, (photo.width, photo.height))
                            ).save(args.out / f"{path.stem}.png")
        if args.v:
            print(f"{path.stem}  share {subject.area_share:.2f}  "
                  f"{'IoU %.3f' % iou if iou is not None else '         '}  {subject.reason}")
        if args.sheet:
            candidate = _rejected(photo.image, opts) if subject.fallback else None
            thumbs.append(_thumb(photo, subject, candidate, iou))
    if args.sheet:
        _sheet(thumbs, args.sheet)
    wall, cpu = np.median(np.array(times), 0) * 1e3
    print(f"{len(photos)} photos; find_subject({how['mode']}) median {wall:.0f} ms wall, {cpu:.0f} ms CPU "
          f"(first 5 photos x {args.runs} runs, at the working size, 1024 px long side; "
          f"load average {os.getloadavg()[0]:.1f})")
    print(f"fallbacks: {len(fallbacks)} of {len(photos)}")
    for stem, reason in fallbacks:
        print(f"  {stem}: {reason}" + (f" (has ground truth)" if stem in ious else ""))
    if ious:
        v = np.array(list(ious.values()))
        worst = ", ".join(f"{s} {i:.2f}" for s, i in sorted(ious.items(), key=lambda t: t[1])[:6])
        print(f"ground truth: {len(v)} photos; mean IoU {v.mean():.3f}; IoU >= 0.5: "
              f"{(v >= 0.5).sum()}; >= 0.7: {(v >= 0.7).sum()}; worst: {worst}")
        print(_halves(ious))


def _rejected(image, opts):
    """The mask a fallback rejected: the model's, or the classical stage's."""
    if opts.get("method", "model") == "model":
        return model_mask(image, opts.get("model") or shipped_model())[0]
    return subject_mask(image, **{k: v for k, v in opts.items()
                                  if k not in ("method", "model")})[0]


def _true_box(truth, photo, margin):
    """The ground truth's bounding box grown by ``margin`` of the photo's size, in working
    pixels (as a user would drag it round the subject)."""
    gt = np.asarray(Image.open(truth).convert("L")) >= 128
    ys, xs = np.nonzero(gt)
    h, w = gt.shape
    box = (max(0, xs.min() - margin * w), max(0, ys.min() - margin * h),
           min(w, xs.max() + 1 + margin * w), min(h, ys.max() + 1 + margin * h))
    sx, sy = photo.image.shape[1] / w, photo.image.shape[0] / h
    return (box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy)


def _halves(ious):
    """Mean IoU and count >= 0.5 of the two halves, alternate IDs in sorted order: tune on
    the first, keep a change only when the second (held out) gains too (docs/subject.md)."""
    ids = sorted(ious)
    parts = []
    for name, half in (("tune", ids[0::2]), ("held out", ids[1::2])):
        v = np.array([ious[i] for i in half])
        parts.append(f"{name} {len(v)}: mean IoU {v.mean():.3f}, >= 0.5: {(v >= 0.5).sum()}")
    return "halves: " + "; ".join(parts)


# --- the candidate-selection study (docs/subject.md, third round) ---------------------------

SCORES = ("edge", "strong", "compact", "solid", "centre", "separation", "likelihood",
          "contrast", "area")


def _cut(lab, regions, pairs, init, prior, box=None):
    """GrabCut as ``subject_mask`` runs it: superpixels, then 2 iterations on pixels (of
    ``box``, where everything outside ``box`` is background; else of the cut's box + 20%)."""
    forbid = None if box is None else ~box
    cut = clean_mask(graphcut.grabcut(lab, init, regions.labels, pairs, prior=prior,
                                      forbid_fg=forbid, band=0))
    if not cut.any():
        return cut
    free = _box_around(cut, BOX_MARGIN) if box is None else box
    return clean_mask(graphcut.grabcut_pixels(lab, cut, pairs, free, prior=prior))


def candidates(lab, regions, pairs, sal):
    """The candidate masks of one photo at the stage's size, by name (empty ones left out)."""
    h, w = sal.shape
    t = _threshold(sal)
    out = {"today": _cut(lab, regions, pairs, sal > t, sal)}
    for f in (0.7, 1.4):
        out[f"otsu x{f}"] = _cut(lab, regions, pairs, sal > f * t, sal)
    for share in (0.9, 0.7):
        box = np.zeros((h, w), bool)
        my, mx = int((1 - share) / 2 * h), int((1 - share) / 2 * w)
        box[my:h - my, mx:w - mx] = True
        out[f"rect {share:.0%}"] = _cut(lab, regions, pairs, box, None, box)
        out[f"rect {share:.0%} + saliency"] = _cut(lab, regions, pairs, box, sal, box)
    pieces, n = ndi.label(sal > t, np.ones((3, 3), bool))
    order = np.argsort(-ndi.sum(sal, pieces, np.arange(1, n + 1)))[:3] if n else []
    for k, c in enumerate(order):
        piece = pieces == c + 1
        if piece.sum() >= 0.005 * h * w:
            out[f"salient region {k + 1}"] = _cut(lab, regions, pairs, piece, sal,
                                                  _box_around(piece, 0.25))
    if out["today"].any():
        # a second subject: today's forbidden, the saliency rescaled to what is left
        grown = ndi.binary_dilation(out["today"], iterations=3)
        rest = _threshold(sal[~grown])
        p = np.where(grown, 0.0, np.clip(0.5 * sal / max(rest, 1e-6), 0, 1))
        if ((sal > rest) & ~grown).sum() > 50:
            out["second subject"] = _cut(lab, regions, pairs, (sal > rest) & ~grown, p, ~grown)
    return {k: m for k, m in out.items() if m.any() and not m.all()}


def scores(sal, mask, gradient, colours, index):
    """The selection scores of one candidate, computed from the photo alone."""
    h, w = mask.shape
    edge = mask & ~ndi.binary_erosion(mask, border_value=1)
    edge[0] = edge[-1] = False                    # where the frame cuts it is no edge
    edge[:, 0] = edge[:, -1] = False
    g = gradient[edge] if edge.any() else np.zeros(1)
    fg = mask.ravel()
    cost_fg, cost_bg = graphcut._data_costs(colours, index, fg, None, None, 1.0)
    ratio = np.clip(cost_bg - cost_fg, -10, 10)
    ys, xs = np.nonzero(mask)
    return dict(edge=g.mean() / gradient.mean(),
                strong=(g > np.percentile(gradient, 75)).mean(),
                compact=4 * np.pi * mask.sum() / max(edge.sum(), 1) ** 2,
                solid=mask.sum() / convex_hull_image(mask).sum(),
                centre=-np.hypot(xs.mean() / w - 0.5, ys.mean() / h - 0.5),
                separation=0.5 * ((ratio[fg] > 0).mean() + (ratio[~fg] < 0).mean()),
                likelihood=0.5 * (ratio[fg].mean() - ratio[~fg].mean()),
                contrast=sal[mask].mean() - sal[~mask].mean(), area=mask.mean())


def _study_photo(path, truth):
    """Each candidate's IoU, whether it is clear, and its scores, for one photo."""
    photo = load_photo(path)
    gt = np.asarray(Image.open(truth).convert("L")) >= 128
    small = _shrink(photo.image, 320)
    lab = np.moveaxis(rgb_to_lab_planes(small), 0, -1)
    regions = superpixels(lab, 300)
    pairs = graphcut.pixel_pairs(lab)
    sal = saliency_map(lab, regions)
    smooth = np.stack([ndi.gaussian_filter(lab[..., c], 1.0) for c in range(3)], -1)
    gradient = np.sqrt(sum(ndi.sobel(smooth[..., c], a) ** 2 for c in range(3) for a in (0, 1)))
    colours, index = graphcut.palette(lab)
    out = {}
    for name, m in candidates(lab, regions, pairs, sal).items():
        out[name] = dict(iou=_iou(_at(resize_mask(m, photo.image.shape[:2]), gt.shape[::-1]),
                                  gt), clear=judge(m).clear,
                         **scores(sal, m, gradient, colours, index))
    return out, float(gt.mean())


def _chosen(rows, share, rule):
    """IoU of each photo under a rule (candidate name, score, margin), or today's."""
    v = []
    for stem, cands in rows.items():
        today = cands.get("today")
        if today is None or not today["clear"]:
            v.append(share[stem])                    # the fallback: the whole frame
            continue
        pick = today
        if rule is not None:
            name, score, margin = rule
            alt = cands.get(name)
            if alt is not None and alt["clear"] and alt[score] - today[score] > margin:
                pick = alt
        v.append(pick["iou"])
    return np.array(v)


def _oracle(rows, share, names):
    v = [max([c["iou"] for n, c in cands.items() if n in names and c["clear"]],
             default=share[stem]) for stem, cands in rows.items()]
    return np.array(v)


def candidate_study(photos, truth_dir):
    """Print the study: candidates, oracles, and each score's rule fitted on one half."""
    rows, share = {}, {}
    for path in photos:
        truth = truth_dir / f"{path.stem}.png"
        if truth.exists():
            rows[path.stem], share[path.stem] = _study_photo(path, truth)
    ids = sorted(rows)
    halves = {"tune": {i: rows[i] for i in ids[0::2]},
              "held out": {i: rows[i] for i in ids[1::2]}}
    fmt = lambda v: f"{v.mean():.3f}, {(v >= 0.5).sum():2d}"
    names = sorted({n for c in rows.values() for n in c}, key=lambda n: (n != "today", n))
    print("candidate: mean IoU, count >= 0.5 (tune | held out), a non-clear one as the frame")
    for n in names:
        parts = [fmt(_oracle(h, share, {n})) for h in halves.values()]
        print(f"  {n:26s} {' | '.join(parts)}")
    for label, pool in (("oracle today + rect 90%", {"today", "rect 90%"}), ("oracle all", names)):
        parts = [fmt(_oracle(h, share, set(pool))) for h in halves.values()]
        print(f"  {label:26s} {' | '.join(parts)}")
    print("rule 'X instead of today when score(X) - score(today) > t', t fitted on tune:")
    for name in names[1:]:
        for score in SCORES:
            grid = np.quantile([c[name][score] - c["today"][score] for c in rows.values()
                                if name in c and "today" in c] or [0.0], np.linspace(0, 1, 21))
            best = max(grid, key=lambda t: _chosen(halves["tune"], share, (name, score, t)).mean())
            tune, held = (_chosen(h, share, (name, score, best)) for h in halves.values())
            print(f"  {name:26s} {score:10s} t {best:+8.3f}: {fmt(tune)} | {fmt(held)}")


# --- the model's refinements (docs/subject.md, the model stage) -----------------------------

def _outline(m):
    return m & ~ndi.binary_erosion(m, border_value=0)


def boundary_f(m, gt, frac=0.01):
    """F-measure of the two outlines matched within ``frac`` of the diagonal (the measure of
    the shared tools' subject_iou.py, so that the figures compare)."""
    tol = frac * np.hypot(*gt.shape)
    a, b = _outline(m), _outline(gt)
    if not a.any() or not b.any():
        return 0.0
    p = (ndi.distance_transform_edt(~b)[a] <= tol).mean()
    r = (ndi.distance_transform_edt(~a)[b] <= tol).mean()
    return 0.0 if p + r == 0 else 2 * p * r / (p + r)


def _graphcut_refined(image, sal, size, gamma=10.0, lam=3.0):
    """GrabCut's pixel iterations at ``size`` px, the saliency as the prior (weight ``lam``),
    in the box of the thresholded mask + 20%."""
    small = _shrink(image, size)
    sh, sw = small.shape[:2]
    s = np.asarray(Image.fromarray(sal).resize((sw, sh), Image.BOX), np.float32)
    lab = np.moveaxis(rgb_to_lab_planes(small), 0, -1)
    init = clean_mask(s >= THRESHOLD)
    if not init.any():
        return resize_mask(init, sal.shape)
    cut = graphcut.grabcut_pixels(lab, init, graphcut.pixel_pairs(lab),
                                  _box_around(init, BOX_MARGIN), prior=s, gamma=gamma, lam=lam)
    return resize_mask(clean_mask(cut), sal.shape)


def _zoomed(image, sal):
    """The second pass of ``model_mask``: the saliency of the first mask's box + ZOOM_MARGIN."""
    first = clean_mask(sal >= THRESHOLD)
    z = np.zeros_like(sal)
    if first.any():
        h, w = sal.shape
        ys, xs = np.nonzero(first)
        ys, xs = _grown((xs.min(), ys.min(), xs.max() + 1, ys.max() + 1), ZOOM_MARGIN, h, w)
        z[ys, xs] = model_saliency(image[ys, xs])
    return (sal + z) / 2


def refinements(image):
    """The candidate masks of one photo, by name: the model's saliency and what was tried on
    it to put its outline on the photo's edges."""
    sal = model_saliency(image)
    flip = (sal + model_saliency(image[:, ::-1])[:, ::-1]) / 2
    zoom = _zoomed(image, sal)
    out = {"threshold 0.5, largest part, holes filled": ndi.binary_fill_holes(
               _largest(sal >= THRESHOLD)),
           "threshold 0.5, clean_mask": clean_mask(sal >= THRESHOLD)}
    for t in (0.4, 0.6):
        out[f"threshold {t}, clean_mask"] = clean_mask(sal >= t)
    for r, eps in ((4, 1e-3), (8, 1e-3), (8, 1e-2), (16, 1e-3)):
        out[f"guided filter r {r} eps {eps:g} at 1024 px"] = clean_mask(
            guided_filter(image, sal, r, eps) >= THRESHOLD)
    for size in (320, 512):
        out[f"graph cut at {size} px, prior weight 3, gamma 10"] = _graphcut_refined(
            image, sal, size)
    out["flipped copy averaged"] = clean_mask(flip >= THRESHOLD)
    out["zoomed second pass averaged (the stage)"] = clean_mask(zoom >= THRESHOLD)
    out["zoomed pass, then graph cut at 512 px"] = _graphcut_refined(image, zoom, 512)
    return out


def _largest(m):
    pieces, n = ndi.label(m, np.ones((3, 3), bool))
    if n == 0:
        return m
    sizes = np.bincount(pieces.ravel())
    sizes[0] = 0
    return pieces == sizes.argmax()


def supports_candidates(image):
    """The candidate masks of the supports study, by name (the stage's two passes, then the
    masks made from them)."""
    model = shipped_model()
    sal = model_saliency(image, model)
    first = clean_mask(sal >= THRESHOLD)
    if not first.any():
        return {}
    ys, xs = np.nonzero(first)
    zoomed = _square_saliency(image, (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1),
                              ZOOM_MARGIN, model)
    found = clean_mask((sal + zoomed) / 2 >= THRESHOLD)
    _, body, _, scale = supports.mask_body(first)
    ys, xs = np.nonzero(_largest(body))
    core = (xs.min() / scale, ys.min() / scale, (xs.max() + 1) / scale, (ys.max() + 1) / scale)
    cored = _square_saliency(image, core, ZOOM_MARGIN, model)
    return {"the stage before (whole photo + square + 15%)": found,
            "its supports dropped (the stage now)": drop_supports(found, first, zoomed),
            "supports dropped anywhere (no frame condition)": drop_supports(
                found, np.ones_like(first), zoomed),
            "the core's square pass instead of the square pass": clean_mask(
                (sal + cored) / 2 >= THRESHOLD)}


def refinement_study(photos, truth_dir, candidates=None):
    """Print mean IoU, count >= 0.5 and boundary F of each refinement (tune | held out | all),
    or of each of ``candidates(image)``'s masks."""
    candidates = candidates or refinements
    rows = {}
    for path in photos:
        truth = truth_dir / f"{path.stem}.png"
        if not truth.exists():
            continue
        gt = np.asarray(Image.open(truth).convert("L")) >= 128
        for name, m in candidates(load_photo(path).image).items():
            m = _at(m.astype(np.uint8) * 255, gt.shape[::-1]) >= 128
            rows.setdefault(name, {})[path.stem] = (_iou(m, gt), boundary_f(m, gt))
    for name, per in rows.items():
        ids = sorted(per)
        cells = []
        for part in (ids[0::2], ids[1::2], ids):
            v = np.array([per[i] for i in part])
            cells.append(f"{v[:, 0].mean():.3f}, {(v[:, 0] >= 0.5).sum()}, BF {v[:, 1].mean():.3f}")
        print(f"{name:48s} {' | '.join(cells)}")


# --- the one-pass study (docs/subject.md, "One pass where the second adds nothing") ---------

def _confidence(sal, mask):
    """:func:`judge_saliency`'s held share and unsure ratio of a pass."""
    held = float(sal[mask].sum() / max(float(sal.sum()), 1e-9))
    sure = max(float((sal >= THRESHOLD).mean()), 1e-9)
    return held, float(((sal > 0.2) & (sal < 0.8)).mean()) / sure


def _both_ways(image, model):
    """One photo's stage outcome with both passes and with the first only: each (mask,
    verdict), and the first pass's figures (square side, peak, held, unsure)."""
    sal, peak = model_saliency(image, model, peak=True)
    first = clean_mask(sal >= THRESHOLD)
    one = (first, judge_saliency(sal, first, peak, THRESHOLD))
    if not first.any():
        return one, one, {"side": 0.0, "peak": peak, "held": 0.0, "unsure": 9.0,
                          "clear": False}
    ys, xs = np.nonzero(first)
    box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    zoomed = _square_saliency(image, box, ZOOM_MARGIN, model)
    both = (sal + zoomed) / 2
    found = clean_mask(both >= THRESHOLD)
    two = (drop_supports(found, first, zoomed), judge_saliency(both, found, peak, THRESHOLD))
    held, unsure = _confidence(sal, first)
    side = _square_side(box, ZOOM_MARGIN) / max(sal.shape)
    return two, one, {"side": side, "peak": peak, "held": held, "unsure": unsure,
                      "clear": one[1].clear}


def _one_pass_rules():
    """The rules tried, by name: a test of the first pass's figures that skips the second
    (side: the zoomed square's over the photo's long side; held, unsure: judge_saliency's)."""
    rules = {"never (the stage before)": lambda f: False, "always": lambda f: True}
    for x in (0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1):
        rules[f"side >= {x:g}"] = lambda f, x=x: f["side"] >= x
    for u in (0.05, 0.08, 0.1, 0.12, 0.13, 0.14, 0.15, 0.2):
        rules[f"unsure <= {u:g}"] = lambda f, u=u: f["unsure"] <= u
    for h in (0.95, 0.97):
        rules[f"held >= {h:g}, unsure <= 0.2"] = lambda f, h=h: (f["held"] >= h
                                                                 and f["unsure"] <= 0.2)
    for x in (0.8, 0.9, 1.0):
        rules[f"side >= {x:g}, unsure <= 0.2"] = lambda f, x=x: (f["side"] >= x
                                                                 and f["unsure"] <= 0.2)
    for u in (0.1, 0.13, 0.15, 0.2):
        for x in (0.9, 1.0, 1.1):
            rules[f"unsure <= {u:g}, side < {x:g}"] = (
                lambda f, u=u, x=x: f["unsure"] <= u and f["side"] < x)
    rules["the stage: unsure <= SURE_UNSURE, side < SURE_SQUARE, the one pass clear"] = (
        lambda f: f["unsure"] <= find_mod.SURE_UNSURE and f["side"] < find_mod.SURE_SQUARE
        and f["clear"])
    return rules


def one_pass_study(photos, truth_dir):
    """Print, for each rule that skips the zoomed pass, the 40's mean IoU, count >= 0.5 and
    boundary F (a fallback scored as the whole frame, as ``subject_iou.py`` scores it), the
    photos that drop below 0.5, the fallbacks and skips of all ``photos``."""
    model = shipped_model()
    per, figures = {}, {}
    for path in photos:
        image = load_photo(path).image
        two, one, figures[path.stem] = _both_ways(image, model)
        truth = truth_dir / f"{path.stem}.png" if truth_dir else None
        gt = (np.asarray(Image.open(truth).convert("L")) >= 128
              if truth is not None and truth.exists() else None)
        per[path.stem] = [_scored(m, v, gt) for m, v in (two, one)]
        f = figures[path.stem]
        print(f"{path.stem}  side {f['side']:.2f}  peak {f['peak']:.2f}  held {f['held']:.3f}  "
              f"unsure {f['unsure']:.3f}  two {per[path.stem][0]}  one {per[path.stem][1]}",
              flush=True)
    base = {s: per[s][0] for s in per}
    scored_ids = sorted(s for s in per if base[s][1] is not None)
    for name, rule in _one_pass_rules().items():
        chosen = {s: per[s][1 if rule(figures[s]) else 0] for s in per}
        below = [s for s in scored_ids if chosen[s][1] < 0.5 <= base[s][1]]
        moved = sorted(s for s in per if chosen[s][0] != base[s][0])
        cells = []
        for part in (scored_ids[0::2], scored_ids[1::2], scored_ids) if scored_ids else ():
            v = np.array([chosen[s][1:] for s in part])
            cells.append(f"{v[:, 0].mean():.4f}, {(v[:, 0] >= 0.5).sum()}, BF {v[:, 1].mean():.4f}")
        print(f"{name:30s} skips {sum(rule(figures[s]) for s in per):3d}; {' | '.join(cells)}; "
              f"fallbacks {sum(not c[0] for c in chosen.values())}"
              + (f" (changed: {', '.join(moved)})" if moved else "")
              + (f"; below 0.5 now: {', '.join(below)}" if below else ""))


def _rect_both_ways(image, rect, model):
    """One photo's ``rect`` mask with both crops and with the rectangle's alone, and the
    figures of the rectangle's (its box's long side over its short, its unsure ratio)."""
    h, w = image.shape[:2]
    box = find_mod._check_rect(rect, w, h)
    grown = np.zeros((h, w), np.float32)
    ys, xs = _grown(box, find_mod.RECT_MARGIN, h, w)
    grown[ys, xs] = model_saliency(image[ys, xs], model)
    square = _square_saliency(image, box, find_mod.RECT_SQUARE_MARGIN, model)
    inside = np.zeros((h, w), bool)
    inside[box[1]:box[3], box[0]:box[2]] = True
    two = clean_mask(((grown + square) / 2 >= THRESHOLD) & inside)
    one = clean_mask((grown >= THRESHOLD) & inside)
    bw, bh = box[2] - box[0], box[3] - box[1]
    return two, one, {"aspect": max(bw, bh) / min(bw, bh),
                      "unsure": unsure_share(grown[ys, xs])}


def rect_one_pass_study(photos, truth_dir, margin):
    """Print, for rules that run only the rectangle's crop in ``rect`` (true boxes grown by
    ``margin``), the mean IoU, count >= 0.5 and boundary F (tune | held out | all)."""
    model = shipped_model()
    per, figures = {}, {}
    for path in photos:
        truth = truth_dir / f"{path.stem}.png"
        if not truth.exists():
            continue
        photo = load_photo(path)
        gt = np.asarray(Image.open(truth).convert("L")) >= 128
        two, one, figures[path.stem] = _rect_both_ways(
            photo.image, _true_box(truth, photo, margin), model)
        per[path.stem] = [_scored(m, Verdict(True, "", 0.0, 0.0, 1), gt) for m in (two, one)]
        f = figures[path.stem]
        print(f"{path.stem}  aspect {f['aspect']:.2f}  unsure {f['unsure']:.3f}  "
              f"two {per[path.stem][0][1:]}  one {per[path.stem][1][1:]}", flush=True)
    rules = {"never (the stage)": lambda f: False, "always": lambda f: True}
    for a in (1.1, 1.2, 1.3, 1.5):
        rules[f"aspect <= {a:g}"] = lambda f, a=a: f["aspect"] <= a
    for u in (0.05, 0.1, 0.15, 0.2):
        rules[f"unsure <= {u:g}"] = lambda f, u=u: f["unsure"] <= u
        rules[f"unsure <= {u:g}, aspect <= 1.3"] = (
            lambda f, u=u: f["unsure"] <= u and f["aspect"] <= 1.3)
    ids = sorted(per)
    for name, rule in rules.items():
        cells = []
        for part in (ids[0::2], ids[1::2], ids):
            v = np.array([per[s][1 if rule(figures[s]) else 0][1:] for s in part])
            cells.append(f"{v[:, 0].mean():.4f}, {(v[:, 0] >= 0.5).sum()}, BF {v[:, 1].mean():.4f}")
        print(f"{name:30s} skips {sum(rule(figures[s]) for s in ids):3d}; {' | '.join(cells)}")


def one_pass_timing(photos, rounds):
    """Print the CPU seconds of ``model_mask`` (auto) a photo with the one-pass rule and
    without, alternated photo by photo in this process (the median of ``rounds`` each)."""
    model = shipped_model()
    images = {p.stem: load_photo(p).image for p in photos}
    model_mask(next(iter(images.values())), model)              # the session made
    rule, real, runs = find_mod.SURE_UNSURE, find_mod.learned.model_saliency, []
    cpu, skipped = {"with": {}, "without": {}}, set()
    find_mod.learned.model_saliency = lambda *a, **k: runs.append(1) or real(*a, **k)
    try:
        for stem, image in images.items():
            for _ in range(rounds):
                for name, value in (("with", rule), ("without", -1.0)):
                    find_mod.SURE_UNSURE = value
                    runs.clear()
                    c = time.process_time()
                    model_mask(image, model)
                    cpu[name].setdefault(stem, []).append(time.process_time() - c)
                    if name == "with" and len(runs) == 1:
                        skipped.add(stem)
    finally:
        find_mod.SURE_UNSURE, find_mod.learned.model_saliency = rule, real
    med = {n: np.array([np.median(v) for v in per.values()]) for n, per in cpu.items()}
    print(f"{len(images)} photos x {rounds} rounds, alternated; load average "
          f"{os.getloadavg()[0]:.1f}; skipped with the rule: {len(skipped)} "
          f"({', '.join(sorted(skipped))})")
    for name, v in med.items():
        print(f"{name:8s} the rule: median {np.median(v) * 1e3:.0f} ms CPU a photo, total "
              f"{v.sum():.1f} s")
    print(f"total with / without: {med['with'].sum() / med['without'].sum():.3f}")
    if skipped:
        keys = list(cpu["with"])
        mine = [keys.index(s) for s in skipped]
        print(f"the photos that skip: median {np.median(med['with'][mine]) * 1e3:.0f} ms CPU "
              f"with the rule, {np.median(med['without'][mine]) * 1e3:.0f} ms without")


def _scored(mask, verdict, gt):
    """(clear, IoU, boundary F) of an outcome; a fallback is the whole frame."""
    clear = bool(verdict.clear and mask.any())
    if gt is None:
        return clear, None, None
    m = _at(mask.astype(np.uint8) * 255, gt.shape[::-1]) >= 128 if clear else np.ones_like(gt)
    return clear, round(_iou(m, gt), 4), round(boundary_f(m, gt), 4)


if __name__ == "__main__":
    main()
