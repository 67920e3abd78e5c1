"""What the web server's worker processes run: the engine on one request's files.

Every job takes the path of a photo the server wrote into the request's own folder and the
name the client gave it; the name, never the path, is what titles, messages and JSON show.
The results are bytes (PDF, PNG) or plain dicts, sent back to the server through a pipe.
Importing this module loads the engine (the pool's fork server preloads it).
"""
from __future__ import annotations

import contextlib
import functools
import pickle
import time
from pathlib import Path

from .. import api
from ..errors import InputError
from ..image.load import UNREADABLE, load_photo
from ..puzzle.page import pdf_bytes, png_bytes
from ..subject.find import notices_kept, say as say_notices
from . import options as _options
from .options import say  # noqa: F401 - the pool's workers report errors with it

#: Resolution of the live previews and of ``?format=png`` (the CLI's ``--png`` default).
PREVIEW_DPI = 100
PNG_DPI = 150
_HEIF_BRANDS = {b"heic", b"heix", b"hevc", b"hevx", b"heim", b"heis", b"hevm", b"hevs",
                b"mif1", b"msf1"}


def is_heif(path) -> bool:
    """A HEIC/HEIF file (an iPhone's photo), by its first bytes."""
    try:
        with open(path, "rb") as f:
            head = f.read(32)
    except OSError:
        return False
    return head[4:8] == b"ftyp" and (head[8:12] in _HEIF_BRANDS or
                                      any(head[i:i + 4] in _HEIF_BRANDS
                                          for i in range(16, 29, 4)))


def _named(e: InputError, path, name) -> InputError:
    """The same error with the server's file path replaced by the client's file name."""
    return InputError(e.message.replace(str(path), name), e.param, e.value)


def refusal(path, name, e: InputError) -> InputError:
    """Why a photo was refused, in the client's words: HEIC said plainly, and a damaged
    one without the decoder's own words (the loader's "cannot decode image (...)")."""
    if UNREADABLE in e.message and is_heif(path):
        return InputError(f"{name}: this is a HEIC photo (an iPhone's own format), which "
                          "cannot be read here; save it as JPEG (on the iPhone: Settings, "
                          "Camera, Formats, Most Compatible) and try again")
    if "cannot decode image" in e.message:
        return InputError(f"{name}: the photo is damaged or cut short; save it again or "
                          "choose another")
    return _named(e, path, name)


@contextlib.contextmanager
def mask_named(mask, mask_name):
    """An error about the uploaded mask in the client's words: its own file name, not the
    server's path, in plain words, and for the form's field ``mask``."""
    try:
        yield
    except InputError as e:
        if not mask or str(mask) not in e.message:
            raise
        name = mask_name or "the mask"
        why = e.message.replace(f"{mask}: ", "", 1).replace(str(mask), name)
        if why.startswith("not a readable mask image"):
            why = "not a picture that can be read (send the mask as PNG or JPEG, white " \
                  "where the subject is)"
        raise InputError(why, param="mask", value=name) from None


def load(path, name, work_size):
    """The uploaded photo, at working size, known by the client's file name."""
    import dataclasses
    try:
        photo = load_photo(path, work_size)
    except InputError as e:
        raise refusal(path, name, e) from None
    return dataclasses.replace(photo, path=name)


def _make(path, name, opts, work_size, mask=None):
    t0 = time.perf_counter()
    photo = load(path, name, work_size)
    t_load = time.perf_counter() - t0
    try:
        drawing, puzzle = api.make(photo, work_size=work_size,
                                   **_options.make_kwargs(opts, mask))
    except InputError as e:
        raise _named(e, path, name) from None
    drawing.timings["load"] = t_load
    return drawing, puzzle


#: The options of api.make that the previews' cached path passes on as make would; when make
#: takes others (a newer engine), previews are made by make itself, uncached.
_CACHED_MAKE = {"photo", "params", "work_size", "level", "dots", "difficulty", "template",
                "title", "page", "orientation", "start", "end", "seed", "subject", "jumps",
                "subject_model", "keep_filtered"}
_DRAWINGS: dict = {}        # the last photos this worker traced: key -> (Drawing, subjects, t)
_KEEP = 2
#: Seconds a worker keeps a photo's drawing for the next preview of it (in memory only).
KEEP_SECONDS = 600


