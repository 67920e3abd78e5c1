"""A static int8 quantisation of the shipped U²-Net-p, calibrated on photos; and its timing.

  python benchmarks/quantise_model.py --photos DIR [--exclude DIR] [--skimage] --out FILE.onnx
                                      [--method minmax|entropy|percentile] [--symmetric]
                                      [--ops Conv,...] [--float-nodes A,B]
  python benchmarks/quantise_model.py --time FILE.onnx [--runs 15]
  (--cache FILE.npy keeps the calibration inputs between runs)

- ``--photos``: calibration photos (``ID.jpg``/``.png``), e.g. the BSDS val photos; those whose
  ID has a mask in ``--exclude`` (the val masks the result is scored on) are left out.
- ``--skimage``: also scikit-image's bundled colour and grey photos (astronaut, coffee, ...).
- Each photo is loaded as ``make`` loads it (1024 px long side) and run through the stage
  (``model_mask``, the shipped fp32 model): every input the stage gives the model (the whole
  photo, then the zoomed square round its first mask) is a calibration sample, prepared by
  ``model_input`` itself.
- The quantisation: onnxruntime's ``quantize_static``, QDQ format, int8 weights per output
  channel (a per-tensor one wrecks a convolution of this model), uint8 activations (int8 with
  ``--symmetric``), ``--method`` the calibration; ``--ops`` the op types
  quantised (default :data:`QUANTISED_OPS`), ``--float-nodes`` nodes left in float.
  ``onnx`` is needed here only (a build-time tool, not a dependency of the package). The same
  photos and options give the same bytes.
- ``--time``: one run of FILE against the shipped fp32 model in one process, alternating, on
  1 and 2 intra-op threads, and the whole ``find_subject(auto)`` on the first photos; medians.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dotpuzzle.image.load import load_photo
from dotpuzzle.subject import find as find_mod
from dotpuzzle.subject import model as model_mod
from dotpuzzle.subject.zoo import SubjectModel, shipped_model

SKIMAGE_PHOTOS = ("astronaut.png", "chelsea.png", "coffee.png", "rocket.jpg",
                  "motorcycle_left.png", "hubble_deep_field.jpg", "ihc.png", "camera.png")

#: Convolutions left in float: quantised alone, Conv_787 moved the normalised saliency by 0.11
#: on average and Conv_765 by 0.03; the others, bisected in ranges, by 0.0004-0.013 (17
#: calibration inputs, measured on 7)
FLOAT_NODES = ("Conv_765", "Conv_787")
#: The op types quantised: with the residual Adds (and the Sigmoids) too the saliency moved by
#: 0.41 on average, with these by 0.012, with the convolutions alone by 0.014 (but only 1.39x
#: faster, the float between them converted at every one)
QUANTISED_OPS = ("Concat", "Conv", "MaxPool", "Resize")


def calibration_photos(folder: Path | None, exclude: Path | None, skimage: bool) -> list[Path]:
    """The calibration photos, sorted: ``folder``'s minus the IDs masked in ``exclude``."""
    out = []
    if folder is not None:
        masked = {p.stem for p in exclude.iterdir()} if exclude else set()
        out += sorted(p for p in folder.iterdir()
                      if p.suffix.lower() in (".jpg", ".png") and p.stem not in masked)
    if skimage:
        import skimage as ski
        base = Path(ski.__file__).with_name("data")
        out += [base / name for name in SKIMAGE_PHOTOS if (base / name).exists()]
    return out


def stage_inputs(photos, model: SubjectModel) -> list[np.ndarray]:
    """Every 1x3xSxS input the ``auto`` stage gives ``model`` on ``photos`` (a model run or two
    a photo), as ``model_input`` prepares them."""
    seen = []
    original = model_mod.model_input

    def recording(image, m):
        x = original(image, m)
        seen.append(x)
        return x

    model_mod.model_input = recording
    try:
        for path in photos:
            find_mod.model_mask(load_photo(path).image, model)
    finally:
        model_mod.model_input = original
    return seen


class _Reader:
    """onnxruntime's CalibrationDataReader over a list of inputs."""

    def __init__(self, name, inputs):
        self.name, self.inputs, self.k = name, inputs, 0

    def get_next(self):
        if self.k >= len(self.inputs):
            return None
        self.k += 1
        return {self.name: self.inputs[self.k - 1]}

    def rewind(self):
        self.k = 0


def _in_chunks(collect, n=4):
    """A histogram calibrator's ``collect_data`` fed ``n`` inputs at a time: onnxruntime's holds
    every intermediate tensor of every input at once; its histograms merge across calls."""
    def chunked(self, reader):
        while True:
            chunk = [x for x in (reader.get_next() for _ in range(n)) if x]
            if not chunk:
                return
            name = next(iter(chunk[0]))
            collect(self, _Reader(name, [c[name] for c in chunk]))
            self.clear_collected_data()
    return chunked


