"""How the web server answers: errors as JSON, the request's folder and form, PDF downloads."""
from __future__ import annotations

import contextlib
import logging
import shutil
import tempfile
from pathlib import Path
from urllib.parse import quote

from starlette.responses import JSONResponse, Response

from ..errors import DotpuzzleError, InputError
from . import options as opt
from .pool import Busy, ClientGone, JobError, Timeout, WorkerLost
from .upload import MB, UploadError, read_form

log = logging.getLogger("dotpuzzle.web")

#: Photos in one book, and the book's upload cap (each photo is still capped at MAX_UPLOAD).
MAX_BOOK_PHOTOS = 30
MAX_BOOK_UPLOAD = 100 * MB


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
    if isinstance(e, Busy):
        return Refused(503, f"The server is busy making other puzzles; try again in "
                            f"{e.retry_after} s.", None, {"retry-after": str(e.retry_after)})
    if isinstance(e, UploadError):
        return Refused(e.status, e.message, e.field)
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


async def answer(request, work, max_bytes=None, max_files=2):
    """Admit the request, read its form into its folder, run ``work(form, folder)``."""
    pool = request.app.state.pool
    try:
        with pool.admit(), folder(request) as where:
            form = await read_form(request, where, max_bytes or request.app.state.max_upload,
                                   max_files)
            return await work(form, where)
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
    cover = (form.fields.get("cover") or "").strip().lower()
    if cover not in ("", "0", "1", "true", "false", "on", "off", "yes", "no"):
        raise Refused(400, f"cover {cover}: choose true or false", "cover")
    return title, cover in ("1", "true", "on", "yes")