def forget(max_age: float = KEEP_SECONDS):
    """Drop the drawings kept longer than ``max_age`` seconds (the pool's idle workers call
    this every minute): no photo outlives its previews by more than that."""
    now = time.monotonic()
    for key in [k for k, v in _DRAWINGS.items() if now - v[2] > max_age]:
        del _DRAWINGS[key]


def cache_applies() -> bool:
    """Does api.make take exactly the options the cached path knows?"""
    import inspect
    return set(inspect.signature(api.make).parameters) == _CACHED_MAKE


def _digest(path) -> str:
    import hashlib
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _traced(path, name, work_size, kw, early=None):
    """The worker's drawing of the photo for these tracing options (traced on a miss) and
    the subjects found on it so far. ``early`` (``(opts, mask, found)`` of :func:`_early`):
    on a miss, the options' subject is found on a thread of its own while this one traces,
    as api.make finds it (the same split of the cores), and kept (the trace's errors
    first, as in turn; the subject stage's notices only once the trace has succeeded)."""
    key = (_digest(path), name, work_size, repr(kw["params"]), kw["start"], kw["end"])
    forget()
    if key not in _DRAWINGS:
        t0 = time.perf_counter()
        photo = load(path, name, work_size)
        t_load = time.perf_counter() - t0
        api.check_subject(photo, kw.get("subject", "auto"))   # refused before the trace
        start, end = _floats(kw["start"]), _floats(kw["end"])
        _check_ends(photo, start, end)          # and these, before the model's run
        early = None if early is None else _early(early[0], kw, *early[1:])
        notices = []
        if early is not None:
            # the subject's thread may import the classical stage's modules: the trace's are
            # imported first, so that two threads never import the same modules at once (a
            # warmed worker has them already)
            api.import_later_stages()
        done = None if early is None else api.beside(_timed, early[1], photo, notices,
                                                     kernels=early[2])
        try:
            drawing = api.trace(photo, kw["params"], start, end, work_size)
        except InputError as e:
            done and done(wait_only=True)
            raise _named(e, path, name) from None
        except BaseException:           # KeyboardInterrupt too: the thread is awaited
            done and done(wait_only=True)
            raise
        drawing.timings["load"] = t_load
        _DRAWINGS[key] = (drawing, {}, time.monotonic())
        while len(_DRAWINGS) > _KEEP:
            del _DRAWINGS[next(iter(_DRAWINGS))]
        if done is not None:
            try:
                _DRAWINGS[key][1][early[0]], drawing.timings["subject"] = done()
            finally:
                say_notices(notices)
    return _DRAWINGS[key]


def _check_ends(photo, start, end):
    from ..options import _check_pair, _check_point
    _check_pair(start, end)
    if start is not None:
        _check_point("start", start, photo)
        _check_point("end", end, photo)


def _timed(find, photo, notices):
    t0 = time.perf_counter()
    with notices_kept(notices):
        found = find(photo)
    return found, time.perf_counter() - t0


def _subject_key(opts, kw, mask):
    """The key of the options' subject among a drawing's (its option, the model's file)."""
    subject, model = kw.get("subject", "auto"), kw.get("subject_model")
    skey = ("mask", _digest(mask)) if mask and opts.subject == "mask" else subject
    return (skey, None if model is None else (model.name, str(model.path)))


def _early(opts, kw, mask, found):
    """What :func:`_traced` finds beside a trace, on a miss: (the subject's key, how to find
    it from the photo, the kernels' threads while the model runs, as api.make's), unless
    the subject is given (``found``)."""
    if found is not None:
        return None
    subject, model = kw.get("subject", "auto"), kw.get("subject_model")
    method = kw["params"].subject_method
    kernels = api.kernel_share(api.model_for(model, subject), subject, method)
    return _subject_key(opts, kw, mask), functools.partial(
        _photo_subject, subject=subject, model=model, method=method), kernels


def _floats(xy):
    return None if xy is None else tuple(float(v) for v in xy)


