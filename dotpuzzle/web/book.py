"""``POST /api/book``: several photos into one book, as ``dotpuzzle batch --book`` makes it.

The photos are made one after another on the pool (the request holds one place in it, as any
other, once its photos are in); a photo that cannot be made is left out and named in the
answer, as batch does. With ``Accept: application/x-ndjson`` the answer is a stream of JSON
lines, one per photo made (``{"done": i, "total": n, "name": ..., "ok": ...}``), then
``{"done": n, "total": n, "pdf": BASE64, "skipped": [...]}``, or ``{"error": ...}`` if the
book cannot be made; else the book's PDF itself, the photos left out in the header
``X-Dotpuzzle-Skipped`` (JSON).
"""
from __future__ import annotations

import base64
import json
import shutil
import tempfile
from pathlib import Path

from starlette.background import BackgroundTask
from starlette.responses import StreamingResponse

from . import answers as web
from . import options as opt
from .pool import JobError


def _photos(form, cap):
    photos = [f for f in form.files if f.field == "photo"]
    if not photos:
        raise web.Refused(400, "no photos: send them as file fields named 'photo'", "photo")
    if len(photos) > web.MAX_BOOK_PHOTOS:
        raise web.Refused(400, f"at most {web.MAX_BOOK_PHOTOS} photos in one book", "photo")
    for f in photos:
        if f.size > cap:
            raise web.Refused(413, f"{f.name}: larger than {cap // (1024 * 1024)} MB", "photo")
    return photos


async def _events(pool, photos, opts, work_size, folder, title, cover):
    """The book's progress, one dict per photo, and then the book (or an error)."""
    n = len(photos)
    yield {"done": 0, "total": n}
    made, skipped = [], []
    for i, f in enumerate(photos):
        key = f"p{i + 1}"
        try:
            made.append(await pool.run("book_item", str(f.path), f.name, opts, work_size,
                                       str(folder), key))
            ok = True
        except JobError as e:
            if e.kind == "internal":
                raise
            skipped.append({"name": f.name, "error": e.message})
            ok = False
        yield {"done": i + 1, "total": n, "name": f.name, "ok": ok}
    if not made:
        raise web.Refused(400, "no photo could be made into a puzzle: " +
                          "; ".join(s["error"] for s in skipped), "photo")
    pdf = await pool.run("book_pdf", str(folder), made, title, cover)
    yield {"done": n, "total": n, "pdf": pdf, "skipped": skipped}


async def _lines(events, cleanup):
    try:
        async for ev in events:
            if "pdf" in ev:
                ev = dict(ev, pdf=base64.b64encode(ev["pdf"]).decode())
            yield json.dumps(ev) + "\n"
    except Exception as e:  # noqa: BLE001 - the stream's last line says what went wrong
        r = web.refused(e)
        yield json.dumps({"error": r.message, "field": r.field, "status": r.status}) + "\n"
    finally:
        cleanup()


async def _whole(events, cleanup):
    try:
        last = None
        async for ev in events:
            last = ev
        r = web.pdf_response(last["pdf"], "book")
        # the photos left out, each with its reason (JSON, ASCII as headers need)
        r.headers["x-dotpuzzle-skipped"] = json.dumps(last["skipped"])
        return r
    finally:
        cleanup()


async def book(request):
    """POST /api/book: the book's PDF, or its progress as JSON lines."""
    st = request.app.state
    folder = Path(tempfile.mkdtemp(prefix="req-", dir=st.tmp_root))
    ticket = []                     # the pool's place, taken once the photos are in

    def cleanup():
        shutil.rmtree(folder, ignore_errors=True)
        while ticket:
            ticket.pop().release()
    try:
        form = await web.form(request, folder, web.MAX_BOOK_UPLOAD, web.MAX_BOOK_PHOTOS + 1)
        ticket.append(st.pool.admit())
        photos = _photos(form, st.max_upload)
        opts, _ = web.parse(form, opt.FIELDS + opt.BOOK_FIELDS, st.sets, st.subject_model)
        title, cover = web.book_fields(form)
        events = _events(st.pool, photos, opts, st.work_size, folder, title, cover)
        if "application/x-ndjson" in request.headers.get("accept", ""):
            return StreamingResponse(_lines(events, cleanup), media_type="application/x-ndjson",
                                     headers={"cache-control": "no-store"},
                                     background=BackgroundTask(cleanup))
        return await _whole(events, cleanup)
    except Exception as e:  # noqa: BLE001 - every failure is answered as JSON
        cleanup()
        r = web.refused(e)
        return web.error_response(r.status, r.message, r.field, r.headers)
