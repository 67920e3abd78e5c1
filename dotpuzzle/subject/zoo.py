"""The salient-object models the subject stage can run: the one that ships, and known ones.

A model is described by :class:`SubjectModel`: where its ONNX file is and how its input is
prepared (side, mean, std). :func:`shipped_model` is the small model inside the package, so
that ``--subject auto`` works offline on a fresh install. :func:`resolve_model` turns what a
user gives ``--subject-model`` into a :class:`SubjectModel`:

- nothing: the shipped model;
- a known name (:data:`KNOWN`, the files rembg publishes): the file in the user's cache
  (:func:`models_dir`), downloaded once on first request with pooch and checked against its
  published sha256;
- ``FILE.onnx``: any model of the same family (one 1x3xHxW input, a saliency map out), its
  input side read from the model; mean and std from a ``FILE.json`` beside it, if there is one
  (``{"mean": [r, g, b], "std": [r, g, b], "size": side}``, each key optional), else ImageNet's.

Two environment variables move the downloads (how the tests point them at loopback):
``DOTPUZZLE_MODELS_DIR`` the cache folder, ``DOTPUZZLE_MODELS_URL`` the base address the
files are fetched from (``BASE/u2netp.onnx``).
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import UsageError

#: The folder of the models that ship with the package (and their NOTICE)
MODELS_DIR = Path(__file__).with_name("models")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
#: Where rembg publishes its models (release v0.0.0); ``DOTPUZZLE_MODELS_URL`` overrides it
MODELS_URL = "https://github.com/danielgatis/rembg/releases/download/v0.0.0"
#: Seconds a download may wait for the server before it is given up
TIMEOUT = 30
#: The side a model with a dynamic input is run at, unless its ``FILE.json`` says otherwise
DYNAMIC_SIDE = 320


@dataclass(frozen=True)
class SubjectModel:
    """A salient-object segmentation model in ONNX form: one 1x3xHxW input, a saliency out.

    Attributes
    ----------
    name : str
        What ``subject.method`` says after ``model:`` (``u2netp`` for the shipped one).
    path : str
        The local ``.onnx`` file.
    size : int
        The side of the square input, pixels.
    mean, std : tuple of 3 floats
        The input normalisation, per RGB channel, of values in [0, 1].
    sha256 : str
        The file's sha256 (hex), when known: what a batch's fingerprint holds of the model.
    """

    name: str
    path: str
    size: int = 320
    mean: tuple = IMAGENET_MEAN
    std: tuple = IMAGENET_STD
    sha256: str = ""


@dataclass(frozen=True)
class Published:
    """A model known by name: its file as published, and how its input is prepared."""

    name: str
    file: str
    bytes: int
    sha256: str
    size: int
    mean: tuple = IMAGENET_MEAN
    std: tuple = IMAGENET_STD


#: The shipped model: rembg's published u2netp.onnx itself (U²-Net-p, Apache-2.0; its sha256 is
#: rembg's, NOTICE), so ``--subject-model u2netp`` needs no download
SHIPPED = Published("u2netp", "u2netp.onnx", 4_574_861,
                    "309c8469258dda742793dce0ebea8e6dd393174f89934733ecc8b14c76f4ddd8", 320)

#: The models ``--subject-model NAME`` knows: the shipped one, and rembg's larger files (their
#: sizes and sha256 as rembg publishes them; input as rembg's sessions prepare it)
KNOWN = {m.name: m for m in (
    SHIPPED,
    Published("u2net", "u2net.onnx", 175_997_641,
              "8d10d2f3bb75ae3b6d527c77944fc5e7dcd94b29809d47a739a7a728a912b491", 320),
    Published("isnet-general-use", "isnet-general-use.onnx", 178_648_008,
              "60920e99c45464f2ba57bee2ad08c919a52bbf852739e96947fbb4358c0d964a", 1024,
              (0.5, 0.5, 0.5), (1.0, 1.0, 1.0)),
)}


def shipped_model() -> SubjectModel:
    """The model that ships with the package: U²-Net-p, rembg's published file (NOTICE)."""
    return SubjectModel(SHIPPED.name, str(MODELS_DIR / SHIPPED.file), SHIPPED.size,
                        SHIPPED.mean, SHIPPED.std, SHIPPED.sha256)