def _preview_make(path, name, opts, work_size, mask=None, found=None):
    """What :func:`api.make` does, but a photo traced with the same tracing options is not
    traced again, nor its subject found again: a preview after a change of difficulty,
    level, page, title or jumps only lays out. ``found`` is the subject already found for
    this photo and subject option (by :func:`subject` or an earlier job): it is used as is.

    Returns the drawing, the puzzle and the subject found (before any fallback for the
    dots, as ``photo_subject`` gives it)."""
    kw = _options.make_kwargs(opts, mask)
    if not cache_applies() or set(kw) - _CACHED_MAKE:
        drawing, pz = _make(path, name, opts, work_size, mask)
        return drawing, pz, None
    tpl = api.check_make_options(work_size=work_size, **kw)      # before any work, as make
    drawing, subjects, _ = _traced(path, name, work_size, kw, (opts, mask, found))
    # what api.make does after trace (the tests hold the two paths to the same bytes)
    import dataclasses
    found = _found(drawing, subjects, opts, kw, mask, found)
    drawing = dataclasses.replace(drawing, subject=found)
    m = opts.make
    title = m["title"] if m["title"] is not None else api.default_title(name)
    return drawing, api.make_puzzle(drawing, m["level"], m["dots"], m["difficulty"], tpl, title,
                                    m["page"], m["seed"], orientation=m["orientation"],
                                    subject=found, jumps=kw.get("jumps", "draw")), found


def _found(drawing, subjects, opts, kw, mask, found):
    """The subject of the drawing's photo for these options: kept, given (pickled), or
    found now (and kept)."""
    subject, model = kw.get("subject", "auto"), kw.get("subject_model")
    skey = _subject_key(opts, kw, mask)
    if found is not None:
        subjects.setdefault(skey, pickle.loads(found))
    if skey not in subjects:
        t0 = time.perf_counter()
        subjects[skey] = _photo_subject(drawing.photo, subject, model,
                                        drawing.params.subject_method)
        drawing.timings["subject"] = time.perf_counter() - t0
    return subjects[skey]


def _photo_subject(photo, subject, model=None, method="model"):
    """api.photo_subject as api.make calls it: the options' subject model (None: the
    shipped one) and the parameters' subject method."""
    return api.photo_subject(photo, subject, api.model_for(model, subject), method=method)


def _summary(out, pz) -> dict:
    """What the page shows beside the previews, from make's --json object."""
    summary = {k: out[k] for k in ("source", "level", "levels", "title") if k in out}
    summary["dots"] = len(out["dots"])
    summary["template"] = out["page"].get("template")
    summary["page_mm"] = out["page"]["size_mm"]
    if "subject" in out:
        summary["subject"] = dict(out["subject"])
        reason = (getattr(pz, "subject", None) or {}).get("reason")
        if reason:
            summary["subject"]["reason"] = reason
    summary["stats"] = {k: out["stats"][k] for k in ("fidelity_p95_mm", "path_length")
                        if k in out["stats"]}
    summary["engine_takes"] = {k: _options.engine_takes(k) for k in ("subject", "jumps")}
    return summary


def made(path, name, opts, work_size, mask=None, found=None, dpi=PREVIEW_DPI, mask_name=None):
    """Everything the page asks of one photo and options, made once (the server keeps it,
    web/cache.py): the PDF (make's bytes), make's ``--json`` object, both pages as PNG at
    ``dpi`` with the summary the page shows, the puzzle itself (for pages at other
    resolutions: :func:`render`) and the subject found (for the next options' jobs)."""
    t0, c0 = time.perf_counter(), time.process_time()
    given = found is not None
    with mask_named(mask, mask_name):
        drawing, pz, found = _preview_make(path, name, opts, work_size, mask, found)
    t1 = time.perf_counter()
    pdf = pdf_bytes(pz)
    drawing.timings["pdf"] = time.perf_counter() - t1
    out = api.result_json(drawing, puzzle=pz)
    summary = _summary(out, pz)
    pages = (png_bytes(pz, dpi), png_bytes(pz, dpi, key=True))
    summary["seconds"] = round(time.perf_counter() - t0, 3)
    summary["cpu_seconds"] = round(time.process_time() - c0, 3)    # every thread's
    return {"pdf": pdf, "json": out, "summary": summary,
            "pages": {(1, dpi): pages[0], (2, dpi): pages[1]}, "puzzle": pickle.dumps(pz),
            "subject": None if given or found is None else pickle.dumps(found)}


