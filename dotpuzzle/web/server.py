"""``dotpuzzle serve``: the page on http://HOST:PORT/ with uvicorn.

Binds 127.0.0.1 by default, and then answers only requests that name this machine (a guard
against DNS rebinding); another host only when asked, with a warning that the page has no
login. Each request is logged as one JSON line on standard error.
"""
from __future__ import annotations

import ipaddress
import logging
import socket
import sys

from ..errors import UsageError
from .pool import MAX_WORKERS, default_workers

LOOPBACK_NAMES = ["127.0.0.1", "localhost", "::1", "[::1]"]


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _check_port(host, port):
    """Refuse a port that cannot be bound, as one line (before the workers start)."""
    if not 0 < port < 65536:
        raise UsageError("must lie in 1..65535", param="port", value=port)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host.strip("[]"), port))
        except OSError as e:
            raise UsageError(f"cannot listen on {host}:{port} ({e.strerror or e})",
                             param="port", value=port) from None


def _logging():
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log = logging.getLogger("dotpuzzle.web")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False


def serve(host: str = "127.0.0.1", port: int = 8000, workers: int | None = None,
          work_size: int = 1024, timeout: float = 60.0, sets=(), paper: bool = False,
          subject_model=None) -> int:
    """Serve the page until interrupted; returns the exit status (0).

    ``paper``: every puzzle with the paper's parameters and algorithms (``--paper``,
    docs/paper.md), ``sets`` still winning. ``subject_model``: the model every puzzle finds
    its subject with (``--subject-model``; a known one is downloaded now, before the port is
    taken).

    Raises
    ------
    UsageError
        A bad number of workers, a port that cannot be bound, or a model that cannot be had.
    """
    import uvicorn

    from .app import create_app
    from .. import api
    from ..subject.zoo import resolve_model
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise UsageError(f"must lie in 1..{MAX_WORKERS}", param="workers", value=workers)
    api.params_from(sets, paper=paper)       # a bad --set: one line, before the port is taken
    if subject_model is not None:
        subject_model = resolve_model(subject_model)     # downloaded now, never by a request
    _check_port(host, port)
    _logging()
    loopback = is_loopback(host)
    if not loopback:
        print(f"dotpuzzle: warning: serving on {host}:{port} to the network; the page has no "
              f"login, so anyone who can reach it can use it", file=sys.stderr)
    app = create_app(workers=workers or default_workers(), work_size=work_size, timeout=timeout,
                     allowed_hosts=LOOPBACK_NAMES if loopback else None, sets=sets,
                     paper=paper, subject_model=subject_model)
    shown = f"[{host}]" if ":" in host else host
    print(f"dotpuzzle: the page is on http://{shown}:{port}/ (Ctrl+C stops it)", file=sys.stderr,
          flush=True)
    uvicorn.run(app, host=host.strip("[]"), port=port, access_log=False, log_level="warning",
                timeout_graceful_shutdown=5)
    return 0
