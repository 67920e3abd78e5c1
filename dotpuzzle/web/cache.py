"""The work done for a photo and options, kept in the server's memory for the next request of
the same: a download right after a preview is answered at once, without a worker.

What is kept, in one least-recently-used store bounded in bytes (:class:`Cache`):

- ``made``: for a photo (sha256 of its bytes), its client name, the work size and the
  normalised options (:class:`~dotpuzzle.web.options.Options`, and the mask's sha256), what
  :func:`dotpuzzle.web.work.made` made once: the PDF (``make``'s bytes), ``make --json``'s
  body, both preview pages, the summary the page shows and the puzzle, pickled, from which a
  worker draws the pages at other resolutions (``render``);
- ``png``: those pages (``?format=png``, the enlarged view);
- ``subject``: the subject found for a photo and subject option (pickled, with its outline
  for the page), passed to every job of that photo, so that its mask is found once whatever
  the layout options and whichever worker runs the job;
- ``set``: the set's PDF.

Two requests for the same entry at once share one job (the second waits for the first).
Nothing is written to disk; the store is dropped with the server.
"""
from __future__ import annotations

import asyncio
import collections
import dataclasses
import hashlib

from .pool import ClientGone

MB = 1024 * 1024
#: The store's default bound: about a hundred photos' work at 1024 px.
MAX_BYTES = 128 * MB
#: The options that change only the layout, not the subject found on the photo.
LAYOUT = frozenset({"level", "dots", "difficulty", "template", "title", "page", "orientation",
                    "start", "end", "seed"})


class Cache:
    """Values by key, least recently used dropped first once they pass ``max_bytes``.

    Parameters
    ----------
    max_bytes : int
        The bound on the sizes given to :meth:`put` (a value larger than it is not kept).
    """

    def __init__(self, max_bytes: int = MAX_BYTES):
        self.max_bytes = int(max_bytes)
        self.bytes = 0
        self.hits = self.misses = 0
        self._data: collections.OrderedDict = collections.OrderedDict()
        self._pending: dict = {}

    def __len__(self):
        return len(self._data)

    def __contains__(self, key):
        return key in self._data

    def get(self, key, default=None):
        if key not in self._data:
            return default
        self._data.move_to_end(key)
        return self._data[key][0]

    def put(self, key, value, size: int):
        """Keep ``value`` (``size`` bytes) under ``key``, dropping the oldest past the bound."""
        if key in self._data:
            self.bytes -= self._data.pop(key)[1]
        if size > self.max_bytes:
            return
        self._data[key] = (value, size)
        self.bytes += size
        while self.bytes > self.max_bytes:
            _, (_, s) = self._data.popitem(last=False)
            self.bytes -= s

    async def get_or_make(self, key, make):
        """The value under ``key``, or ``await make()`` -> ``(value, size)`` kept under it.

        A request for a key being made waits for that job instead of starting another; if
        that job's client left before it ran, this one makes it.
        """
        while True:
            if key in self._data:
                self.hits += 1
                return self.get(key)
            fut = self._pending.get(key)
            if fut is None:
                break
            try:
                return await asyncio.shield(fut)
            except asyncio.CancelledError:
                if not fut.cancelled():
                    raise                       # this request itself was cancelled
            except ClientGone:
                pass                            # that job's client left before it ran
        self.misses += 1
        fut = asyncio.get_running_loop().create_future()
        fut.add_done_callback(lambda f: f.cancelled() or f.exception())   # none unretrieved
        self._pending[key] = fut
        try:
            value, size = await make()
        except asyncio.CancelledError:
            fut.cancel()
            raise
        except BaseException as e:
            fut.set_exception(e)
            raise
        finally:
            self._pending.pop(key, None)
        self.put(key, value, size)
        fut.set_result(value)
        return value


# -- keys ----------------------------------------------------------------------------------

def digest(path) -> str:
    """sha256 of a file's bytes (an upload: at most the server's cap)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def made_key(photo_sha, name, work_size, opts, mask_sha=None) -> tuple:
    """The key of one photo's puzzle with these options: every option, normalised as
    :func:`~dotpuzzle.web.options.parse` gives them, and the client's file name (the title
    and the JSON's ``source.path`` come from it)."""
    return ("made", photo_sha, name, int(work_size), repr(opts), mask_sha)


