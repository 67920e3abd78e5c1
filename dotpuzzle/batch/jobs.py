"""The puzzles of a batch: a :class:`Job` per photo, its outcomes, and where the photos are."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

IMAGE_EXTS = {".jpg", ".jpeg", ".png", ".webp", ".tif", ".tiff", ".bmp", ".gif"}
LEVEL_DIFFICULTY = {1: "easy", 2: "medium", 3: "hard"}


@dataclass(frozen=True)
class Job:
    """One photo to make puzzles of: its options, as :func:`dotpuzzle.api.make` takes them.

    Parameters
    ----------
    photo : str
        The photo's file.
    name : str
        The output name (``OUTDIR/<name>.pdf``); :func:`name_jobs` gives distinct ones.
    title, level, difficulty, dots, template, page, orientation, start, end, seed, work_size
        As :func:`dotpuzzle.api.make`.
    subject, jumps : str
        As :func:`dotpuzzle.api.make`: ``auto``, ``all``, ``X0,Y0,X1,Y1`` or a mask file (read
        by the caller and sent to the worker as bytes, as the photo); ``draw`` or ``lift``.
    subject_model : str or SubjectModel, optional
        As :func:`dotpuzzle.api.make`: a known model's name or an ONNX file (default: the
        shipped model); resolved, and downloaded if need be, once per batch by the caller.
    sets : tuple of str
        Parameter overrides, ``NAME=VALUE`` as ``--set`` (see :func:`dotpuzzle.api.params_from`).
    levels : int, optional
        The number of detail levels n.
    all_levels : bool
        A puzzle at every level 1..n, over one stretch of the walk, easy to hard.
    row : str
        Where the job came from (a manifest's row), for messages; not part of its key.
    """

    photo: str
    name: str = ""
    title: str | None = None
    level: int | None = None
    difficulty: str | None = None
    dots: int | None = None
    template: str | None = None
    page: str | None = None
    orientation: str | None = None
    start: tuple | None = None
    end: tuple | None = None
    seed: int = 0
    work_size: int = 1024
    sets: tuple = ()
    levels: int | None = None
    all_levels: bool = False
    subject: str = "auto"
    jumps: str = "draw"
    subject_model: str | None = None
    row: str = ""          # where it came from, for messages

    def outputs(self):
        """(name, level or None) of each puzzle this job makes."""
        if not self.all_levels:
            return [(self.name, self.level)]
        return [(f"{self.name}-level{lv}", lv) for lv in range(1, (self.levels or 3) + 1)]

    def key(self) -> str:
        """A fingerprint of everything that shapes the puzzle (for skipping on reruns)."""
        from .. import __version__
        from ..subject.zoo import model_identity
        d = asdict(self)
        d.pop("row")
        # the model by its name and sha256 (a file's own, read once); the shipped one, the
        # default, adds nothing, so that the fingerprints of earlier batches hold
        d.pop("subject_model")               # (asdict made a SubjectModel given a dict)
        model = model_identity(self.subject_model)
        if model is not None:
            d["subject_model"] = list(model)
        d["version"] = __version__
        if self.template and Path(self.template).is_file():
            d["template_text"] = Path(self.template).read_text(encoding="utf-8", errors="replace")
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def job_model(job: Job):
    """The :class:`~dotpuzzle.subject.zoo.SubjectModel` a job's subject is found with, or
    None for the shipped one (the default) and for subjects that need no model (``all``, a
    mask). Downloaded if need be, once a process."""
    from .. import api
    from ..subject.zoo import resolve_model
    if job.subject_model is None or api.subject_spec(job.subject)[0] not in ("auto", "rect"):
        return None
    return resolve_model(job.subject_model)


@dataclass
class Outcome:
    """What became of one puzzle: ``made``, ``skipped`` (made before) or ``failed`` (why)."""

    name: str
    photo: str
    status: str                 # made, skipped, failed
    reason: str = ""
    seconds: float = 0.0
    stats: dict = field(default_factory=dict)


def find_photos(inputs):
    """Photo files among ``inputs``: files as given, folders searched recursively, sorted."""
    out = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = [f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in IMAGE_EXTS]
            out += sorted(found, key=lambda f: str(f.relative_to(p)).lower())
        else:
            out.append(p)     # a missing or bad file fails as that puzzle, not the batch
    return [str(p) for p in out]


def name_jobs(jobs):
    """The jobs with stable, readable, distinct output names: the photo's stem, then -2, -3...
    on clashes."""
    seen, named = {}, []
    for job in jobs:
        stem = Path(job.photo).stem.strip().replace(" ", "-") or "puzzle"
        stem = "".join(c for c in stem if c.isalnum() or c in "-_.") or "puzzle"
        n = seen.get(stem.lower(), 0) + 1
        seen[stem.lower()] = n
        named.append(replace(job, name=stem if n == 1 else f"{stem}-{n}"))
    return named
