"""How the web server answers: errors as JSON, the request's folder and form, PDF downloads."""
from __future__ import annotations

import contextlib
import logging
import shutil
import tempfile
from pathlib import Path
from urllib.parse import quote

from starlette.requests import ClientDisconnect
from starlette.responses import JSONResponse, Response

from ..errors import DotpuzzleError, InputError
from . import options as opt
from .pool import Busy, ClientGone, JobError, Timeout, WorkerLost
from .upload import MB, UploadError, read_form

log = logging.getLogger("dotpuzzle.web")

#: Photos in one book, and the book's upload cap (each photo is still capped at MAX_UPLOAD).
MAX_BOOK_PHOTOS = 30
MAX_BOOK_UPLOAD = 100 * MB
#: Request bodies read at once. Uploads arrive before a request asks the pool for a place, so
#: slow clients hold no worker; this bounds the disk and files they may hold meanwhile.
MAX_READING = 32


class Refused(Exception):
    """An answer other than 200, as JSON."""

    def __init__(self, status, message, field=None, headers=None):
        super().__init__(message)
        self.status, self.message, self.field, self.headers = status, message, field, headers


def error_response(status, message, field=None, headers=None) -> JSONResponse:
    body = {"error": message}
    if field:
        body["field"] = field
    return JSONResponse(body, status, headers={"cache-control": "no-store", **(headers or {})})


def refused(e: Exception) -> Refused:
    """Any failure of a request as the answer the client gets."""
    if isinstance(e, Refused):
        return e
    if isinstance(e, ClientGone):
        return Refused(499, "the client left before its turn")
    if isinstance(e, ClientDisconnect):     # not the server's fault: the request's log line
        return Refused(499, "the client left during its upload")
    if isinstance(e, Busy):
        return Refused(503, f"The server is busy making other puzzles; try again in "
                            f"{e.retry_after} s.", None, {"retry-after": str(e.retry_after)})
    if isinstance(e, UploadError):          # 408, 413: the rest of the body is not read,
        close = {"connection": "close"} if e.status in (408, 413) else None   # nor waited for
        return Refused(e.status, e.message, e.field, close)
    if isinstance(e, DotpuzzleError):
        field = e.param or ("photo" if isinstance(e, InputError) else None)
        return Refused(400, opt.say(e), field)
    if isinstance(e, JobError):
        if e.kind == "internal":
            return Refused(500, f"internal error: {e.message}")
        return Refused(400, e.message, e.param or ("photo" if e.kind == "input" else None))
    if isinstance(e, Timeout):
        return Refused(503, str(e), None, {"retry-after": "5"})
    if isinstance(e, WorkerLost):
        return Refused(500, str(e))
    log.exception("internal error")
    return Refused(500, f"internal error: {type(e).__name__}")


# -- the request's folder and form ---------------------------------------------------------

@contextlib.contextmanager
def folder(request):
    """The request's own temporary folder, removed afterwards whatever happens."""
    folder = Path(tempfile.mkdtemp(prefix="req-", dir=request.app.state.tmp_root))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def photo(form, name="photo"):
    f = form.file(name)
    if f is None:
        raise Refused(400, "no photo: send it as the file field 'photo'", "photo")
    if f.size == 0:
        raise Refused(400, f"{f.name}: empty file", "photo")
    return f


def parse(form, known=opt.FIELDS, sets=(), model=None):
    mask = form.file("mask")
    fields = {k: v for k, v in form.fields.items() if k not in opt.BOOK_FIELDS}
    return opt.parse(fields, has_mask=mask is not None, known=known, sets=sets,
                     model=model), mask


@contextlib.contextmanager
def reading(request):
    """Room for one more body being read, or :class:`Refused` 503 at once."""
    st = request.app.state
    if st.reading >= MAX_READING:
        raise Refused(503, "too many uploads are arriving at once; try again in a few seconds",
                      None, {"retry-after": "5"})
    st.reading += 1
    try:
        yield
    finally:
        st.reading -= 1


async def form(request, where, max_bytes=None, max_files=2):
    """The request's form read into ``where``, within the app's caps and time limit."""
    st = request.app.state
    with reading(request):
        return await read_form(request, where, max_bytes or st.max_upload, max_files,
                               st.body_seconds)


async def answer(request, work, max_bytes=None, max_files=2):
    """Read the request's form into its folder, then admit it and run ``work(form, folder)``.

    The body is read (capped, time-limited) before the pool is asked for a place: a slow
    upload holds no worker place, so it cannot keep other requests out.
    """
    pool = request.app.state.pool
    try:
        with folder(request) as where:
            got = await form(request, where, max_bytes, max_files)
            with pool.admit():
                return await work(got, where)
    except Exception as e:  # noqa: BLE001 - every failure is answered as JSON
        r = refused(e)
        return error_response(r.status, r.message, r.field, r.headers)


def query(request):
    """``?format=pdf|json|png`` and ``&page=1|2`` of /api/puzzle, checked."""
    fmt = request.query_params.get("format", "pdf").lower()
    if fmt not in ("pdf", "json", "png"):
        raise Refused(400, f"format {fmt}: choose pdf, json or png", "format")
    page = request.query_params.get("page", "1")
    if page not in ("1", "2"):
        raise Refused(400, f"page {page}: choose 1 (the worksheet) or 2 (the answer key)",
                      "page")
    return fmt, int(page)


def pdf_response(data: bytes, stem: str) -> Response:
    stem = "".join(c for c in stem if c not in '\\/"\r\n') or "puzzle"
    ascii_stem = stem.encode("ascii", "replace").decode().replace("?", "_")
    disp = f"attachment; filename=\"{ascii_stem}.pdf\"; filename*=UTF-8''{quote(stem)}.pdf"
    return Response(data, media_type="application/pdf",
                    headers={"content-disposition": disp, "cache-control": "no-store"})


def stem(name):
    return Path(name).stem or "puzzle"


def book_fields(form):
    title = (form.fields.get("book_title") or "").strip() or "Connect the dots"
    if len(title) > opt.MAX_TITLE:
        raise Refused(400, f"book_title: longer than {opt.MAX_TITLE} characters", "book_title")
    from ..drawing.fonts import check_printable
    check_printable(title, "book_title")          # the cover's title: no empty boxes
    cover = (form.fields.get("cover") or "").strip().lower()
    if cover not in ("", "0", "1", "true", "false", "on", "off", "yes", "no"):
        raise Refused(400, f"cover {cover}: choose true or false", "cover")
    return title, cover in ("1", "true", "on", "yes")
