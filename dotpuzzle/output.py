"""Atomic file output: a temporary file beside the target, then a rename.

A failed or interrupted run therefore never leaves a partial file at the output path, and an
existing file is only ever replaced by a complete new one.
"""
from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from pathlib import Path


def _is_stream(path) -> bool:
    """A character device, pipe or socket (``/dev/stdout``, a FIFO): written to directly."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path in ``path``'s folder; on success rename it over ``path``.

    A symbolic link is followed, so the file it points to is replaced, not the link; a
    stream (``/dev/stdout``, a pipe) cannot be renamed over and is written to directly, and
    ``-`` means standard output.
    """
    if str(path) == "-" or _is_stream(path):
        tmp_dir = tempfile.mkdtemp(prefix="dotpuzzle-")
        tmp = Path(tmp_dir) / "stream"
        try:
            yield tmp
            data = Path(tmp).read_bytes()
            if str(path) == "-":                       # "-" is standard output, as usual
                sys.stdout.flush()
                sys.stdout.buffer.write(data)
                sys.stdout.buffer.flush()
            else:
                with open(path, "wb") as dst:
                    dst.write(data)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            with contextlib.suppress(OSError):
                os.rmdir(tmp_dir)
        return
    path = Path(os.path.realpath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes(path, data: bytes):
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


def write_text(path, text: str):
    write_bytes(path, text.encode("utf-8"))
