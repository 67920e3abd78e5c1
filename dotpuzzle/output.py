"""Atomic file output: a temporary file beside the target, then a rename.

A failed or interrupted run therefore never leaves a partial file at the output path, and an
existing file is only ever replaced by a complete new one. A command's several outputs
(:func:`together`) each get their temporary before any work, and are renamed into place
together once all are written: all of them land, or none.
"""
from __future__ import annotations

import contextlib
import contextvars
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


#: The outputs of the :func:`together` block being run: target -> [temporary, written].
_TOGETHER = contextvars.ContextVar("together", default=None)


def _target(path) -> str:
    return "-" if str(path) == "-" else os.path.realpath(path)


def _reserve(param, path):
    """The temporary an output is written to: beside it, or (a stream) in a folder of its own.

    Raises
    ------
    UsageError
        It cannot be made (a read-only folder, /proc, /sys): ``param`` and ``value`` name it.
    """
    from .errors import UsageError
    stream = str(path) == "-" or _is_stream(path)
    folder = Path(os.path.realpath(path)).parent
    try:
        if stream:
            return Path(tempfile.mkdtemp(prefix="dotpuzzle-")) / "stream"
        fd, tmp = tempfile.mkstemp(prefix=f".{Path(path).name}.", suffix=".part", dir=folder)
    except OSError as e:
        raise UsageError(f"cannot write a file in {folder} ({e.strerror or e})", param=param,
                         value=str(path)) from None
    os.close(fd)
    return Path(tmp)


def _pour(data: bytes, target):
    """Write ``data`` into a stream: ``-`` is standard output, as usual, else the stream's path."""
    if str(target) == "-":
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        with open(target, "wb") as dst:
            dst.write(data)


def _land(target, tmp):
    """Rename a written temporary into place, or pour it into its stream."""
    if target == "-" or _is_stream(target):
        _pour(tmp.read_bytes(), target)
        return
    os.chmod(tmp, 0o644)
    os.replace(tmp, target)


def _drop(tmp):
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    if tmp.name == "stream":
        with contextlib.suppress(OSError):
            os.rmdir(tmp.parent)


@contextlib.contextmanager
def together(outputs):
    """Write a command's outputs together: every one of them lands, or none does.

    Every output's temporary is made now, before any work, so an output that cannot be
    written is refused at once; inside the block, :func:`atomic_path` (every writer here)
    writes each into its temporary; when the block ends without an error they are renamed
    into place one after another (streams last), else every temporary is removed.

    Parameters
    ----------
    outputs : iterable of (param, path)
        The files (or ``-``, a stream) and the argument that gave each; None paths skipped.

    Raises
    ------
    UsageError
        An output whose temporary cannot be made, or one path given twice (``param`` and
        ``value`` name it).
    """
    from .errors import UsageError
    pending, names = {}, {}
    token = _TOGETHER.set(pending)
    try:
        for param, path in outputs:
            if path is None:
                continue
            target = _target(path)
            if target in pending:
                raise UsageError(f"is the same file as {names[target]}", param=param,
                                 value=str(path))
            pending[target], names[target] = [_reserve(param, path), False], param
        yield
        written = [(t, tmp) for t, (tmp, done) in pending.items() if done]
        for target, tmp in sorted(written, key=lambda w: w[0] == "-" or _is_stream(w[0])):
            _land(target, tmp)
    finally:
        _TOGETHER.reset(token)
        for tmp, _ in pending.values():
            _drop(tmp)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path in ``path``'s folder; on success rename it over ``path``.

    A symbolic link is followed, so the file it points to is replaced, not the link; a
    stream (``/dev/stdout``, a pipe) cannot be renamed over and is written to directly, and
    ``-`` means standard output. An output of the :func:`together` block being run is
    written to its temporary, and lands with the others when the block ends.
    """
    held = (_TOGETHER.get() or {}).get(_target(path))
    if held is not None:
        yield held[0]
        held[1] = True
        return
    if str(path) == "-" or _is_stream(path):
        tmp_dir = tempfile.mkdtemp(prefix="dotpuzzle-")
        tmp = Path(tmp_dir) / "stream"
        try:
            yield tmp
            _pour(Path(tmp).read_bytes(), path)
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


def check_output_path(path, param: str = "output", inputs=(), exts=None, made_folder=None):
    """Refuse an output path that cannot be written or would replace an input, before any work.

    Parameters
    ----------
    path : str or Path
        Where a file will be written; a stream (``/dev/stdout``, a pipe) is accepted.
    param : str
        The argument that gave it, for the error (``output``, ``json``, ``book``).
    inputs : paths
        Files it must not overwrite.
    exts : tuple of str, optional
        The suffixes allowed (``(".pdf",)``).
    made_folder : str or Path, optional
        A folder the caller creates before writing (a batch's outdir): the file may go into it
        although it does not exist yet.

    Raises
    ------
    UsageError
        ``param`` and ``value=path`` name the argument; the message says what is wrong.
    """
    from .errors import UsageError
    if _is_stream(path):
        return                      # /dev/stdout, a pipe: written to as a stream
    p = Path(path)
    if exts and p.suffix.lower() not in exts:
        raise UsageError(f"the file must end in {' or '.join(exts)}", param=param, value=path)
    folder = p.parent if str(p.parent) else Path(".")
    if made_folder is not None and not folder.exists() \
            and folder.resolve() == Path(made_folder).resolve():
        folder = folder.resolve().parent      # made before the file is written
    if not folder.is_dir():
        raise UsageError(f"folder {folder} does not exist", param=param, value=path)
    if not os.access(folder, os.W_OK):
        raise UsageError(f"folder {folder} is not writable", param=param, value=path)
    if p.is_dir():
        raise UsageError("is a folder", param=param, value=path)
    for src in inputs:
        try:
            same = p.exists() and os.path.samefile(p, src)
        except OSError:
            same = False
        if same or p.resolve() == Path(src).resolve():
            raise UsageError(f"would overwrite the input {src}", param=param, value=path)


def check_folder_path(path, param: str):
    """Refuse a folder to write into that is a file, whose parent does not exist, or where no
    file can be made.

    Raises
    ------
    UsageError
        ``param`` and ``value=path`` name the argument (``debug_dir``, ``outdir``).
    """
    from .errors import UsageError
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError("exists and is not a folder", param=param, value=str(path))
    if not p.exists() and not p.resolve().parent.is_dir():
        raise UsageError("its parent folder does not exist", param=param, value=str(path))
    where = p if p.exists() else p.resolve().parent
    try:                        # the folder a file (or the folder) will be made in, tried
        tempfile.TemporaryFile(dir=where).close()
    except OSError as e:
        raise UsageError(f"cannot write in {where} ({e.strerror or e})", param=param,
                         value=str(path)) from None
