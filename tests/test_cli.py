"""The command line: outputs per the contract, clean refusals (exit 2, one line, no file)."""
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from dotpuzzle.cli.main import main

from conftest import SAMPLES


def run(argv, capsys):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return rc, err


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("photos")
    p = d / "cat photo.JPG"
    shutil.copy(SAMPLES / "chelsea.jpg", p)
    return p


def test_draw_json_svg_and_determinism(small, tmp_path, capsys):
    out = tmp_path / "line.svg"
    js = tmp_path / "line.json"
    rc, err = run(["draw", small, "-o", out, "--json", js, "--work-size", 512, "--seed", 4], capsys)
    assert rc == 0, err
    j = json.loads(js.read_text())
    assert j["version"] == 1 and j["source"]["width"] == 451 and j["level"] == 2
    assert "total" in j["timings"] and j["stats"]["graph_edges"] > 0
    p = np.array(j["path"])
    assert np.hypot(*np.diff(p, axis=0).T).max() <= 2.0
    assert out.read_text().count("<path") == 1
    first = out.read_bytes()
    rc, _ = run(["draw", small, "-o", out, "--work-size", 512, "--seed", 4], capsys)
    assert rc == 0 and out.read_bytes() == first


def test_draw_paper_is_deterministic_and_differs(small, tmp_path, capsys):
    out = tmp_path / "paper.svg"
    argv = ["draw", small, "-o", out, "--work-size", 512, "--seed", 4]
    rc, err = run(argv + ["--paper"], capsys)
    assert rc == 0, err
    first = out.read_bytes()
    assert first.count(b"<path") == 1
    rc, err = run(argv + ["--paper"], capsys)
    assert rc == 0 and out.read_bytes() == first
    rc, err = run(argv, capsys)
    assert rc == 0 and out.read_bytes() != first
    # --set wins over --paper: the paper with the default FDoG scales is another drawing
    rc, err = run(argv + ["--paper", "--set", "sigma_c=2", "--set", "sigma_m=2"], capsys)
    assert rc == 0 and out.read_bytes() != first


def test_draw_debug_pictures(small, tmp_path, capsys):
    rc, err = run(["draw", small, "-o", tmp_path / "l.svg", "--work-size", 400,
                   "--debug-dir", tmp_path / "dbg", "--start", "10,10", "--end", "400,250"], capsys)
    assert rc == 0, err
    names = set(os.listdir(tmp_path / "dbg"))
    assert {"graph_a_vertices.png", "graph_c_T_V.png", "graph_d_T_Vp.png",
            "graph_e_auxiliary.png", "graph_5a_odd_vertices.png", "graph_f_semi_eulerized.png",
            "line_level2.png", "timings.json"} <= names
    for n in names:
        if n.endswith(".png"):
            assert Image.open(tmp_path / "dbg" / n).size[0] > 0


def test_draw_png_pdf_and_all_levels(small, tmp_path, capsys):
    for name in ("l.png", "l.pdf"):
        rc, err = run(["draw", small, "-o", tmp_path / name, "--work-size", 400,
                       "--level", "all"], capsys)
        assert rc == 0, err
    img = Image.open(tmp_path / "l.png")
    assert img.width > 2.9 * 451 and img.height == 300
    assert (tmp_path / "l.pdf").read_bytes().startswith(b"%PDF")


def test_edges_picture_and_debug(small, tmp_path, capsys):
    rc, err = run(["edges", small, "-o", tmp_path / "e.png", "--work-size", 400,
                   "--debug-dir", tmp_path / "dbg", "--json", tmp_path / "e.json"], capsys)
    assert rc == 0, err
    assert Image.open(tmp_path / "e.png").size == (451, 300)
    names = set(os.listdir(tmp_path / "dbg"))
    assert {"F1.png", "M1.png", "M3.png", "S.png", "timings.json"} <= names
    segs = json.loads((tmp_path / "e.json").read_text())["segments"]
    assert {s["level"] for s in segs} <= {1, 2, 3}