def models_dir() -> Path:
    """The folder downloaded models are kept in: ``DOTPUZZLE_MODELS_DIR``, else the user's
    cache (``platformdirs.user_cache_dir("dotpuzzle")/models``, ``~/.cache/dotpuzzle/models``
    on Linux)."""
    env = os.environ.get("DOTPUZZLE_MODELS_DIR")
    if env:
        return Path(env).expanduser()
    import platformdirs
    return Path(platformdirs.user_cache_dir("dotpuzzle")) / "models"


def models_url() -> str:
    """The base address known models are downloaded from (``DOTPUZZLE_MODELS_URL``)."""
    return (os.environ.get("DOTPUZZLE_MODELS_URL") or MODELS_URL).rstrip("/")


def _known_names() -> str:
    return ", ".join(sorted(KNOWN))


def _is_file_spec(text: str) -> bool:
    return text.lower().endswith(".onnx") or os.sep in text or "/" in text


def check_model(spec):
    """Check the form of a ``subject_model`` option, without downloading anything.

    Parameters
    ----------
    spec : None, str or SubjectModel
        Nothing (the shipped model), a name of :data:`KNOWN`, or an ONNX file.

    Returns
    -------
    kind : {'shipped', 'known', 'file', 'model'}
    value : None, Published, str or SubjectModel

    Raises
    ------
    UsageError
        ``param="subject_model"``: an unknown name (the known ones listed), or a file that is
        not a model of the family (see :func:`file_model`).
    """
    if isinstance(spec, SubjectModel):
        return "model", spec
    text = "" if spec is None else str(spec).strip()
    if not text:
        return "shipped", None
    name = text.lower()
    if name in KNOWN:
        return ("shipped", None) if name == SHIPPED.name else ("known", KNOWN[name])
    if _is_file_spec(text) or os.path.isfile(text):
        file_model(text)
        return "file", text
    raise UsageError(f"unknown model (known: {_known_names()}; or give a FILE.onnx)",
                     param="subject_model", value=text)


def resolve_model(spec=None, download: bool = True) -> SubjectModel:
    """The :class:`SubjectModel` a ``subject_model`` option names, fetched if need be.

    Parameters
    ----------
    spec : None, str or SubjectModel
        See :func:`check_model`.
    download : bool
        Whether a known model not yet in the cache may be downloaded (the web server's
        requests never download: False).

    Returns
    -------
    SubjectModel

    Raises
    ------
    UsageError
        ``param="subject_model"``: as :func:`check_model`; or a known model that could not
        be downloaded (offline, the server unreachable), whose download's sha256 differs
        from the published one (the file is not kept), or that is not in the cache and
        ``download`` is False.
    """
    kind, value = check_model(spec)
    if kind == "model":
        return value
    if kind == "shipped":
        return shipped_model()
    if kind == "file":
        return file_model(value)
    return _cached(value, str(models_dir()), models_url(), download)


@functools.lru_cache(maxsize=16)
def _cached(entry: Published, folder: str, base: str, download: bool) -> SubjectModel:
    """A known model's file in the cache, downloaded there first if need be (once a process:
    pooch checks the sha256 of a file it finds, which reads it)."""
    path = Path(folder) / entry.file
    if download:
        got = _download(entry, folder, f"{base}/{entry.file}")
    elif path.is_file() and file_sha256(path) == entry.sha256:
        got = str(path)
    else:                               # never fetched here (pooch would fetch it again)
        raise UsageError(f"not downloaded on this machine (available: {available_names()})",
                         param="subject_model", value=entry.name)
    return SubjectModel(entry.name, got, entry.size, entry.mean, entry.std, entry.sha256)


