"""The web server: a Starlette app over the engine's worker pool (CONTRACT.md, the web page).

Routes::

    GET  /               the page (HTML, script and style served from the package)
    GET  /static/NAME    the page's script, style and icon
    GET  /healthz        200 "ok"
    GET  /api/options    what the form offers: templates, difficulties, limits
    POST /api/puzzle     photo + options -> PDF (?format=json: make's --json; ?format=png&page=1|2)
    POST /api/preview    photo + options -> both pages as PNG (base64) and a summary, as JSON
    POST /api/subject    photo (+ subject) -> the subject found and its outline (JSON)
    POST /api/set        photo + options -> one PDF: the photo at every level, easy to hard
    POST /api/book       photos + options -> one book PDF; with ``Accept: application/x-ndjson``
                         a line of progress per photo, then the PDF (base64)

Every error is JSON ``{"error": "...", "field": "..."}``: 400 a bad photo or option (``field``
names the form field), 403 a request from another site's page (its ``Origin`` not this
server's), 408 an upload that took longer than its time limit, 413 an upload over the cap,
503 every worker busy (Retry-After) or a
job stopped at the time limit, 500 an internal error; never a traceback.
"""
from __future__ import annotations

import base64
import contextlib
import json
import logging
import shutil
import tempfile
import time
from importlib import resources
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route

from . import answers as ans
from . import cache
from . import options as opt
from .book import book
from .pool import Pool
from .upload import BODY_SECONDS, MAX_UPLOAD
from .work import PNG_DPI, PREVIEW_DPI

log = logging.getLogger("dotpuzzle.web")

STATIC = {"index.html": "text/html; charset=utf-8", "app.js": "text/javascript; charset=utf-8",
          "app.css": "text/css; charset=utf-8", "icon.svg": "image/svg+xml"}