def render(pz: bytes, page=1, dpi=PNG_DPI) -> bytes:
    """A page of a puzzle already made (pickled, as :func:`made` gives it), as PNG
    (``page`` 2: the answer key)."""
    return png_bytes(pickle.loads(pz), dpi, key=page == 2)


def puzzle(path, name, opts, work_size, fmt="pdf", page=1, mask=None, mask_name=None):
    """One puzzle: PDF bytes (the CLI's), its ``--json`` dict, or a page as PNG bytes."""
    with mask_named(mask, mask_name):
        drawing, pz = _make(path, name, opts, work_size, mask)
    if fmt == "png":
        return png_bytes(pz, PNG_DPI, key=page == 2)
    t0 = time.perf_counter()
    data = pdf_bytes(pz)
    drawing.timings["pdf"] = time.perf_counter() - t0
    if fmt == "json":
        return api.result_json(drawing, puzzle=pz)
    return data


def preview(path, name, opts, work_size, mask=None, dpi=PREVIEW_DPI, mask_name=None):
    """Both pages as PNG and what the page shows beside them."""
    out = made(path, name, opts, work_size, mask, dpi=dpi, mask_name=mask_name)
    return out["summary"], (out["pages"][(1, dpi)], out["pages"][(2, dpi)])


def subject(path, name, opts, work_size, mask=None, found=None, mask_name=None):
    """The subject of the photo for these options (or ``found``, already found) and its
    outline for the page: the :class:`~dotpuzzle.subject.find.Subject`, pickled (the server
    passes it to the next jobs of the photo, so that its mask is found once) and a dict:
    the photo's size, the subject's box, fallback and reason (as make's --json says them)
    and ``outline``, an SVG path in the photo's own pixels."""
    photo = load(path, name, work_size)
    if found is None:
        kw = _options.make_kwargs(opts, mask)
        with mask_named(mask, mask_name):
            found = pickle.dumps(_photo_subject(photo, kw.get("subject", "auto"),
                                                kw.get("subject_model"),
                                                kw["params"].subject_method))
    subj = pickle.loads(found)
    out = {"source": {"width": photo.width, "height": photo.height},
           "subject": api.subject_json(subj, photo), "outline": outline(subj.mask, photo)}
    method = getattr(subj, "method", None)
    if method:
        out["subject"]["method"] = method
    return found, out


def outline(mask, photo, tolerance=1.5, keep=8) -> str:
    """The mask's outline as an SVG path in the photo's own pixels: its ``keep`` longest
    boundaries (marching squares), each simplified to within ``tolerance`` working pixels
    (Douglas-Peucker)."""
    import numpy as np
    from skimage.measure import approximate_polygon, find_contours
    if mask.all() or not mask.any():
        return ""
    padded = np.pad(mask, 1).astype(np.uint8)            # a boundary on the edge closes
    rings = sorted(find_contours(padded, 0.5), key=len, reverse=True)[:keep]
    parts = []
    for ring in rings:
        ring = approximate_polygon(ring, tolerance)
        if len(ring) < 3:
            continue
        xy = photo.to_source(np.clip(ring[:, ::-1] - 1.0, 0, None))
        parts.append("M" + "L".join(f"{x:.1f},{y:.1f}" for x, y in xy) + "Z")
    return "".join(parts)


def _batch_job(path, name, opts, work_size, key, all_levels=False):
    """The :class:`~dotpuzzle.batch.Job` that ``dotpuzzle batch`` would make of the photo."""
    from ..batch import Job
    import dataclasses
    m = opts.make
    # subject and jumps as batch takes them, once its jobs do
    extra = {k: v for k, v in (("subject", opts.subject), ("jumps", opts.jumps),
                               ("subject_model", _options.model_of(opts)))
             if v is not None and k in {f.name for f in dataclasses.fields(Job)}}
    return Job(**extra, photo=str(path), name=key, title=m["title"] or api.default_title(name),
               level=m["level"], difficulty=m["difficulty"], dots=m["dots"],
               template=m["template"], page=m["page"], orientation=m["orientation"],
               start=m["start"], end=m["end"], seed=m["seed"], work_size=work_size,
               sets=opts.sets, levels=opts.levels, all_levels=all_levels)


