"""Page templates: TOML files that set a puzzle page's elements, type and dots.

Built-in templates live in the project's ``templates/`` folder (installed as the package
``dotpuzzle.templates``); ``--template FILE`` takes any file of the same form. The format is
documented in docs/templates.md; a bad file is refused with the field that is wrong.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError, UsageError

PAGES_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
DIFFICULTY_DOTS = {"easy": (20, 40, 30), "medium": (50, 100, 75), "hard": (100, 200, 150),
                   "expert": (300, 1000, 450)}
MAX_DOTS = 2000
MIN_MARGIN_MM = 6.35        # 0.25 in, what print-on-demand needs outside
_COLOR = re.compile(r"^#[0-9a-fA-F]{6}$")


@dataclass(frozen=True)
class Template:
    """A page template; see docs/templates.md for each field."""

    name: str = "classroom"
    description: str = ""
    page: str = "a4"
    orientation: str = "auto"
    margin_mm: float = 12.0
    difficulty: str = "easy"
    level: int | None = None
    title_font_pt: float = 24.0
    title_band: bool = False
    instructions: str = "Join the dots in order, from the circled 1 to the boxed last number."
    text_font_pt: float = 11.0
    name_date: bool = False
    page_numbers: bool = False
    dot_radius_mm: float = 0.9
    label_font_pt: float = 12.0
    hundreds_colors: tuple = ("#000000",)
    given_details: int = 3

    @property
    def page_size_mm(self):
        """(width, height) of the portrait page."""
        return PAGES_MM[self.page]


# field in the file -> (attribute, type, check, message)
_FIELDS = {
    "name": ("name", str, lambda v: bool(v.strip()), "must be a non-empty string"),
    "description": ("description", str, lambda v: True, "must be a string"),
    "page": ("page", str, lambda v: v in PAGES_MM, "must be \"a4\" or \"letter\""),
    "orientation": ("orientation", str, lambda v: v in ("auto", "portrait", "landscape"),
                    "must be \"auto\", \"portrait\" or \"landscape\""),
    "margin_mm": ("margin_mm", float, lambda v: MIN_MARGIN_MM <= v <= 40,
                  f"must be a number of mm in [{MIN_MARGIN_MM}, 40] (0.25 in at least)"),
    "difficulty": ("difficulty", str, lambda v: v in DIFFICULTY_DOTS,
                   "must be one of easy, medium, hard, expert"),
    "level": ("level", int, lambda v: 1 <= v <= 8, "must be a whole number in 1..8"),
    "title.font_pt": ("title_font_pt", float, lambda v: 8 <= v <= 72, "must be a number in [8, 72]"),
    "title.band": ("title_band", bool, lambda v: True, "must be true or false"),
    "text.instructions": ("instructions", str, lambda v: len(v) <= 300,
                          "must be a string of at most 300 characters"),
    "text.font_pt": ("text_font_pt", float, lambda v: 6 <= v <= 24, "must be a number in [6, 24]"),
    "text.name_date": ("name_date", bool, lambda v: True, "must be true or false"),
    "text.page_numbers": ("page_numbers", bool, lambda v: True, "must be true or false"),
    "dots.radius_mm": ("dot_radius_mm", float, lambda v: 0.2 <= v <= 3,
                       "must be a number of mm in [0.2, 3]"),
    "dots.label_font_pt": ("label_font_pt", float, lambda v: 7 <= v <= 24,
                           "must be a number in [7, 24] (7 pt is the smallest that prints clearly)"),
    "dots.given_details": ("given_details", int, lambda v: 0 <= v <= 10,
                           "must be a whole number in 0..10"),
    "dots.hundreds_colors": ("hundreds_colors", list,
                             lambda v: len(v) >= 1 and all(isinstance(c, str) and _COLOR.match(c)
                                                           for c in v),
                             "must be a list of colours like \"#1f5fa8\""),
}


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_template(text: str, source: str = "<template>") -> Template:
    """A :class:`Template` from TOML text; raises InputError naming the bad field."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"template {source}: not valid TOML ({e})") from None
    values = {}
    for key, value in _flatten(data).items():
        if key not in _FIELDS:
            raise InputError(f"template {source}: unknown field '{key}' (see docs/templates.md)")
        attr, typ, check, msg = _FIELDS[key]
        if typ is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        ok = isinstance(value, typ) and not (typ in (int, float) and isinstance(value, bool))
        if not ok or not check(value):
            raise InputError(f"template {source}: field '{key}' {msg}")
        values[attr] = tuple(value) if typ is list else value
    if "name" not in values:
        raise InputError(f"template {source}: field 'name' is missing")
    return Template(**values)


def builtin_names():
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def _builtin_dir():
    try:
        return resources.files("dotpuzzle.templates")
    except ModuleNotFoundError:  # running from a source tree that is not installed
        return Path(__file__).resolve().parents[2] / "templates"


def load_template(name_or_file: str | None) -> Template:
    """A built-in template by name, or a TOML file by path (default: classroom)."""
    name = name_or_file or "classroom"
    p = Path(name)
    if p.suffix.lower() == ".toml" or p.exists():
        if not p.is_file():
            raise InputError(f"template {name}: no such file")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"template {name}: cannot read ({e})") from None
        return parse_template(text, name)
    f = _builtin_dir() / f"{name}.toml"
    if not f.is_file():
        raise UsageError(f"no such template (built in: {', '.join(builtin_names())}; "
                         f"or give a .toml file)", param="template", value=name)
    return parse_template(f.read_text(encoding="utf-8"), name)


def dot_count(difficulty=None, dots=None, template: Template | None = None) -> int:
    """K from ``dots``, else ``difficulty``, else the template's difficulty (here, not in
    layout.py, so that make checks its options before the puzzle stage's modules load)."""
    if dots is not None:
        if not 10 <= dots <= MAX_DOTS:
            raise UsageError(f"must lie in 10..{MAX_DOTS}", param="dots", value=dots)
        return int(dots)
    diff = difficulty or (template.difficulty if template else "medium")
    if diff not in DIFFICULTY_DOTS:
        raise UsageError("choose easy, medium, hard or expert", param="difficulty", value=diff)
    return DIFFICULTY_DOTS[diff][2]