SECURITY_HEADERS = [
    (b"content-security-policy",
     b"default-src 'self'; img-src 'self' blob: data:; object-src 'none'; base-uri 'none'; "
     b"frame-ancestors 'none'; form-action 'self'"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
]


# -- endpoints -----------------------------------------------------------------------------

async def puzzle(request: Request):
    """POST /api/puzzle: the PDF, its JSON or a page as PNG (``&dpi=``: at that resolution);
    what was made for the same photo and options before is answered from the store."""
    async def work(form, folder):
        fmt, page = ans.query(request)
        dpi = _dpi(request)
        photo = ans.photo(form)
        r = await _request_of(request, form, photo)
        if fmt == "png":
            png = await cache.page_png(request.app.state, r, page, dpi,
                                       gone=request.is_disconnected)
            return Response(png, media_type="image/png", headers={"cache-control": "no-store"})
        out = await cache.made(request.app.state, r, gone=request.is_disconnected)
        if fmt == "json":
            return Response(out["json"], media_type="application/json",
                            headers={"cache-control": "no-store"})
        return ans.pdf_response(out["pdf"], ans.stem(photo.name))
    return await ans.answer(request, work)


#: The resolutions a page may be asked at (``?format=png&dpi=``): the enlarged view's 200
#: reads every number; 300 is print quality.
DPI_RANGE = (30, 300)


def _dpi(request) -> int:
    text = request.query_params.get("dpi", str(PNG_DPI))
    lo, hi = DPI_RANGE
    if not (text.isdigit() and lo <= int(text) <= hi):
        raise ans.Refused(400, f"dpi {text}: must be a whole number in {lo}..{hi}", "dpi")
    return int(text)


async def _request_of(request: Request, form, photo):
    """The request's photo and options as the server's store keys them (web/cache.py)."""
    opts, mask = ans.parse(form, sets=request.app.state.sets,
                           model=request.app.state.subject_model)
    return await cache.request_of(request.app.state, photo, opts, mask)


async def preview(request: Request):
    """POST /api/preview: both pages as PNG data URLs, and the puzzle's summary."""
    async def work(form, folder):
        photo = ans.photo(form)
        r = await _request_of(request, form, photo)
        out = await cache.made(request.app.state, r, gone=request.is_disconnected)
        summary = dict(out["summary"])
        for key, page in (("worksheet", 1), ("key", 2)):
            png = out["pages"].get((page, PREVIEW_DPI)) or await cache.page_png(
                request.app.state, r, page, PREVIEW_DPI, gone=request.is_disconnected)
            summary[key] = "data:image/png;base64," + base64.b64encode(png).decode()
        return JSONResponse(summary, headers={"cache-control": "no-store"})
    return await ans.answer(request, work)


async def subject(request: Request):
    """POST /api/subject: the subject found on the photo (for its subject option) and its
    outline, an SVG path in photo pixels; the page asks it once per photo."""
    async def work(form, folder):
        photo = ans.photo(form)
        r = await _request_of(request, form, photo)
        out = await cache.subject(request.app.state, r, gone=request.is_disconnected)
        return JSONResponse(out, headers={"cache-control": "no-store"})
    return await ans.answer(request, work)


async def puzzle_set(request: Request):
    """POST /api/set: one photo at every detail level, easy to hard, in one PDF (kept for
    the next request of the same photo and options)."""
    async def work(form, folder):
        photo = ans.photo(form)
        opts, mask = ans.parse(form, opt.FIELDS + opt.BOOK_FIELDS, request.app.state.sets,
                               request.app.state.subject_model)
        title, cover = ans.book_fields(form)
        st = request.app.state
        r = await cache.request_of(st, photo, opts, mask)

        async def make():
            found = st.cache.get(r.subject)
            data = await st.pool.run(
                "puzzle_set", str(photo.path), photo.name, opts, st.work_size, str(folder),
                title, cover, mask and str(mask.path), found and found[0],
                gone=request.is_disconnected)
            return data, len(data)
        data = await st.cache.get_or_make(("set", r.key, title, cover), make)
        return ans.pdf_response(data, ans.stem(photo.name) + "-set")
    return await ans.answer(request, work)


async def healthz(request: Request):
    return PlainTextResponse("ok", headers={"cache-control": "no-store"})


async def api_options(request: Request):
    """GET /api/options: what the form offers, so the page never hard-codes it."""
    from ..puzzle.template import DIFFICULTY_DOTS, MAX_DOTS, builtin_names, load_template
    from ..subject.zoo import shipped_model
    st = request.app.state
    templates = []
    for name in builtin_names():
        t = load_template(name)
        templates.append({"name": name, "description": t.description, "page": t.page,
                          "orientation": t.orientation, "difficulty": t.difficulty,
                          "level": t.level})
    return JSONResponse({
        "templates": templates, "difficulties": {k: list(v[:3]) for k, v in
                                                       DIFFICULTY_DOTS.items()},
        "max_dots": MAX_DOTS, "pages": ["a4", "letter"],
        "orientations": ["auto", "portrait", "landscape"], "jumps": list(opt.JUMPS),
        "levels": 3, "max_upload": st.max_upload, "max_book_photos": ans.MAX_BOOK_PHOTOS,
        "engine_takes": {k: opt.engine_takes(k) for k in ("subject", "jumps")},
        "subject_models": opt.models_here(st.subject_model),
        "subject_model": (st.subject_model or shipped_model()).name,
        "workers": st.pool.size})


def _static_text(name):
    return (resources.files("dotpuzzle.web") / "static" / name).read_bytes()


async def static(request: Request):
    name = request.path_params.get("name", "index.html")
    if name not in STATIC:
        raise HTTPException(404)
    return Response(request.app.state.static[name], media_type=STATIC[name],
                    headers={"cache-control": "no-cache"})


async def _http_error(request, exc: HTTPException):
    words = {404: "no such page", 405: "method not allowed here"}
    return ans.error_response(exc.status_code, words.get(exc.status_code, exc.detail))


# -- the app -------------------------------------------------------------------------------

_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def _origin(url: str):
    """``(scheme, host, port)`` of an origin or URL; None for ``null`` or one that is not."""
    try:
        u = urlsplit(url.strip().lower())
        return (u.scheme, u.hostname, u.port or _PORTS.get(u.scheme)) if u.hostname else None
    except ValueError:
        return None


def same_origin(scope) -> bool:
    """Does the request come from this server's own page, or from no page at all?

    A browser says which page sent a request in ``Origin`` (on every POST, same-origin ones
    included); a request without one (curl, a script, the CLI) is no other site's. The
    server's own origin is the scheme it was reached by and the Host the client asked for.
    """
    headers = dict(scope.get("headers") or [])
    if b"origin" not in headers:
        return True
    own = _origin(f"{scope.get('scheme', 'http')}://{headers.get(b'host', b'').decode('latin-1')}")
    return own is not None and _origin(headers[b"origin"].decode("latin-1")) == own


class _LogAndHeaders:
    """One structured log line per request, the security headers on every answer, and the
    guards: the Host a loopback server answers to, and requests from other sites refused."""

    def __init__(self, app, allowed_hosts=None):
        self.app = app
        self.allowed = {h.lower() for h in allowed_hosts} if allowed_hosts else None

    def _host_ok(self, scope):
        if self.allowed is None:
            return True
        host = dict(scope.get("headers") or []).get(b"host", b"").decode("latin-1").lower()
        name = host.rsplit("]", 1)[0] + "]" if host.startswith("[") else host.split(":")[0]
        return name in self.allowed

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        app = self.app
        if not self._host_ok(scope):
            app = ans.error_response(
                400, "this page answers only at the address it was started on (localhost)")
        elif not same_origin(scope):    # another site's page: it must not make us work
            app = ans.error_response(403, "requests from another web site's page are refused: "
                                          "use this server's own page")
        seen = {"status": 500, "size": 0, "upload": 0}

        async def recv():
            msg = await receive()
            seen["upload"] += len(msg.get("body", b""))
            return msg

        async def snd(msg):
            if msg["type"] == "http.response.start":
                seen["status"] = msg["status"]
                msg = dict(msg, headers=list(msg.get("headers", [])) + SECURITY_HEADERS)
            elif msg["type"] == "http.response.body":
                seen["size"] += len(msg.get("body", b""))
            await send(msg)
        try:
            await app(scope, recv, snd)
        finally:
            log.info(json.dumps({"method": scope["method"], "path": scope["path"],
                                 "status": seen["status"],
                                 "seconds": round(time.perf_counter() - t0, 3),
                                 "size": seen["size"], "upload": seen["upload"]}))


def create_app(workers=None, queue=None, timeout=60.0, work_size=1024, max_upload=MAX_UPLOAD,
               tmp_root=None, allowed_hosts=None, warm=True, sets=(), paper=False,
               body_seconds=BODY_SECONDS, subject_model=None,
               cache_bytes=cache.MAX_BYTES) -> Starlette:
    """The web app (start it with uvicorn, or :func:`dotpuzzle.web.serve`).

    Parameters
    ----------
    workers, queue, timeout, warm
        The engine's pool (:class:`~dotpuzzle.web.pool.Pool`).
    work_size : int
        The long side photos are processed at (the CLI's ``--work-size``; default 1024).
    sets : list of str
        Parameter overrides for every puzzle, ``NAME=VALUE`` as the CLI's ``--set``.
    paper : bool
        The paper's parameters and algorithms for every puzzle (``--paper``, docs/paper.md):
        :func:`dotpuzzle.params.paper_sets` go before ``sets``, which still win.
    subject_model : str or SubjectModel, optional
        The model every puzzle finds its subject with (``--subject-model``; default the
        shipped one): resolved, and a known one downloaded, here, before the workers start
        (each loads it as it starts); a request never downloads.
    max_upload : int
        Bytes one request may upload.
    body_seconds : float
        Seconds one request's body may take to arrive (408 past it). Bodies are read before
        the pool is asked for a place, so a slow client holds no worker meanwhile.
    tmp_root : path, optional
        Where request folders go (default: a new folder under the system's temporary one,
        removed when the app stops).
    allowed_hosts : list of str, optional
        Host headers to answer (a guard against DNS rebinding on loopback); default any.
    cache_bytes : int
        The bound of the store of work done per photo and options (web/cache.py).
    """
    from .. import api
    from ..params import paper_sets
    from ..subject.zoo import resolve_model
    sets = (paper_sets() if paper else ()) + tuple(sets)
    api.params_from(sets)                    # a bad --set is refused before anything starts
    model = None if subject_model is None else resolve_model(subject_model)
    pool = Pool(workers, queue, timeout, warm, models=() if model is None else (model,))

    @contextlib.asynccontextmanager
    async def lifespan(app):
        own = tmp_root is None
        app.state.tmp_root = tempfile.mkdtemp(prefix="dotpuzzle-web-") if own else tmp_root
        try:
            await pool.start()
            try:
                yield
            finally:
                await pool.close()
        finally:
            if own:
                shutil.rmtree(app.state.tmp_root, ignore_errors=True)

    routes = [Route("/", static), Route("/static/{name}", static),
              Route("/healthz", healthz), Route("/api/options", api_options),
              Route("/api/puzzle", puzzle, methods=["POST"]),
              Route("/api/preview", preview, methods=["POST"]),
              Route("/api/subject", subject, methods=["POST"]),
              Route("/api/set", puzzle_set, methods=["POST"]),
              Route("/api/book", book, methods=["POST"])]
    app = Starlette(routes=routes, lifespan=lifespan,
                    exception_handlers={HTTPException: _http_error})
    app.state.pool = pool
    app.state.cache = cache.Cache(cache_bytes)
    app.state.work_size = int(work_size)
    app.state.sets = tuple(sets)
    app.state.subject_model = model
    app.state.max_upload = int(max_upload)
    app.state.body_seconds = float(body_seconds)
    app.state.reading = 0                    # bodies being read now (answers.MAX_READING)
    app.state.static = {name: _static_text(name) for name in STATIC}
    app.add_middleware(_LogAndHeaders, allowed_hosts=allowed_hosts)
    return app