def _made(outcomes, path, name):
    """Raise the first failure of a batch job, in the client's words."""
    for o in outcomes:
        if o.status == "failed" and o.reason.startswith("internal error"):
            raise RuntimeError(o.reason.replace(str(path), name))
        if o.status == "failed":
            raise refusal(path, name, InputError(o.reason))


def book_item(path, name, opts, work_size, folder, key):
    """One photo of a book, made as ``dotpuzzle batch`` makes it, into the request's folder."""
    from ..batch import make_one
    job = _batch_job(path, name, opts, work_size, key)
    _made(make_one(job, str(folder), force=True), path, name)
    return key


def book_pdf(folder, keys, title, cover):
    """The book of the puzzles made in ``folder``: the pages of ``batch --book``."""
    from ..batch import Outcome, write_book
    out = Path(folder) / "book.pdf"
    write_book(out, str(folder), [Outcome(k, "", "made") for k in keys], title=title,
               cover=cover)
    return out.read_bytes()


def puzzle_set(path, name, opts, work_size, folder, title, cover, mask=None, found=None):
    """One photo at every detail level, easy to hard, sharing their ends: the bytes of
    ``batch --all-levels --book``. Laid out from the worker's drawing of the photo and its
    subject (``found``) when it has them, as :func:`made` does; else made by batch."""
    kw = _options.make_kwargs(opts, mask)
    job = _batch_job(path, name, opts, work_size, "set", all_levels=True)
    if not cache_applies() or set(kw) - _CACHED_MAKE or opts.subject == "mask":
        from ..batch import make_one
        outcomes = make_one(job, str(folder), force=True)
        _made(outcomes, path, name)
        return book_pdf(folder, [o.name for o in outcomes], title, cover)
    return _set_from_drawing(path, name, opts, work_size, kw, job, title, cover, found)


def _set_from_drawing(path, name, opts, work_size, kw, job, title, cover, found):
    """What batch's make_files and write_book do for an ``all_levels`` job, from the kept
    drawing: the same plans, the puzzles through their sidecar's dict, the book."""
    import json
    from ..batch.pool import _plans
    from ..puzzle.book import book_bytes
    from ..puzzle.layout import puzzle_from_dict, puzzle_to_dict
    tpl = api.check_make_options(work_size=work_size, **kw)
    drawing, subjects, _ = _traced(path, name, work_size, kw, (opts, None, found))
    subject = _found(drawing, subjects, opts, kw, None, found)
    plans, span = _plans(job, drawing, tpl)
    puzzles = []
    for _, level, difficulty, t in plans:
        try:
            pz = api.make_puzzle(drawing, level, job.dots, difficulty, tpl, t, job.page,
                                 job.seed, span=span, orientation=job.orientation,
                                 subject=subject, jumps=kw.get("jumps", "draw"))
        except InputError as e:
            raise refusal(path, name, e) from None
        puzzles.append(puzzle_from_dict(json.loads(json.dumps(puzzle_to_dict(pz)))))
    return book_bytes(puzzles, title, cover)[0]


def warm_up(models=()):
    """Run the engine once on a tiny drawing: loads the compiled kernels and the fonts, and
    the sessions of the shipped model and of ``models`` (the server's)."""
    import numpy as np
    from ..image.load import photo_from_array
    img = np.full((96, 96), 0.9, np.float32)
    img[20:60, 15:80] = 0.1
    yy, xx = np.mgrid[:96, :96]
    img[np.hypot(xx - 48, yy - 72) < 16] = 0.4
    photo = photo_from_array(np.repeat(img[..., None], 3, axis=2), "warm-up")
    _, pz = api.make(photo, work_size=0, dots=10)
    pdf_bytes(pz)
    png_bytes(pz, 20)
    for m in (None, *models):
        api.warm_subject_model(m)


def sleep(seconds: float):
    """Sleep (the pool's tests: a job that overruns its time limit)."""
    time.sleep(seconds)
    return seconds


def crash():
    """Die at once, as an out-of-memory kill would (the pool's tests)."""
    import os
    os._exit(3)


JOBS = {"puzzle": puzzle, "preview": preview, "made": made, "render": render,
        "subject": subject, "puzzle_set": puzzle_set, "book_item": book_item,
        "book_pdf": book_pdf, "sleep": sleep, "crash": crash}
