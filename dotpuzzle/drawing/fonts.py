"""The TrueType fonts of the pages: Bitstream Vera, which ships inside reportlab."""
from __future__ import annotations

import functools
import os

import reportlab
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont, TTFontFile

from ..errors import UsageError

REGULAR = "Vera"
BOLD = "VeraBd"
FONT_DIR = os.path.join(os.path.dirname(reportlab.__file__), "fonts")
FILES = {REGULAR: "Vera.ttf", BOLD: "VeraBd.ttf"}


def font_path(name: str) -> str:
    return os.path.join(FONT_DIR, FILES[name])


def register_fonts():
    """Register the fonts with reportlab once (they are embedded, subset, in every PDF)."""
    for name, file in FILES.items():
        if name not in pdfmetrics.getRegisteredFontNames():
            pdfmetrics.registerFont(TTFont(name, os.path.join(FONT_DIR, file)))


@functools.lru_cache(maxsize=None)
def _cmap(name: str) -> frozenset:
    """The characters the font ``name`` has a glyph for (its cmap)."""
    return frozenset(TTFontFile(font_path(name)).charToGlyph)


def unprintable(text: str) -> list[str]:
    """The characters of ``text`` that the pages' fonts cannot print, in order of first
    appearance: the PDF and the PNG would show an empty box for each (an emoji, a script
    Bitstream Vera does not cover, a control character)."""
    have = _cmap(REGULAR) & _cmap(BOLD)
    return list(dict.fromkeys(c for c in text if ord(c) not in have))


def check_printable(text: str | None, param: str = "title"):
    """Refuse a text with a character the pages' fonts cannot print.

    Raises
    ------
    UsageError
        Naming ``param`` and the characters, e.g. ``title Our cat 🐱: the page's font cannot
        print 🐱 (U+1F431); leave it out``.
    """
    bad = unprintable(text or "")
    if bad:
        chars = ", ".join(f"{c} (U+{ord(c):04X})" if c.isprintable() else f"U+{ord(c):04X}"
                          for c in bad[:5])
        raise UsageError(f"the page's font cannot print {chars}; leave "
                         f"{'it' if len(bad) == 1 else 'them'} out", param=param, value=text)