def _download(entry: Published, folder: str, url: str) -> str:
    """pooch's retrieve into ``folder``: a file there with the right sha256 is used as it
    is, else it is fetched into a temporary file, checked, and only then renamed into place."""
    import pooch
    import requests

    mb = entry.bytes / 1e6
    try:
        if not (Path(folder) / entry.file).is_file():
            print(f"dotpuzzle: downloading the model {entry.name} ({mb:.1f} MB) from {url} "
                  f"into {folder}", file=sys.stderr, flush=True)
        pooch.get_logger().setLevel("WARNING")        # the line above says it once
        return pooch.retrieve(url, known_hash=f"sha256:{entry.sha256}", fname=entry.file,
                              path=folder, progressbar=sys.stderr.isatty(),
                              downloader=pooch.HTTPDownloader(timeout=TIMEOUT,
                                                              progressbar=sys.stderr.isatty()))
    except ValueError as e:                            # pooch: the hash differs
        if "hash" not in str(e).lower():
            raise
        raise UsageError(f"the file downloaded from {url} does not have the published sha256 "
                         f"{entry.sha256[:12]}..., so it was not kept", param="subject_model",
                         value=entry.name) from None
    except requests.RequestException as e:          # (an OSError too: caught first)
        raise UsageError(f"could not be downloaded from {url} ({_why(e)}); the default, "
                         f"shipped model needs no download", param="subject_model",
                         value=entry.name) from None
    except OSError as e:
        raise UsageError(f"cannot write into {folder} ({e.strerror or e}); "
                         f"DOTPUZZLE_MODELS_DIR chooses another folder", param="subject_model",
                         value=entry.name) from None


def _why(e: Exception) -> str:
    """A short reason for a failed download: the HTTP status, or that it could not connect."""
    import requests
    if isinstance(e, requests.HTTPError) and e.response is not None:
        return f"HTTP {e.response.status_code}"
    if isinstance(e, requests.Timeout):
        return "timed out"
    if isinstance(e, requests.ConnectionError):
        return "cannot connect: offline?"
    if isinstance(e, requests.exceptions.ChunkedEncodingError):
        return "the connection was lost during the download"
    return (getattr(e, "strerror", None) or type(e).__name__)


def available_names() -> str:
    """The known models usable here without a download, as a list in words."""
    return ", ".join(available())


def available() -> list:
    """Names of the known models whose files are here: the shipped one, and those in the
    cache (present under their name and of their published size; the sha256 is checked
    when one is used)."""
    folder = models_dir()
    return [name for name, m in sorted(KNOWN.items())
            if m is SHIPPED or _size(folder / m.file) == m.bytes]


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1


