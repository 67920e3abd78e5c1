"""The engine's kernels compiled ahead (dotpuzzle warmup) and the first run's notice."""
import io

import numpy as np
from numba import njit

from dotpuzzle import warmup
from dotpuzzle.cli.main import main


def _kernel(module):
    def twice(x):
        return 2 * x
    twice.__module__ = module
    return njit(twice)          # no cache: it compiles anew in every test process


def test_the_notice_is_said_once_when_one_of_our_kernels_compiles():
    out = io.StringIO()
    warmup.announce_compiles(out)
    other = _kernel("elsewhere")
    assert other(1) == 2 and out.getvalue() == ""             # not one of ours: nothing
    ours = _kernel("dotpuzzle.fake")
    assert ours(3) == 6 and ours(1.5) == 3.0                  # two compiles, one notice
    assert out.getvalue() == warmup.NOTICE + "\n"


def test_the_made_up_photo_has_a_subject_to_find():
    rgb = warmup._photo()
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.float32
    assert 0 <= rgb.min() and rgb.max() <= 1
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 100  # a shaded ground, not flat


def test_warmup_command_compiles_nothing_twice_and_writes_nothing(tmp_path, monkeypatch,
                                                                  capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["warmup"]) == 0
    assert main(["warmup"]) == 0
    second = capsys.readouterr().out.strip().splitlines()[-1]
    assert second.startswith("the kernels were compiled already"), second
    assert list(tmp_path.iterdir()) == []
