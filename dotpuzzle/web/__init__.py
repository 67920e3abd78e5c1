"""The web page for teachers: ``dotpuzzle serve`` (CONTRACT.md, the web page).

A Starlette app on uvicorn over a bounded pool of engine processes; its three small
dependencies are the package's own, so ``pip install dotpuzzle`` is all it needs. Everything
the page loads is served from this package (``static/``), so it works with no network at all.

>>> from dotpuzzle.web import create_app      # an ASGI app, for uvicorn or a test client
>>> from dotpuzzle.web import serve           # what ``dotpuzzle serve`` runs
"""
from __future__ import annotations

import importlib.util

#: The modules the web page needs (dependencies of the package: missing only from a broken
#: installation, or one made with ``--no-deps``).
NEEDS = ("starlette", "uvicorn", "python_multipart")
INSTALL_HINT = ("this installation lacks the web page's parts: install dotpuzzle again "
                "(pip install dotpuzzle, or pip install . in its folder)")


def missing() -> list[str]:
    """The modules of :data:`NEEDS` that are not installed."""
    return [m for m in NEEDS if importlib.util.find_spec(m) is None]


def create_app(*args, **kwargs):
    """See :func:`dotpuzzle.web.app.create_app`."""
    from .app import create_app as _create
    return _create(*args, **kwargs)


def serve(*args, **kwargs):
    """See :func:`dotpuzzle.web.server.serve`."""
    from .server import serve as _serve
    return _serve(*args, **kwargs)
