"""``dotpuzzle warmup``: the engine run once on a made-up photo; nothing is compiled at run time."""
import os
import subprocess
import sys

import numpy as np

from dotpuzzle import warmup
from dotpuzzle.cli.main import main


def test_the_made_up_photo_has_a_subject_to_find():
    rgb = warmup._photo()
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.float32
    assert 0 <= rgb.min() and rgb.max() <= 1
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 100  # a shaded ground, not flat


def test_warmup_makes_its_puzzles_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["warmup"]) == 0
    out = capsys.readouterr()
    line = out.out.strip()
    assert line.startswith("nothing to compile: ") and out.err == "", out
    made = int(line.split(" of ")[0].split()[-1])
    assert made >= 3 and f"{made} of {len(warmup.RUNS)} puzzles" in line   # expert may refuse
    assert list(tmp_path.iterdir()) == []


def test_a_first_run_compiles_nothing_and_says_nothing(tmp_path):
    # a fresh install: no kernel is compiled at run time, numba is never imported (it is no
    # dependency) and nothing but the puzzle is written
    code = ("import sys; from dotpuzzle.cli.main import main; "
            "code = main(['make', sys.argv[1], '-o', 'p.pdf', '--work-size', '320', '-q']); "
            "print(code, 'numba' in sys.modules)")
    photo = os.path.join(os.path.dirname(__file__), "..", "samples", "chelsea.jpg")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONSAFEPATH="1")
    r = subprocess.run([sys.executable, "-c", code, os.path.abspath(photo)], cwd=tmp_path,
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0 and r.stdout.split() == ["0", "False"], r
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.pdf"]
