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
