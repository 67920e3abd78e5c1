"""A make's start (issue 24): the modules a make needs before its subject thread starts are
few and cheap, and the later stages' (scipy, skimage, rustworkx, reportlab) are imported on
the main thread once the subject's thread, and with it the model's first pass, has begun.
Each test runs a fresh interpreter, whose sys.modules is the fact tested."""
import json
import os
import subprocess
import sys

import pytest

from conftest import SAMPLES

#: What a make needs only after its model has begun
LATER = ("scipy.ndimage", "scipy.sparse", "scipy.spatial", "skimage", "rustworkx", "reportlab",
         "dotpuzzle.image.edges", "dotpuzzle.walk.graph", "dotpuzzle.drawing.line",
         "dotpuzzle.puzzle.layout", "dotpuzzle.puzzle.compose", "dotpuzzle.subject.graphcut",
         "dotpuzzle.subject.saliency")
#: Never on a make with the shipped model: the zoo's downloads and its cache folder
NEVER = ("pooch", "requests", "platformdirs")
#: Imported by scipy 1.17's array-API layer (array_api_compat clones numpy's namespace, which
#: imports numpy.testing and numpy.f2py): on a make, but not before its model has begun
SCIPYS = ("importlib.metadata", "charset_normalizer", "numpy.f2py", "numpy.testing")


def _run(code):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loaded_by(module):
    return _run(f"import sys, json, {module}\n"
                f"print(json.dumps(sorted(m for m in sys.modules)))")


@pytest.mark.parametrize("module", ["dotpuzzle.api", "dotpuzzle.cli.main",
                                    "dotpuzzle.cli.commands", "dotpuzzle.options"])
def test_the_api_and_the_cli_import_no_later_stage(module):
    loaded = set(_loaded_by(module))
    assert not [m for m in LATER + NEVER + SCIPYS + ("scipy", "onnxruntime") if m in loaded]


def test_the_subject_stage_reaches_its_model_without_scipy():
    # what make's subject thread imports before its first model pass: find_subject, the
    # model's module and onnxruntime (imported by the session's thread), no scipy submodule
    loaded = set(_loaded_by("dotpuzzle.subject.find"))
    assert "dotpuzzle.subject.model" in loaded
    assert not [m for m in LATER + NEVER + SCIPYS + ("scipy", "onnxruntime") if m in loaded]


ORDER = f"""
import json, sys, threading
import dotpuzzle.api as api
import dotpuzzle.subject.model as stage

seen = {{}}
real_beside, real_saliency = api.beside, stage.model_saliency

def beside(fn, *a, **k):
    if fn.__name__ == "_found_subject":         # the subject's thread is about to start
        seen["at_start"] = [m for m in {LATER!r} if m in sys.modules]
    return real_beside(fn, *a, **k)

def saliency(*a, **k):
    seen.setdefault("model_thread", threading.current_thread().name)
    return real_saliency(*a, **k)

api.beside, stage.model_saliency = beside, saliency
drawing, puzzle = api.make({str(SAMPLES / "chelsea.jpg")!r}, work_size=160, dots=20)
seen["after"] = [m for m in {LATER!r} if m in sys.modules]
seen["never"] = [m for m in {NEVER!r} if m in sys.modules]
seen["method"] = drawing.subject.method
print(json.dumps(seen))
"""


def test_the_subject_thread_starts_before_the_later_stages_are_imported():
    seen = _run(ORDER)
    assert seen["method"].startswith("model:")       # the shipped model ran
    assert seen["model_thread"].startswith("dotpuzzle-found")
    assert seen["at_start"] == []                    # none of them yet ...
    assert set(seen["after"]) >= {"scipy.ndimage", "scipy.spatial", "dotpuzzle.image.edges",
                                  "dotpuzzle.puzzle.layout"}    # ... all of them by the end
    assert seen["never"] == []


def test_the_classical_stage_imports_after_the_later_stages():
    # without a model run the subject's thread imports scipy itself: the later stages are
    # imported first, so that the two threads never import the same modules at once
    code = ORDER.replace("dots=20)", "dots=20, params=api.Params(subject_method='saliency'))")
    seen = _run(code)
    assert seen["method"] == "saliency" or seen["method"] == "all"
    assert set(seen["at_start"]) >= {"scipy.ndimage", "dotpuzzle.image.edges",
                                     "dotpuzzle.puzzle.layout"}


IMPORTS = f"""
import json, sys, threading, time
import dotpuzzle.api as api

class Seen:
    # every module imported anew (not found in sys.modules), with its thread and time
    log = []
    @classmethod
    def find_spec(cls, name, path=None, target=None):
        cls.log.append((threading.current_thread().name, name, time.perf_counter()))
        return None

sys.meta_path.insert(0, Seen)
real_later = api.import_later_stages
done = {{}}
def later(puzzle=False):
    try:
        return real_later(puzzle)
    finally:
        done["at"] = time.perf_counter()
api.import_later_stages = later
real_found = api._found_subject
def found(*a, **k):
    try:
        return real_found(*a, **k)
    finally:
        done["found"] = time.perf_counter()
api._found_subject = found
drawing, puzzle = api.make({str(SAMPLES / "chelsea.jpg")!r}, work_size=160, dots=20)
mine = [(n, t) for th, n, t in Seen.log if th.startswith("dotpuzzle-found")]
print(json.dumps({{"method": drawing.subject.method, "names": [n for n, _ in mine],
                  "before": [n for n, t in mine if t < done["at"]],
                  "main_after": [n for th, n, t in Seen.log if th == "MainThread"
                                 and done["at"] < t < done["found"]]}}))
"""


def test_the_subject_thread_imports_nothing_beside_the_later_stages():
    # two threads importing the same modules at once can meet a half-made one: with the
    # model, the subject's thread finds every module it needs imported (onnxruntime's aside,
    # whose own modules nothing else imports)
    seen = _run(IMPORTS)
    assert seen["method"].startswith("model:")
    assert [n for n in seen["names"] if not n.startswith("onnxruntime")] == []


def test_a_broken_onnxruntime_waits_for_the_later_stages(tmp_path):
    # onnxruntime found but failing to import: the classical stage runs on the subject's
    # thread, its imports (scipy's, skimage's) only once the main thread's are done
    stub = tmp_path / "stub" / "onnxruntime"
    stub.mkdir(parents=True)
    (stub / "__init__.py").write_text('raise ImportError("libonnxruntime.so: cannot open")\n')
    out = subprocess.run([sys.executable, "-c", IMPORTS], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PYTHONPATH": str(tmp_path / "stub")})
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen["method"] in ("saliency", "all")
    assert "dotpuzzle.subject.graphcut" in seen["names"]    # imported on its thread ...
    assert [n for n in seen["before"] if not n.startswith("onnxruntime")] == []   # ... after
    assert seen["main_after"] == []         # and the main thread imports none beside them