def test_make_default_output_name(small, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, err = run(["make", small, "--work-size", 512, "--png", "p.png", "--svg", "p.svg"], capsys)
    assert rc == 0, err
    assert (tmp_path / "cat photo.pdf").exists()
    assert "<circle" in (tmp_path / "p.svg").read_text()
    # a second run may replace its own file, never somebody else's
    assert run(["make", small, "--work-size", 512], capsys)[0] == 0
    (tmp_path / "cat photo.pdf").write_bytes(b"my thesis")
    rc, err = run(["make", small, "--work-size", 512], capsys)
    assert rc == 2 and (tmp_path / "cat photo.pdf").read_bytes() == b"my thesis"


BAD_USAGE = [
    ["make", "{photo}", "--dots", "0"],
    ["make", "{photo}", "--dots", "100000"],
    ["make", "{photo}", "--level", "9"],
    ["make", "{photo}", "--level", "0"],
    ["make", "{photo}", "--start", "-5,10", "--end", "10,10"],
    ["make", "{photo}", "--start", "10,10"],
    ["make", "{photo}", "-o", "{tmp}/no/such/folder/p.pdf"],
    ["make", "{photo}", "-o", "{photo}"],
    ["make", "{photo}", "-o", "{tmp}/p.txt"],
    ["make", "{photo}", "--template", "nonesuch"],
    ["draw", "{photo}", "-o", "{tmp}/x.svg", "--set", "alpha=oops"],
    ["draw", "{photo}", "-o", "{tmp}/x.svg", "--set", "nonesuch=1"],
    ["draw", "{photo}", "-o", "{tmp}/x.gif"],
    ["draw", "{photo}", "-o", "{tmp}/x.svg", "--level", "many"],
    ["edges", "{photo}"],
    ["frobnicate"],
]


@pytest.mark.parametrize("argv", BAD_USAGE, ids=lambda a: " ".join(a[2:]) or a[0])
def test_bad_usage_is_exit_2_one_line_no_output(argv, small, tmp_path, capsys):
    args = [a.format(photo=small, tmp=tmp_path) for a in argv]
    before = set(os.listdir(tmp_path))
    rc, err = run(args, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert set(os.listdir(tmp_path)) == before


# What a user reads: the library's error in the command line's flags.
MESSAGES = [
    (["make", "{photo}", "--dots", "5"], "--dots 5: must lie in 10..2000"),
    (["make", "{photo}", "--level", "4"], "--level 4: must lie in 1..3"),
    (["make", "{photo}", "--levels", "2", "--level", "3"], "--level 3: must lie in 1..2"),
    (["make", "{photo}", "--start", "10,10"], "--start 10,10: needs an end too"),
    (["make", "{photo}", "--start", "1e4,10", "--end", "10,10"],
     "--start 10000,10: outside the photo (451x300 pixels)"),
    (["make", "{photo}", "--template", "nonesuch"], "--template nonesuch: no such template"),
    (["make", "{photo}", "-o", "{tmp}/p.txt"], "-o {tmp}/p.txt: the file must end in .pdf"),
    (["make", "{photo}", "-o", "{tmp}/p.pdf", "--svg", "{tmp}/x/p.svg"],
     "--svg {tmp}/x/p.svg: folder {tmp}/x does not exist"),
    (["make", "{photo}", "-o", "{tmp}/p.pdf", "--debug-dir", "{photo}"],
     "--debug-dir {photo}: exists and is not a folder"),
    (["make", "{photo}", "--set", "alpha=x"], "--set alpha=x: expected a number"),
    (["make", "{photo}", "--set", "levels=2.5"], "--set levels=2.5: expected a whole number"),
    (["make", "{photo}", "--set", "alpha=1000"], "--set alpha=1000.0: must lie in [1, 100]"),
    (["make", "{photo}", "--set", "alpha"], "--set alpha: expected NAME=VALUE"),
    (["make", "{photo}", "--set", "nonesuch=1"], "--set: unknown parameter 'nonesuch'"),
    (["draw", "{photo}", "-o", "{tmp}/x.svg", "--level", "many"],
     "--level many: expected a number 1..3 or all"),
    (["batch", "{photo}", "-o", "{photo}"], "-o {photo}: exists and is not a folder"),
    (["batch", "{photo}", "-o", "{tmp}/out", "--book", "{tmp}/b.txt"],
     "--book {tmp}/b.txt: the file must end in .pdf"),
    (["batch", "{photo}", "-o", "{tmp}/out", "--dots", "3"], "--dots 3: must lie in 10..2000"),
    (["make", "{photo}", "-o", "{tmp}/p.pdf", "--seed", "-5"],
     "make: argument --seed: -5 is below 0"),
    (["make", "{photo}", "--bogus"], "unrecognized arguments: --bogus"),
]


@pytest.mark.parametrize("argv,said", MESSAGES, ids=lambda a: " ".join(a[2:]) if isinstance(a, list) else "")
def test_errors_are_said_in_flags(argv, said, small, tmp_path, capsys):
    rc, err = run([a.format(photo=small, tmp=tmp_path) for a in argv], capsys)
    assert rc == 2 and err.startswith("dotpuzzle: " + said.format(photo=small, tmp=tmp_path)), err


def test_library_errors_name_the_argument():
    import dotpuzzle as dp
    cases = [(dict(dots=5), "dots", 5, "dots=5: must lie in 10..2000"),
             (dict(dots=20, difficulty="easy"), "dots", 20, "dots=20: give dots or difficulty"),
             (dict(difficulty="silly"), "difficulty", "silly", "difficulty=silly: choose"),
             (dict(level=4), "level", 4, "level=4: must lie in 1..3"),
             (dict(level=2.5), "level", 2.5, "level=2.5: must be a whole number"),
             (dict(page="a5"), "page", "a5", "page=a5: choose a4 or letter"),
             (dict(orientation="up"), "orientation", "up", "orientation=up: choose auto"),
             (dict(template="nonesuch"), "template", "nonesuch", "template=nonesuch: no such"),
             (dict(start=(1, 2)), "start", (1, 2), "start=1,2: needs an end too"),
             (dict(end=(1, 2)), "end", (1, 2), "end=1,2: needs a start too"),
             (dict(start="here", end=(1, 2)), "start", "here", "start=here: expected a point"),
             (dict(seed=1.5), "seed", 1.5, "seed=1.5: must be a whole number"),
             (dict(work_size=-1), "work_size", -1, "work_size=-1: must be 0 or more")]
    for kw, param, value, text in cases:
        with pytest.raises(dp.UsageError) as e:
            dp.check_make_options(**kw)
        assert (e.value.param, e.value.value) == (param, value) and str(e.value).startswith(text)
    assert dp.check_make_options(dots=20, start=(1, 2), end=(3, 4)).name == "classroom"
    for sets, param, text in ((["alpha=x"], "alpha", "alpha=x: expected a number"),
                              ({"alpha": 1000}, "alpha", "alpha=1000.0: must lie in [1, 100]"),
                              (["alpha"], "set", "set=alpha: expected NAME=VALUE"),
                              ({"nope": 1}, "set", "set: unknown parameter 'nope'")):
        with pytest.raises(dp.UsageError) as e:
            dp.params_from(sets)
        assert e.value.param == param and str(e.value).startswith(text)
    p = dp.params_from({"alpha": 5, "lambda": "30"}, levels=4)
    assert (p.alpha, p.lam, p.levels) == (5.0, 30.0, 4)
    assert dp.params_from(["levels=2"], levels=4).levels == 2      # --set wins over --levels
    with pytest.raises(dp.UsageError) as e:
        dp.load_photo(SAMPLES / "chelsea.jpg", work_size=-2)
    assert str(e.value) == "work_size=-2: must be 0 or a positive number of pixels"


def test_make_is_the_command(small, tmp_path, capsys):
    import dotpuzzle as dp
    out = tmp_path / "cli.pdf"
    assert run(["make", small, "-o", out, "--work-size", 300, "--dots", 40, "--seed", 2,
                "--title", "T", "--page", "letter"], capsys)[0] == 0
    _, puzzle = dp.make(small, work_size=300, dots=40, seed=2, title="T", page="letter")
    dp.save_pdf(puzzle, tmp_path / "api.pdf")
    assert (tmp_path / "api.pdf").read_bytes() == out.read_bytes()


def test_console_script_refuses_a_non_image(tmp_path):
    bad = tmp_path / "notes.jpg"
    bad.write_text("just text")
    r = subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "make", str(bad), "-o",
                        str(tmp_path / "p.pdf")], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and str(bad) in r.stderr
    assert not (tmp_path / "p.pdf").exists()
    r = subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "--version"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and r.stdout.startswith("dotpuzzle ")


def test_custom_endpoints_are_honoured(small, tmp_path, capsys):
    js = tmp_path / "a.json"
    assert run(["draw", small, "-o", tmp_path / "a.svg", "--work-size", 400, "--json", js],
               capsys)[0] == 0
    segs = json.loads(js.read_text())["segments"]
    longest = max(segs, key=lambda s: len(s["points"]))["points"]
    p, q = longest[len(longest) // 3], longest[2 * len(longest) // 3]
    assert run(["draw", small, "-o", tmp_path / "b.svg", "--work-size", 400, "--json", js,
                "--start", f"{p[0]},{p[1]}", "--end", f"{q[0]},{q[1]}"], capsys)[0] == 0
    j = json.loads(js.read_text())
    # the line begins and ends on the graph points nearest the asked ones (within a pixel
    # or two at this working size, where one working pixel is 1.1 photo pixels)
    assert np.hypot(*(np.array(j["start"]) - p)) < 4
    assert np.hypot(*(np.array(j["end"]) - q)) < 4


def test_outputs_through_links_and_streams(small, tmp_path, capsys):
    real = tmp_path / "real.svg"
    real.write_text("old")
    link = tmp_path / "link.svg"
    link.symlink_to(real)
    rc, err = run(["draw", small, "-o", link, "--work-size", 400], capsys)
    assert rc == 0, err
    assert link.is_symlink() and "<path" in real.read_text()     # the link kept, its file new
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    import threading
    got = {}
    reader = threading.Thread(target=lambda: got.setdefault("text", open(fifo).read()))
    reader.start()
    rc, err = run(["draw", small, "-o", tmp_path / "x.svg", "--work-size", 400, "--json", fifo],
                  capsys)
    reader.join(timeout=60)
    assert rc == 0, err
    assert json.loads(got["text"])["version"] == 1 and fifo.exists()
    assert not any(f.name.endswith(".part") for f in tmp_path.iterdir())


def test_json_to_standard_output(small, tmp_path):
    r = subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "edges", str(small), "-o",
                        str(tmp_path / "e.png"), "--work-size", "300", "--json", "-"],
                       capture_output=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["version"] == 1
    assert sorted(f.name for f in tmp_path.iterdir()) == ["e.png"]      # no file named "-"


def test_import_is_light_and_names_resolve():
    # the CLI parses its arguments before scipy, numba and reportlab load
    code = ("import sys, dotpuzzle as dp, dotpuzzle.cli.main; "
            "assert not {'scipy', 'numba', 'reportlab'} & set(sys.modules), sorted(sys.modules); "
            "assert callable(dp.trace) and dp.Params().levels == 3 and 'trace' in dir(dp); "
            "print('ok')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    import dotpuzzle
    with pytest.raises(AttributeError):
        dotpuzzle.no_such_name


def test_paper_on_every_command_and_batch_jobs_carry_it():
    import dataclasses
    from dotpuzzle.api import params_from
    from dotpuzzle.cli.batch import _defaults
    from dotpuzzle.cli.main import build_parser
    from dotpuzzle.params import paper_params
    parser = build_parser()
    for cmd in ("edges", "draw", "make", "batch"):
        args = parser.parse_args([cmd, "p.jpg", "-o", "x", "--paper"])
        assert args.paper is True
        assert parser.parse_args([cmd, "p.jpg", "-o", "x"]).paper is False
    job = _defaults(parser.parse_args(["batch", "p.jpg", "-o", "x", "--paper",
                                       "--set", "tau=0.5"]))
    p = params_from(job.sets, job.levels)
    assert p == dataclasses.replace(paper_params(), tau=0.5)


# -- outputs together, refusals before the work ----------------------------------------------

@pytest.fixture
def no_work(monkeypatch):
    """Any tracing is a failure: the refusal must come before the work."""
    import dotpuzzle.api as api

    def trace(*a, **k):
        raise AssertionError("traced before refusing")
    monkeypatch.setattr(api, "trace", trace)


@pytest.mark.parametrize("argv,said", [
    (["-o", "/sys/o.pdf"], "-o /sys/o.pdf: cannot write a file in /sys"),
    (["-o", "OUT/o.pdf", "--json", "/proc/x.json"], "--json /proc/x.json: cannot write a file in /proc"),
    (["-o", "OUT/o.pdf", "--svg", "OUT/o.pdf"], "--svg OUT/o.pdf: the file must end in .svg"),
    (["-o", "OUT/o.pdf", "--json", "OUT/o.pdf"], "--json OUT/o.pdf: is the same file as output"),
    (["-o", "OUT/o.pdf", "--subject", "5000,5000,6000,6000"],
     "--subject 5000,5000,6000,6000: outside the photo (451x300 pixels)"),
    (["-o", "OUT/o.pdf", "--subject=-90,0,-1,50"], "--subject -90,0,-1,50: outside the photo"),
    (["-o", "OUT/o.pdf", "--debug-dir", "/proc/dbg"], "--debug-dir /proc/dbg: cannot write in /proc"),
])
def test_outputs_and_subject_refused_before_the_work(argv, said, small, tmp_path, capsys,
                                                      no_work):
    # /sys and /proc take no new file from anyone, root included (whom os.access lets by)
    argv = [str(a).replace("OUT", str(tmp_path)) for a in argv]
    rc, err = run(["make", small, *argv], capsys)
    assert rc == 2, err
    assert err.startswith(f"dotpuzzle: {said.replace('OUT', str(tmp_path))}"), err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_outputs_land_together_or_not_at_all(small, tmp_path, capsys, monkeypatch):
    """A --json that fails while it is written leaves no PDF, SVG or temporary behind."""
    import dotpuzzle.api as api
    out, svg, js = tmp_path / "o.pdf", tmp_path / "o.svg", tmp_path / "o.json"
    argv = ["make", small, "-o", out, "--svg", svg, "--json", js, "--work-size", 256,
            "--dots", 20]

    def broken(obj, path):
        raise OSError(28, "No space left on device")
    with monkeypatch.context() as m:
        m.setattr(api, "save_json", broken)
        rc, err = run(argv, capsys)
    assert rc == 1 and "No space left" in err
    assert list(tmp_path.iterdir()) == []
    rc, err = run(argv, capsys)                  # and all three when nothing fails
    assert rc == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.json", "o.pdf", "o.svg"]
    assert json.loads(js.read_text())["version"] == 1


# -- what the commands say ------------------------------------------------------------------

def test_make_says_in_one_line_what_it_wrote(small, tmp_path, capsys):
    out, js = tmp_path / "p.pdf", tmp_path / "p.json"
    argv = ["make", small, "-o", out, "--work-size", 300, "--dots", 20, "--json", js]
    assert main([str(a) for a in argv]) == 0
    said = capsys.readouterr()
    assert said.out.count("\n") == 1 and said.err == ""
    assert said.out.startswith(f"wrote {out} (") and f", {js}" in said.out
    assert "20 dots, detail level 2" in said.out and out.exists() and js.exists()
    assert main([str(a) for a in argv + ["-q"]]) == 0
    assert capsys.readouterr() == ("", "")                  # -q: nothing at all


def test_make_with_its_json_on_standard_output_keeps_that_json(small, tmp_path):
    r = subprocess.run([sys.executable, "-m", "dotpuzzle.cli.main", "make", str(small), "-o",
                        str(tmp_path / "p.pdf"), "--work-size", "300", "--dots", "20",
                        "--json", "-"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["version"] == 1                    # nothing else on stdout
    assert r.stderr.startswith(f"wrote {tmp_path / 'p.pdf'} (") and "standard output" in r.stderr


def test_a_fallback_says_what_is_drawn_instead(small, tmp_path, capsys, monkeypatch):
    from dotpuzzle import api
    from dotpuzzle.puzzle.compose import _whole_photo
    monkeypatch.setattr(api, "photo_subject",
                        lambda photo, subject, *how, **kw: _whole_photo(*photo.image.shape[:2], "no clear subject"))
    assert main(["make", str(small), "-o", str(tmp_path / "p.pdf"), "--work-size", "300",
                 "--dots", "20", "-q"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no clear subject, so the whole photo's most significant " \
        "contours are drawn instead; --subject X0,Y0,X1,Y1 says where it is" in err


@pytest.mark.parametrize("command", ["edges", "draw", "make", "batch", "serve"])
def test_each_commands_help_gives_examples(command, capsys):
    with pytest.raises(SystemExit) as e:
        main([command, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    examples = text.split("examples:\n", 1)[1].split("\n\n")[0].splitlines()
    assert 2 <= len(examples) <= 3 and all(x.startswith(f"  dotpuzzle {command}") for x in examples)
    if command in ("make", "batch"):
        flat = " ".join(text.split())
        assert "easy 30, medium 75, hard 150, expert 450 dots" in flat
        assert "(ranges 20-40, 50-100, 100-200, 300-1000)" in flat
    if command in ("draw", "make", "batch"):
        assert "detail level 1..N, 1 the coarsest" in " ".join(text.split())


LIBRARIES = ("pillow", "numba", "reportlab", "scipy", "onnxruntime", "numpy", "scikit", "skimage",
             "starlette", "uvicorn", "python-multipart", "python_multipart", "rustworkx",
             "pooch", "platformdirs", "opencv", "tqdm", "llvm")


def test_no_message_a_user_sees_names_a_library():
    # the text of every error raised and line printed in the package, and the web page's own
    # words (Dask is named where a user chooses it, --scheduler: not a library behind them)
    import ast
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "dotpuzzle"
    said = []
    for f in root.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and (getattr(node.func, "id", "") or getattr(
                    node.func, "attr", "")) in ("print", "InputError", "UsageError",
                                                "UploadError", "_refuse", "HTTPError"):
                said += [(f.name, s.value) for s in ast.walk(node)
                         if isinstance(s, ast.Constant) and isinstance(s.value, str)]
    for f in (root / "web" / "static").iterdir():
        if f.suffix in (".js", ".html"):
            said += [(f.name, s) for s in re.findall(r"[\"'`]([^\"'`\n]{12,})[\"'`]", f.read_text())]
            said += [(f.name, s) for s in re.findall(r">([^<>]{12,})<", f.read_text())]
    from dotpuzzle.image.load import UNREADABLE
    said.append(("load.py", UNREADABLE))
    assert len(said) > 200
    named = [(f, s) for f, s in said if any(lib in s.lower() for lib in LIBRARIES)]
    assert not named, named


# -- draw --subject ----------------------------------------------------------------------------

def test_draw_of_a_subject_stays_within_its_box(small, tmp_path, capsys):
    """``draw --subject X0,Y0,X1,Y1``: the line is of the subject inside the box (its outline
    and inner contours), so every point of it lies in the box; subject.png is its mask. The
    whole photo's line (the default, all) reaches well outside that box."""
    box = (150, 30, 330, 230)                        # photo pixels of the 451x300 cat photo
    js, dbg = tmp_path / "l.json", tmp_path / "dbg"
    rc, err = run(["draw", small, "-o", tmp_path / "l.svg", "--work-size", 400, "--json", js,
                   "--subject", ",".join(map(str, box)), "--debug-dir", dbg], capsys)
    assert rc == 0, err
    p = np.array(json.loads(js.read_text())["path"])
    slack = 6                   # the outline snapped onto a line 3 working px off, then curved
    assert p[:, 0].min() >= box[0] - slack and p[:, 0].max() <= box[2] + slack
    assert p[:, 1].min() >= box[1] - slack and p[:, 1].max() <= box[3] + slack
    mask = np.asarray(Image.open(dbg / "subject.png")) >= 128
    assert mask.shape == (300, 451) and 0.005 < mask.mean() < 0.3
    ys, xs = np.nonzero(mask)
    # (the box covers whole working pixels, 1.13 photo px each)
    assert xs.min() >= box[0] - 2 and xs.max() < box[2] + 2
    assert ys.min() >= box[1] - 2 and ys.max() < box[3] + 2
    rc, err = run(["draw", small, "-o", tmp_path / "w.svg", "--work-size", 400, "--json", js,
                   "--debug-dir", tmp_path / "all"], capsys)
    assert rc == 0, err
    whole = np.array(json.loads(js.read_text())["path"])
    assert (whole[:, 0] < box[0] - 50).any() and (whole[:, 0] > box[2] + 50).any()
    assert (np.asarray(Image.open(tmp_path / "all" / "subject.png")) == 255).all()


@pytest.mark.parametrize("argv,said", [
    (["--subject", "5000,5000,6000,6000"],
     "--subject 5000,5000,6000,6000: outside the photo (451x300 pixels)"),
    (["--subject", "1,2,3"], "--subject 1,2,3: expected auto, all, X0,Y0,X1,Y1 or a mask image"),
    (["--subject", "auto", "--subject-model", "OUT/none.onnx"], "--subject-model OUT/none.onnx"),
    (["--subject", "all", "--subject-model", "nosuch"], "--subject-model nosuch: unknown model"),
])
def test_draw_refuses_a_bad_subject_before_the_work(argv, said, small, tmp_path, capsys, no_work):
    argv = [str(a).replace("OUT", str(tmp_path)) for a in argv]
    rc, err = run(["draw", small, "-o", tmp_path / "l.svg", *argv], capsys)
    assert rc == 2, err
    assert err.startswith(f"dotpuzzle: {said.replace('OUT', str(tmp_path))}"), err
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_draw_auto_that_falls_back_draws_the_whole_photo_and_says_so(small, tmp_path, capsys,
                                                                     monkeypatch):
    from dotpuzzle import api
    from dotpuzzle.puzzle.compose import _whole_photo
    monkeypatch.setattr(api, "photo_subject", lambda photo, subject, *how, **kw: _whole_photo(
        *photo.image.shape[:2], "no clear subject: nothing stands out"))
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    assert main(["draw", str(small), "-o", str(a), "--work-size", "300", "--subject", "auto"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nothing stands out, so the whole photo is drawn" in err
    assert main(["draw", str(small), "-o", str(b), "--work-size", "300"]) == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("subject,said", [
    ("0,0,8,8", "no subject found inside the rectangle, so the whole photo is drawn"),
    ("443,292,451,300", "no subject found inside the rectangle, so the whole photo is drawn"),
    ("0,0,20,20", "no subject found inside the rectangle, so the whole photo is drawn"),
    ("MASK", "the subject is too small to draw its outline, so the whole photo is drawn"),
])
def test_draw_of_a_subject_too_small_draws_the_whole_photo_and_says_so(subject, said, small,
                                                                       tmp_path, capsys):
    """A rectangle with nothing found in it, or a subject whose outline is too small to draw
    (make handles both): draw falls back to the whole photo, the same line as ``all``, and
    says so in one line (not a rectangle's frame, not an internal error)."""
    if subject == "MASK":
        m = np.zeros((300, 451), np.uint8)
        m[:3, :3] = 255
        subject = tmp_path / "corner.png"
        Image.fromarray(m).save(subject)
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    rc, err = run(["draw", small, "-o", a, "--work-size", 256, "--subject", subject], capsys)
    assert rc == 0, err
    assert err.count("\n") == 1 and said in err, err
    assert "the rectangle itself" not in err
    rc, err = run(["draw", small, "-o", b, "--work-size", 256, "--subject", "all"], capsys)
    assert rc == 0, err
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("command", ["draw", "make"])
def test_a_mask_that_vanishes_at_the_working_size_is_refused_by_name(command, small, tmp_path,
                                                                      capsys):
    """A mask whose white is one photo pixel, gone once scaled to the working size: refused
    in one line naming the file (not a --mask option there is not), no output."""
    m = np.zeros((300, 451), np.uint8)
    m[150, 200] = 255
    mask = tmp_path / "dot.png"
    Image.fromarray(m).save(mask)
    out = tmp_path / ("l.svg" if command == "draw" else "p.pdf")
    rc, err = run([command, small, "-o", out, "--work-size", 256, "--subject", mask], capsys)
    assert rc == 2, err
    assert err.startswith(f"dotpuzzle: {mask}: the mask's white area vanishes"), err
    assert err.count("\n") == 1 and not out.exists()


def test_make_of_a_rectangle_with_nothing_in_it_draws_the_whole_photo_as_it_says(small,
                                                                                  tmp_path,
                                                                                  capsys):
    """make --subject X0,Y0,X1,Y1 where nothing is found: the whole photo's contours, as its
    one line says (not the rectangle's frame), the JSON's subject the whole photo's."""
    js = tmp_path / "p.json"
    rc, err = run(["make", small, "-o", tmp_path / "p.pdf", "--work-size", 256, "--json", js,
                   "--subject", "0,0,20,20", "-q"], capsys)
    assert rc == 0, err
    assert err.count("\n") == 1 and "the whole photo's most significant contours" in err, err
    assert "the rectangle itself" not in err and "round the whole subject" in err
    subject = json.loads(js.read_text())["subject"]
    assert subject["fallback"] and subject["mode"] == "rect" and subject["method"] == "all"
    assert subject["bbox"] == [0, 0, 451, 300]
