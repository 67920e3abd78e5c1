"""The documentation's example runs as written."""
import os
import re

from conftest import SAMPLES

DOCS = SAMPLES.parent / "docs"


def test_api_example_runs(tmp_path, monkeypatch, capsys):
    text = (DOCS / "api.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    os.symlink(SAMPLES, tmp_path / "samples")
    exec(compile(code, "docs/api.md", "exec"), {})
    for name in ("chelsea.pdf", "chelsea-sheet.svg", "chelsea.json", "chelsea-line.svg"):
        assert (tmp_path / name).stat().st_size > 0
    assert "dots" in capsys.readouterr().out
    assert (tmp_path / "chelsea-line.svg").read_text().count("<path") == 1


def test_readme_quick_start_is_what_ci_runs():
    # two commands, each making its own virtual environment; .ci/run runs the second as written
    text = (SAMPLES.parent / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```", 2)[1].strip().splitlines()
    assert len(block) == 2
    make, tests = block
    venv = "python3 -m venv .venv && . .venv/bin/activate && "
    assert make.startswith(venv + "pip install . && dotpuzzle make samples/")
    assert tests.startswith(venv + "pip install '.[test]'") and tests.endswith("pytest")
    ci = (SAMPLES.parent / ".ci" / "run").read_text().splitlines()
    assert ci[-1] == tests
    # the pictures beside it are the first command's own (docs/gallery.md regenerates them)
    gallery = (DOCS / "gallery.md").read_text()
    command = make.split(" && ", 3)[3]
    assert f"\n{command} && pdftoppm -r 70 -png motorcycle.pdf docs/gallery/quickstart-puzzle" \
        in gallery
    assert "(docs/gallery/quickstart-puzzle-1.png)" in text
