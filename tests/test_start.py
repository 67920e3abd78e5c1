"""A make's start (issue 24): the modules a make needs before its subject thread starts are
few and cheap, and the later stages' (scipy, skimage, rustworkx, reportlab) are imported on
the main thread once the subject's thread, and with it the model's first pass, has begun.
Each test runs a fresh interpreter, whose sys.modules is the fact tested."""
import json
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