def subject_key(photo_sha, work_size, opts, mask_sha=None) -> tuple:
    """The key of a photo's subject: the options that are not the layout's (the subject
    option, the server's ``--set``, any option a newer engine adds)."""
    rest = {f.name: getattr(opts, f.name) for f in dataclasses.fields(opts)
            if f.name not in ("make", "levels", "jumps")}
    rest["make"] = {k: v for k, v in opts.make.items() if k not in LAYOUT}
    rest["subject"] = rest.get("subject") or "auto"
    return ("subject", photo_sha, int(work_size), repr(sorted(rest.items())), mask_sha)


# -- the server's side: a request's work, from the store or a worker ------------------------

@dataclasses.dataclass(frozen=True)
class Query:
    """One request's photo and options, with their keys (:func:`request_of`)."""

    path: str            # the upload, in the request's folder
    name: str            # the client's file name
    opts: object         # Options
    mask: str | None     # the uploaded mask's path
    mask_name: str | None  # and the client's name for it
    key: tuple           # made_key
    subject: tuple       # subject_key


async def request_of(state, photo, opts, mask=None) -> Query:
    """The request's keys (the photo and mask hashed off the event loop)."""
    sha = await asyncio.to_thread(digest, photo.path)
    mask_sha = None if mask is None else await asyncio.to_thread(digest, mask.path)
    return Query(str(photo.path), photo.name, opts, mask and str(mask.path), mask and mask.name,
                 made_key(sha, photo.name, state.work_size, opts, mask_sha),
                 subject_key(sha, state.work_size, opts, mask_sha))


async def made(state, r: Query, gone=None, dpi=None) -> dict:
    """What :func:`dotpuzzle.web.work.made` makes of the request (its pages at ``dpi``,
    default the previews'): kept, or made by a worker (with the photo's subject, when it
    was found already)."""
    async def make():
        found = state.cache.get(r.subject)
        out = await state.pool.run("made", r.path, r.name, r.opts, state.work_size, r.mask,
                                   found and found[0], mask_name=r.mask_name,
                                   **({} if dpi is None else {"dpi": dpi}), gone=gone)
        if out["subject"] is not None and found is None:
            state.cache.put(r.subject, (out["subject"], None), len(out["subject"]))
        from starlette.responses import JSONResponse
        value = {"pdf": out["pdf"], "json": JSONResponse(out["json"]).body,
                 "summary": out["summary"], "pages": out["pages"], "puzzle": out["puzzle"]}
        size = len(value["pdf"]) + len(value["json"]) + len(value["puzzle"]) + \
            sum(map(len, value["pages"].values())) + 4096
        return value, size
    return await state.cache.get_or_make(r.key, make)


async def page_png(state, r: Query, page: int, dpi: int, gone=None) -> bytes:
    """A page of the request's puzzle as PNG at ``dpi``: kept, made with the puzzle (one
    job) when the puzzle is not made yet, or drawn by a worker from the puzzle kept (never
    made again)."""
    key = ("png", r.key, page, dpi)
    if key in state.cache:
        state.cache.hits += 1
        return state.cache.get(key)
    fresh = r.key not in state.cache and r.key not in state.cache._pending
    got = await made(state, r, gone, dpi if fresh else None)
    if (page, dpi) in got["pages"]:
        return got["pages"][(page, dpi)]

    async def make():
        png = await state.pool.run("render", got["puzzle"], page, dpi, gone=gone)
        return png, len(png)
    return await state.cache.get_or_make(key, make)


async def subject(state, r: Query, gone=None) -> dict:
    """The photo's subject for the request's subject option, and its outline (JSON); a
    subject a puzzle's job found already is only outlined."""
    kept = state.cache.get(r.subject)
    if kept is not None and kept[1] is not None:
        state.cache.hits += 1
        return kept[1]
    found, out = await state.pool.run("subject", r.path, r.name, r.opts, state.work_size,
                                      r.mask, kept and kept[0], mask_name=r.mask_name,
                                      gone=gone)
    state.cache.put(r.subject, (found, out), len(found) + len(out["outline"]) + 1024)
    return out
