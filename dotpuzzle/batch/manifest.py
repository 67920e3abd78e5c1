"""CSV manifests: one row per puzzle, the photo (relative to the manifest) and make's options.

Every cell is checked, and every problem reported with its row, before any work starts.
"""
from __future__ import annotations

import csv
import os
from dataclasses import replace
from pathlib import Path

from ..errors import DotpuzzleError, UsageError
from .jobs import Job

#: Problems a refused manifest names (its first ones); the rest are counted.
MAX_SAID = 5
#: Characters of a bad cell shown in its problem.
MAX_CELL_SAID = 40

MANIFEST_COLUMNS = {"photo", "title", "level", "difficulty", "dots", "template", "page",
                    "orientation", "start", "end", "seed", "subject", "jumps",
                    "subject_model"}


def _point(text):
    x, y = (float(v) for v in str(text).split(","))
    return x, y


def _cells(levels):
    """(column, parse, check, what a bad cell must be) for every option column, in order."""
    from ..puzzle.template import DIFFICULTY_DOTS, MAX_DOTS
    return (("level", int, lambda v: 1 <= v <= levels, f"must be a whole number in 1..{levels}"),
            ("dots", int, lambda v: 10 <= v <= MAX_DOTS,
             f"must be a whole number in 10..{MAX_DOTS}"),
            ("seed", int, lambda v: True, "must be a whole number"),
            ("difficulty", str, lambda v: v in DIFFICULTY_DOTS,
             "must be easy, medium, hard or expert"),
            ("page", str, lambda v: v in ("a4", "letter"), "must be a4 or letter"),
            ("orientation", str, lambda v: v in ("auto", "portrait", "landscape"),
             "must be auto, portrait or landscape"),
            ("start", _point, lambda v: True, "must be X,Y"),
            ("end", _point, lambda v: True, "must be X,Y"),
            ("title", str, lambda v: True, ""),
            ("template", str, lambda v: True, ""),
            ("jumps", str, lambda v: v in ("draw", "lift"), "must be draw or lift"),
            ("subject", str, lambda v: True, ""),
            ("subject_model", str, lambda v: True, ""))


def _read_rows(path):
    """The rows (dicts by column) and the header of a CSV file."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.DictReader(f))
            columns = rows[0].keys() if rows else []
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise UsageError(f"cannot read ({e})", param="manifest", value=path) from None
    if not rows:
        raise UsageError("no rows", param="manifest", value=path)
    return rows, columns


def _header_problems(columns):
    problems = []
    unknown = [c for c in columns if (c or "").strip().lower() not in MANIFEST_COLUMNS]
    if unknown:
        names = ", ".join(repr(_short(c or "")) for c in unknown[:MAX_SAID])
        names += f" and {len(unknown) - MAX_SAID} more" if len(unknown) > MAX_SAID else ""
        problems.append(f"unknown column(s) {names} "
                        f"(known: {', '.join(sorted(MANIFEST_COLUMNS))})")
    if "photo" not in {(c or "").strip().lower() for c in columns}:
        problems.append("no 'photo' column")
    return problems


def _short(text):
    """A cell as a problem shows it: at most :data:`MAX_CELL_SAID` characters."""
    return text if len(text) <= MAX_CELL_SAID else text[:MAX_CELL_SAID - 3] + "..."


def _said(problems):
    """The first :data:`MAX_SAID` problems, and how many more: one line of bounded length."""
    more = len(problems) - MAX_SAID
    return "; ".join(problems[:MAX_SAID]) + (f"; and {more} more" if more > 0 else "")


def _cell(col, text, parse, check, must, base):
    """A cell's value, or raise ValueError with what is wrong with it."""
    from ..puzzle.template import load_template
    try:
        value = parse(text)
    except ValueError:
        raise ValueError(f"'{_short(text)}' {must}") from None
    if not check(value):
        raise ValueError(f"'{_short(text)}' {must}")
    if col == "subject":
        from ..api import subject_spec
        if (base / value).is_file():            # a mask beside the manifest
            value = str(base / value)
        try:
            subject_spec(value)
        except DotpuzzleError as e:
            raise ValueError(f"'{_short(text)}': {e.message}") from None
    if col == "subject_model":
        value = _model_cell(value, base)
    if col == "template":
        tpath = base / value
        value = str(tpath) if tpath.suffix.lower() == ".toml" else value
        try:
            load_template(value)
        except DotpuzzleError as e:
            raise ValueError(f"'{_short(value)}': {e.message}" if e.param else str(e)) from None
    return value


def _model_cell(value, base):
    """A ``subject_model`` cell: a known name, or an ONNX file (relative to the manifest)."""
    from ..subject.zoo import check_model
    if (base / value).is_file():
        value = str(base / value)
    try:
        check_model(value)
    except DotpuzzleError as e:
        raise ValueError(f"'{_short(value)}': {e.message}") from None
    return value


def _row_job(raw, n, path, defaults: Job, cells, problems):
    """The job of row ``n``; its problems are appended to ``problems``."""
    row = {(k or "").strip().lower(): (v or "").strip() for k, v in raw.items() if k is not None}
    where = f"row {n}"
    values = {"row": f"{path}:{n}"}
    photo = row.get("photo", "")
    if not photo:
        problems.append(f"{where}, photo: empty")
    else:
        base = Path(path).parent
        values["photo"] = str((base / photo) if not os.path.isabs(photo) else Path(photo))
    for col, parse, check, must in cells:
        text = row.get(col, "")
        if text == "":
            continue
        try:
            values[col] = _cell(col, text, parse, check, must, Path(path).parent)
        except ValueError as e:
            problems.append(f"{where}, {col}: {e}")
    job = replace(defaults, **values)
    if row.get("dots") and row.get("difficulty"):
        problems.append(f"{where}, dots: give dots or difficulty, not both")
    if bool(job.start) != bool(job.end):
        problems.append(f"{where}, start/end: give both or neither")
    return job


def read_manifest(path, defaults: Job):
    """Jobs from a CSV manifest; every bad cell is reported with its row, before any work.

    Parameters
    ----------
    path : str or Path
        The CSV: a header row with ``photo`` and any of :data:`MANIFEST_COLUMNS`.
    defaults : Job
        The options of a row's job that the row does not set.

    Returns
    -------
    list of Job
        Unnamed (see :func:`~dotpuzzle.batch.jobs.name_jobs`).

    Raises
    ------
    UsageError
        ``param="manifest"``: the first problems found (:data:`MAX_SAID`), each with its row
        and column, and the count of the rest.
    """
    rows, columns = _read_rows(path)
    problems = _header_problems(columns)
    cells = _cells(defaults.levels or 3)
    jobs = [_row_job(raw, n, path, defaults, cells, problems)
            for n, raw in enumerate(rows, start=2)]          # row 1 is the header
    if problems:
        raise UsageError(_said(problems), param="manifest", value=path)
    return jobs