def file_model(path) -> SubjectModel:
    """A model from an ONNX file: checked, its input side read from it.

    Parameters
    ----------
    path : str
        An ``.onnx`` file with exactly one input of shape 1x3xHxW (H = W, or dynamic) that
        onnxruntime loads. A ``FILE.json`` beside it may give ``mean``, ``std`` (three
        numbers each, of values in [0, 1]) and, for a dynamic input, ``size``: beside the
        path as given (a link's own folder), else beside the file it resolves to.

    Returns
    -------
    SubjectModel
        Named by the given path's stem, or by the known model whose sha256 it has.

    Raises
    ------
    UsageError
        ``param="subject_model"``: no such file, not a model onnxruntime loads, an input not
        of the family, or a bad ``FILE.json``.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise UsageError("no such file", param="subject_model", value=str(path)) from None
    if not p.is_file():
        raise UsageError("not a file", param="subject_model", value=str(path))
    return _file_model(str(p.resolve()), st.st_mtime_ns, st.st_size, str(path))


@functools.lru_cache(maxsize=16)
def _file_model(path: str, mtime_ns: int, size: int, given: str) -> SubjectModel:
    side = _input_side(path, given)
    # the .json beside the file as the user named it (a link's own folder), else beside
    # the file it resolves to
    beside = Path(given).with_suffix(".json")
    extra = _sidecar(beside if beside.is_file() else Path(path).with_suffix(".json"), given)
    if side is None:
        side = extra.get("size", DYNAMIC_SIDE)
    elif "size" in extra and extra["size"] != side:
        raise UsageError(f"its input is {side}x{side}, but its .json says size {extra['size']}",
                         param="subject_model", value=given)
    digest = file_sha256(path)
    known = [m.name for m in KNOWN.values() if m.sha256 == digest]
    return SubjectModel(known[0] if known else Path(given).stem, path, int(side),
                        extra.get("mean", IMAGENET_MEAN), extra.get("std", IMAGENET_STD),
                        digest)


def _input_side(path: str, given: str):
    """The side of a model's square input, or None when it is dynamic; refuses a file that
    onnxruntime cannot load or whose inputs are not one 1x3xHxW."""
    import onnxruntime as ort

    def refuse(why):
        return UsageError(why, param="subject_model", value=given)

    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1   # no threads: batch forks after
    opts.log_severity_level = 3
    try:
        sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # noqa: BLE001 - onnxruntime raises its own kinds, all "cannot load"
        raise refuse(f"not an ONNX model that can be loaded ({_ort_why(e)})") from None
    inputs = sess.get_inputs()
    if len(inputs) != 1:
        raise refuse(f"expected a model with one input (1x3xHxW), it has {len(inputs)}")
    shape = [d if isinstance(d, int) else None for d in inputs[0].shape]
    if len(shape) != 4 or shape[0] not in (1, None) or shape[1] not in (3, None):
        dims = "x".join("?" if d is None else str(d) for d in shape)
        raise refuse(f"expected an input of shape 1x3xHxW, it is {dims}")
    h, w = shape[2:]
    if h is None or w is None:
        return h or w
    if h != w:
        raise refuse(f"expected a square input, it is {h}x{w}")
    return h


def _ort_why(e: Exception) -> str:
    """onnxruntime's reason in short: ``[ONNXRuntimeError] : 7 : INVALID_PROTOBUF : Load model
    from F failed:Protobuf parsing failed.`` -> ``Protobuf parsing failed``."""
    lines = str(e).strip().splitlines()
    text = lines[0].rsplit(" : ", 1)[-1] if lines else type(e).__name__
    return text.rsplit("failed:", 1)[-1].strip().rstrip(".")[:160] or type(e).__name__


def _sidecar(path: Path, given: str) -> dict:
    """``mean``, ``std`` and ``size`` from a model's ``FILE.json``, checked ({} if none)."""
    if not path.is_file():
        return {}

    def refuse(why):
        return UsageError(f"{path.name}: {why}", param="subject_model", value=given)

    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise refuse(f"cannot read ({e})") from None
    if not isinstance(raw, dict) or set(raw) - {"mean", "std", "size"}:
        raise refuse('expected {"mean": [r, g, b], "std": [r, g, b], "size": side}')
    out = {}
    for key in ("mean", "std"):
        if key in raw:
            v = raw[key]
            if not (isinstance(v, list) and len(v) == 3 and
                    all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)):
                raise refuse(f"{key} must be three numbers")
            if key == "std" and min(v) <= 0:
                raise refuse("std must be above 0")
            out[key] = tuple(float(x) for x in v)
    if "size" in raw:
        if not (isinstance(raw["size"], int) and 16 <= raw["size"] <= 4096):
            raise refuse("size must be a whole number in 16..4096")
        out["size"] = raw["size"]
    return out


@functools.lru_cache(maxsize=32)
def _sha256(path: str, mtime_ns: int, size: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_sha256(path) -> str:
    """The sha256 of a file (hex), computed once a process for an unchanged file."""
    st = os.stat(path)
    return _sha256(str(path), st.st_mtime_ns, st.st_size)


def model_identity(spec) -> tuple | None:
    """What a batch's fingerprint holds of the model a ``subject_model`` option names, without
    downloading: a known name's ``(name, sha256)`` (the published one), a file's or a
    SubjectModel's ``(name, sha256, size, mean, std)``; None for the shipped model as it
    ships (the default)."""
    kind, value = check_model(spec)
    if kind == "shipped":
        return None
    if kind == "known":
        return value.name, value.sha256
    m = value if kind == "model" else file_model(value)
    digest = m.sha256 or file_sha256(m.path)
    ours = shipped_model()
    if (digest, m.size, tuple(m.mean), tuple(m.std)) == \
            (ours.sha256, ours.size, tuple(ours.mean), tuple(ours.std)):
        return None
    return m.name, digest, m.size, list(m.mean), list(m.std)
