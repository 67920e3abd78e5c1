"""A salient-object segmentation model run with onnxruntime on the CPU: the photo's saliency.

The model (:class:`~.zoo.SubjectModel`: its ONNX file, input side, mean and std) sees the
photo resized to its square input, scaled to [0, 1] and normalised per channel, CHW float32
with a batch axis, as U²-Net (Qin et al. 2020) and IS-Net are trained; its first output,
min-max normalised and resized back to the working image, is the saliency in [0, 1].

One ``InferenceSession`` is made per model file and process and reused (:func:`session`):
making one costs 0.1-0.3 s, more than a run, and batch and serve workers run many photos.
It runs on the cores, at most :data:`MAX_THREADS` intra-op threads, which do not spin while
they wait (on a loaded machine a spinning thread burns a core for nothing). onnxruntime's CPU
kernels give each output value to one thread, so the values do not depend on the thread
count: the outputs of 1 and 2 threads were bit-identical on 10 BSDS photos and the shipped
model (docs/subject.md); the graph optimisation level does change them (fused kernels), so
it stays onnxruntime's default.
"""
from __future__ import annotations

import os
import threading

import numpy as np
from PIL import Image

from ..image.rows import base_thread_count, free_cores
from .zoo import SubjectModel, shipped_model

#: onnxruntime's intra-op threads at most (see the module's docstring): two model runs took
#: 1.4 s of a warm 2.8 s make on one thread
MAX_THREADS = 2


def threads(beside: bool = False, free: float | None = None) -> int:
    """The intra-op threads a session runs on: the image kernels' unlimited count
    (:func:`~dotpuzzle.image.rows.base_thread_count`: ``DOTPUZZLE_THREADS``, which batch
    workers set to one each, else the usable cores), at most :data:`MAX_THREADS`, and no
    more than the cores other processes leave free (``free``, default
    :func:`~dotpuzzle.image.rows.free_cores`), rounded, at least one. ``beside``: the model
    runs beside the trace (``make``), whose kernels take the other half of the free cores
    (:func:`split`), so the model gets half of them. The free cores are measured on Linux
    from /proc/stat over the window since the process imported the kernels or began its
    ``make`` (this process's own CPU time left out), else from the load average.

    Decided when a process makes its session (:func:`session`) and kept: a server keeps its
    first request's count, and a process whose first session was made beside a trace (the
    halved count) keeps it for its later uses alone (``dotpuzzle subject``, the web's
    subject-only job). On 2 cores, loaded (a load of 5.8), the model and the trace beside
    each other on one thread each took 0.88x the time of the two in turn
    (docs/benchmarks.md, section 14).

    The network's many small operators each wait for all their threads: on a busy machine a
    second thread waits for a core at every one of them (a load of 3 on 2 cores: 2.9 s for
    two threads against 1.4 s for one). The count does not change the shipped model's bytes
    (the module's docstring); a model given with ``--subject-model`` whose operators did
    depend on it would give other bytes on a busy machine."""
    n = max(1, min(MAX_THREADS, base_thread_count()))
    free = free_cores() if free is None else free
    return max(1, min(n, int(free / (2 if beside else 1) + 0.5)))


def split(path: str) -> tuple[int, int]:
    """How the free cores are shared while the session of ``path`` runs beside the trace
    (``make``), from one :func:`~dotpuzzle.image.rows.free_cores` reading: the model's
    threads (those of its session if made already, else :func:`threads` ``beside``, to be
    handed to :func:`session`) and the kernels' (the free cores the model's leave, at least
    one)."""
    free = free_cores()
    kept = _SESSIONS.get(path)      # a finished session's entry, or none: never half made
    n_model = kept[1] if kept is not None else threads(beside=True, free=free)
    return n_model, max(1, int(free + 0.5) - n_model)


def plan(path: str, n_threads: int) -> None:
    """The session of ``path``, if made next (:func:`session` without a count, by whichever
    thread asks first), on ``n_threads``: ``make`` decides the split (:func:`split`) before
    it starts the session's and the subject's threads."""
    _PLANNED[path] = n_threads


_PLANNED: dict = {}