def quantise(source: str, out: str, inputs, method="minmax", symmetric=False, ops=QUANTISED_OPS,
             float_nodes=FLOAT_NODES, reduce_range=False, extra=None):
    """Write the static QDQ int8 quantisation of ``source`` to ``out``, calibrated on ``inputs``."""
    from onnxruntime.quantization import (CalibrationMethod, QuantFormat, QuantType,
                                          quantize_static)
    from onnxruntime.quantization.shape_inference import quant_pre_process
    import onnx
    from onnx import version_converter

    methods = {"minmax": CalibrationMethod.MinMax, "entropy": CalibrationMethod.Entropy,
               "percentile": CalibrationMethod.Percentile}
    from onnxruntime.quantization import calibrate
    if method != "minmax" and not getattr(calibrate.HistogramCalibrater, "_chunked", False):
        calibrate.HistogramCalibrater.collect_data = _in_chunks(
            calibrate.HistogramCalibrater.collect_data)
        calibrate.HistogramCalibrater._chunked = True
    with tempfile.TemporaryDirectory() as tmp:
        # per-channel scales need DequantizeLinear's axis (opset 13; rembg's file is opset 11)
        up, pre = os.path.join(tmp, "up.onnx"), os.path.join(tmp, "pre.onnx")
        onnx.save(version_converter.convert_version(onnx.load(source), 13), up)
        quant_pre_process(up, pre, skip_symbolic_shape=True)
        graph = onnx.load(pre).graph
        quantize_static(pre, out, _Reader(graph.input[0].name, inputs),
                        quant_format=QuantFormat.QDQ, per_channel=True,
                        activation_type=QuantType.QInt8 if symmetric else QuantType.QUInt8,
                        weight_type=QuantType.QInt8, calibrate_method=methods[method],
                        reduce_range=reduce_range, nodes_to_exclude=list(float_nodes),
                        op_types_to_quantize=sorted(ops),
                        extra_options={"ActivationSymmetric": symmetric,
                                       "CalibTensorRangeSymmetric": symmetric, **(extra or {})})


def _one_run(sess, x):
    name = sess.get_inputs()[0].name
    t = time.perf_counter()
    sess.run(None, {name: x})
    return time.perf_counter() - t


def time_models(candidate: str, photos, runs: int = 15):
    """Print one run's and the stage's median time, fp32 shipped vs ``candidate``, alternating."""
    import onnxruntime as ort

    ref = shipped_model()
    other = SubjectModel("candidate", candidate, ref.size, ref.mean, ref.std)
    x = model_mod.model_input(load_photo(photos[0]).image, ref)
    for n in (1, 2):
        sessions = []
        for path in (ref.path, candidate):
            o = ort.SessionOptions()
            o.intra_op_num_threads, o.inter_op_num_threads = n, 1
            o.add_session_config_entry("session.intra_op.allow_spinning", "0")
            sessions.append(ort.InferenceSession(path, o, providers=["CPUExecutionProvider"]))
        for s in sessions:
            _one_run(s, x)
        t = np.array([[_one_run(s, x) for s in sessions] for _ in range(runs)])
        a, b = np.median(t, 0)
        print(f"one run, {n} thread(s): fp32 {a * 1e3:.0f} ms, int8 {b * 1e3:.0f} ms, "
              f"ratio {a / b:.2f} (median of {runs} alternating; load {os.getloadavg()[0]:.1f})")
    images = [load_photo(p).image for p in photos[:5]]
    t = []
    for _ in range(max(1, runs // 5)):
        for image in images:
            row = []
            for m in (ref, other):
                s = time.perf_counter()
                find_mod.find_subject(image, "auto", model=m)
                row.append(time.perf_counter() - s)
            t.append(row)
    a, b = np.median(np.array(t), 0)
    print(f"find_subject(auto), {len(images)} photos, threads as the stage picks them "
          f"({model_mod.threads()} now): fp32 {a * 1e3:.0f} ms, int8 {b * 1e3:.0f} ms, ratio "
          f"{a / b:.2f} (load {os.getloadavg()[0]:.1f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=Path)
    ap.add_argument("--exclude", type=Path)
    ap.add_argument("--skimage", action="store_true")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--method", default="minmax", choices=("minmax", "entropy", "percentile"))
    ap.add_argument("--symmetric", action="store_true")
    ap.add_argument("--ops", default=",".join(QUANTISED_OPS))
    ap.add_argument("--float-nodes", default=",".join(FLOAT_NODES))
    ap.add_argument("--time", type=Path, help="time FILE.onnx against the shipped model")
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--cache", type=Path, help="keep the calibration inputs in FILE.npy")
    args = ap.parse_args(argv)
    photos = calibration_photos(args.photos, args.exclude, args.skimage)
    if not photos:
        print("quantise_model: no photos (give --photos DIR or --skimage)", file=sys.stderr)
        return 2
    if args.time:
        return time_models(str(args.time), photos, args.runs)
    if args.out is None:
        print("quantise_model: give --out FILE.onnx (or --time FILE.onnx)", file=sys.stderr)
        return 2
    if args.cache and args.cache.exists():
        inputs = list(np.load(args.cache))
    else:
        inputs = stage_inputs(photos, shipped_model())
        if args.cache:
            np.save(args.cache, np.stack(inputs))
    print(f"{len(photos)} photos, {len(inputs)} calibration inputs")
    quantise(shipped_model().path, str(args.out), inputs, args.method, args.symmetric,
             [s for s in args.ops.split(",") if s],
             [s for s in args.float_nodes.split(",") if s])
    data = args.out.read_bytes()
    print(f"{args.out}: {len(data):,} bytes, sha256 {hashlib.sha256(data).hexdigest()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
