"""Uploads read as they stream in, into the request's own folder, with caps counted on the way.

A multipart/form-data body is parsed chunk by chunk (python-multipart's push parser); each file
is written to ``upload-<i>`` in the request's temporary folder under a name the server picks,
so nothing the client sends names a path on the server. The whole body is capped while it
streams: past the cap the request is refused (413) before the rest is read; and it is
time-limited: a body still coming after ``seconds`` is refused (408), so a client that sends a
byte a second holds nothing for long.
"""
from __future__ import annotations

import asyncio
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

MB = 1024 * 1024
#: The largest upload of one request (photos and fields together).
MAX_UPLOAD = 25 * MB
MAX_FIELD_BYTES = 16 * 1024
MAX_PARTS = 64
#: Seconds one request's body may take to arrive (a whole upload, photos and fields).
BODY_SECONDS = 120.0


class UploadError(Exception):
    """A request body that cannot be taken: ``status`` 400 or 413, ``field`` the form field."""

    def __init__(self, status: int, message: str, field: str | None = None):
        super().__init__(message)
        self.status = status
        self.message = message
        self.field = field


@dataclass
class UploadedFile:
    field: str
    name: str          # the client's file name, for titles and messages only
    path: Path         # where the server wrote it, chosen by the server
    size: int = 0


@dataclass
class Form:
    fields: dict = field(default_factory=dict)    # name -> value (the last one given)
    files: list = field(default_factory=list)     # UploadedFile, in the order sent

    def file(self, name):
        return next((f for f in self.files if f.field == name), None)


def client_name(filename: str) -> str:
    """A file name the client gave, as a bare name fit for a title: no folders, no controls."""
    base = filename.replace("\\", "/").rsplit("/", 1)[-1]
    base = "".join(c for c in base if unicodedata.category(c)[0] != "C").strip()
    return base[:120] or "photo"


def _boundary(content_type: str):
    from python_multipart.multipart import parse_options_header
    kind, opts = parse_options_header(content_type or "")
    if kind != b"multipart/form-data" or not opts.get(b"boundary"):
        raise UploadError(400, "send the photo as multipart/form-data (a form with a file "
                               "field named photo)", "photo")
    return opts[b"boundary"]


def _cap_text(limit):
    return f"{limit // MB} MB" if limit % MB == 0 else f"{limit} bytes"


class _Parser:
    """The python-multipart callbacks: fields into a dict, files onto disk."""

    def __init__(self, folder: Path, max_files: int):
        self.folder = folder
        self.max_files = max_files
        self.form = Form()
        self.parts = 0
        self._hname = b""
        self._hval = b""
        self._disp = b""
        self._name = ""
        self._data = bytearray()
        self._file = None
        self._out = None

    def on_part_begin(self):
        self.parts += 1
        if self.parts > MAX_PARTS:
            raise UploadError(400, f"too many form fields (at most {MAX_PARTS})")
        self._disp, self._data, self._file = b"", bytearray(), None

    def on_header_field(self, data, start, end):
        self._hname += data[start:end]

    def on_header_value(self, data, start, end):
        self._hval += data[start:end]

    def on_header_end(self):
        if self._hname.lower() == b"content-disposition":
            self._disp = self._hval
        self._hname, self._hval = b"", b""

    def on_headers_finished(self):
        """A part's headers are in: a field, or a file opened under the server's name."""
        from python_multipart.multipart import parse_options_header
        _, opts = parse_options_header(self._disp)
        if b"name" not in opts:
            raise UploadError(400, "a form part without a name")
        self._name = opts[b"name"].decode("utf-8", "replace")
        if b"filename" in opts:
            if sum(1 for _ in self.form.files) >= self.max_files:
                raise UploadError(400, f"too many files (at most {self.max_files})", self._name)
            i = len(self.form.files)
            self._file = UploadedFile(self._name, client_name(
                opts[b"filename"].decode("utf-8", "replace")), self.folder / f"upload-{i}")
            self._out = open(self._file.path, "wb")

    def on_part_data(self, data, start, end):
        if self._file is not None:
            self._out.write(data[start:end])
            self._file.size += end - start
            return
        if len(self._data) + end - start > MAX_FIELD_BYTES:
            raise UploadError(400, f"longer than {MAX_FIELD_BYTES // 1024} KB", self._name)
        self._data += data[start:end]

    def on_part_end(self):
        if self._file is not None:
            self._out.close()
            self._out = None
            self.form.files.append(self._file)
        else:
            self.form.fields[self._name] = self._data.decode("utf-8", "replace")

    def close(self):
        if self._out is not None:
            self._out.close()


async def read_form(request, folder, max_bytes: int = MAX_UPLOAD, max_files: int = 2,
                    seconds: float = BODY_SECONDS) -> Form:
    """The request's form, its files written into ``folder``.

    Raises
    ------
    UploadError
        413 when the body passes ``max_bytes`` (said by Content-Length, or counted while it
        streams), 408 when it has not all come within ``seconds``, 400 when it is not a
        well-formed multipart form.
    """
    try:
        async with asyncio.timeout(seconds):
            return await _read_form(request, folder, max_bytes, max_files)
    except TimeoutError:
        raise UploadError(408, f"the upload took longer than {seconds:g} s to arrive; send it "
                               f"again (a smaller photo, or a faster connection)",
                          "photo") from None


async def _read_form(request, folder, max_bytes, max_files) -> Form:
    from python_multipart.exceptions import FormParserError
    from python_multipart.multipart import MultipartParser

    cap = _cap_text(max_bytes)
    too_big = UploadError(413, f"the upload is larger than {cap}; send a smaller photo",
                          "photo")
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > max_bytes:
        raise too_big
    cb = _Parser(Path(folder), max_files)
    names = ("on_part_begin", "on_part_data", "on_part_end", "on_header_field",
             "on_header_value", "on_header_end", "on_headers_finished")
    parser = MultipartParser(_boundary(request.headers.get("content-type")),
                             {n: getattr(cb, n) for n in names})
    seen = 0
    try:
        async for chunk in request.stream():
            seen += len(chunk)
            if seen > max_bytes:
                raise too_big
            parser.write(chunk)
        parser.finalize()
    except FormParserError:
        raise UploadError(400, "the form is not well-formed multipart data") from None
    finally:
        cb.close()
    return cb.form