def available() -> bool:
    """True when onnxruntime can be imported (else the classical stage runs instead)."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def session(path: str, n_threads: int | None = None):
    """The onnxruntime ``InferenceSession`` of the model file ``path``, made once a process
    (the :data:`KEEP` latest used are kept), by whichever thread asks first (``make`` asks
    early, on a thread of its own, while the photo loads: the others wait for it rather
    than make a second one).

    Parameters
    ----------
    path : str
    n_threads : int, optional
        Its intra-op threads if it is made now (default :func:`threads`); a session made
        already keeps its own.

    Raises
    ------
    ImportError
        When onnxruntime is not installed.
    """
    with _MAKING:
        kept = _SESSIONS.pop(path, None)
        if kept is None:
            planned = _PLANNED.pop(path, None)
            n = n_threads or planned or threads()
            kept = (_session(path, n), n)       # recorded only once made
        _SESSIONS[path] = kept                  # the latest used last
        while len(_SESSIONS) > KEEP:
            del _SESSIONS[next(iter(_SESSIONS))]
        return kept[0]


#: The sessions kept a process, one per model file
KEEP = 4
_SESSIONS: dict = {}        # path: (session, its intra-op threads), the latest used last
_MAKING = threading.Lock()


def _new_lock():
    # a child forked while another thread made a session would inherit the lock held
    global _MAKING
    _MAKING = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock)


def made(path: str) -> bool:
    """Whether the session of ``path`` is made already in this process."""
    return path in _SESSIONS


def _session(path: str, n_threads: int):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = n_threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    # no memory pattern: the arena's planned blocks for u2netp took 195 MB more of resident
    # memory and 50 000 more page faults a process (0.1-0.15 s of system time) for runs no
    # faster (docs/benchmarks.md, section 14); the outputs are the same bits
    options.enable_mem_pattern = False
    options.log_severity_level = 3          # no warnings on stderr about unused initialisers
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def _resize(plane: np.ndarray, size: tuple[int, int], method) -> np.ndarray:
    """One float plane resized to ``size`` (W, H) with Pillow's ``method``."""
    im = Image.fromarray(np.ascontiguousarray(plane, np.float32))
    return np.asarray(im.resize(size, method), np.float32)


def model_input(image: np.ndarray, model: SubjectModel) -> np.ndarray:
    """The model's input: ``image`` resized to its square side (box filter when shrinking,
    bilinear when growing, per channel in float), normalised, 1x3xSxS float32."""
    side = model.size
    h, w = image.shape[:2]
    method = Image.BOX if side <= min(h, w) else Image.BILINEAR
    planes = [_resize(image[..., c], (side, side), method) for c in range(3)]
    x = np.clip(np.stack(planes), 0.0, 1.0)
    mean = np.asarray(model.mean, np.float32)[:, None, None]
    std = np.asarray(model.std, np.float32)[:, None, None]
    return ((x - mean) / std)[None].astype(np.float32)


def model_saliency(image: np.ndarray, model: SubjectModel | None = None, peak: bool = False):
    """The model's saliency of ``image``, in [0, 1], at the image's size.

    Parameters
    ----------
    image : ndarray of float, shape (H, W, 3)
        sRGB in [0, 1], the working image (or a crop of it).
    model : SubjectModel, optional
        Default: the shipped model (:func:`~.zoo.shipped_model`).
    peak : bool
        Also return the output's largest value before the normalisation (a probability for
        these models: how sure the model is that anything stands out).

    Returns
    -------
    ndarray of float32, shape (H, W)
        The first output min-max normalised (all zero when it is flat), resized bilinearly.
    float
        With ``peak``: the raw output's maximum.
    """
    model = shipped_model() if model is None else model
    sess = session(str(model.path))
    name = sess.get_inputs()[0].name
    out = np.asarray(sess.run(None, {name: model_input(image, model)})[0], np.float32)
    out = out.reshape(out.shape[-2:])
    lo, hi = float(out.min()), float(out.max())
    out = (out - lo) / (hi - lo) if hi > lo else np.zeros_like(out)
    h, w = image.shape[:2]
    sal = np.clip(_resize(out, (w, h), Image.BILINEAR), 0.0, 1.0)
    return (sal, hi) if peak else sal
