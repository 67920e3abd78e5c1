"""The web server (``dotpuzzle serve``) through Starlette's test client: every endpoint, the
same bytes as the command line, every bad input refused as JSON, the pool's limits, and the
request folders gone afterwards. Photos are processed at 256 px so that the tests stay fast.
"""
from __future__ import annotations

import base64
import io
import json
import logging
import re
import shutil
import struct
import warnings
import zlib
from html.parser import HTMLParser
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="the web page's dependencies are not installed")
pytest.importorskip("python_multipart", reason="the web page's dependencies are not installed")
with warnings.catch_warnings():
    warnings.simplefilter("ignore")        # starlette's notice that it prefers httpx2
    from starlette.testclient import TestClient

from dotpuzzle.cli.main import main as cli                      # noqa: E402
from dotpuzzle.image.load import UNREADABLE                     # noqa: E402
from dotpuzzle.web import create_app                            # noqa: E402
from dotpuzzle.web.pool import Busy, ClientGone, Pool, Timeout, WorkerLost  # noqa: E402
from dotpuzzle.web.upload import UploadError, read_form         # noqa: E402

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
WORK = 256
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def tmp_root(tmp_path_factory):
    return tmp_path_factory.mktemp("web-requests")


@pytest.fixture(scope="module")
def client(tmp_root):
    app = create_app(workers=2, work_size=WORK, tmp_root=str(tmp_root))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with TestClient(app) as c:
            yield c


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("photos")
    for name in ("chelsea.jpg", "motorcycle.jpg"):
        shutil.copy(SAMPLES / name, d / name)
    return d


@pytest.fixture(autouse=True)
def no_request_folders_left(request, tmp_root):
    """After every test, every request's temporary folder is gone (failed ones included)."""
    yield
    if "client" in request.fixturenames:
        assert list(Path(tmp_root).iterdir()) == []


def post(client, path, photo, data=None, name=None, **kw):
    photo = Path(photo)
    files = {"photo": (name or photo.name, photo.read_bytes(), "image/jpeg")}
    return client.post(path, files=files, data=data or {}, **kw)


def assert_error(r, status, field=None, words=None):
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    assert isinstance(body["error"], str) and body["error"] and "\n" not in body["error"]
    assert "Traceback" not in body["error"]
    assert body.get("field") == field, body
    if words:
        assert re.search(words, body["error"], re.I), body["error"]
    return body


def run_cli(*argv):
    assert cli([str(a) for a in argv] + ["--work-size", str(WORK)]) == 0


# -- the page --------------------------------------------------------------------------------

class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.controls, self.labels_for, self.in_label = [], [], set(), 0
        self.wrapped = set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if key in a and tag in ("script", "link", "img"):
                self.refs.append(a[key])
        if tag == "label":
            self.in_label += 1
            if a.get("for"):
                self.labels_for.add(a["for"])
        if tag in ("input", "select", "textarea") and a.get("type") != "hidden":
            self.controls.append(a.get("id"))
            if self.in_label:
                self.wrapped.add(a.get("id"))

    def handle_endtag(self, tag):
        if tag == "label":
            self.in_label -= 1


def test_page_is_small_offline_and_labelled(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "default-src 'self'" in r.headers["content-security-policy"]
    page = _Page()
    page.feed(r.text)
    total = len(r.content)
    assert page.refs, "the page loads its script and style"
    for ref in set(page.refs):
        assert ref.startswith("/static/"), f"{ref}: every resource comes from the package"
        res = client.get(ref)
        assert res.status_code == 200, ref
        total += len(res.content)
        text = re.sub(rb'xmlns(:\w+)?="[^"]*"', b"", res.content)   # a name, not a fetch
        assert not re.search(rb"(?:https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text), \
            f"{ref} names another server"
    assert total < 200_000, f"the page weighs {total} bytes"
    unlabelled = [c for c in page.controls if c not in page.labels_for and c not in page.wrapped]
    assert page.controls and not unlabelled, f"fields without a label: {unlabelled}"
    assert client.get("/static/../app.py").status_code == 404
    assert client.get("/static/nothing.js").status_code == 404


def test_health_and_options(client):
    r = client.get("/healthz")
    assert (r.status_code, r.text) == (200, "ok")
    opts = client.get("/api/options").json()
    assert "classroom" in [t["name"] for t in opts["templates"]]
    assert set(opts["difficulties"]) == {"easy", "medium", "hard", "expert"}
    assert opts["max_upload"] == 25 * 1024 * 1024


# -- the same bytes as the command line --------------------------------------------------------

def test_pdf_equals_the_cli(client, photos, tmp_path):
    form = {"difficulty": "medium", "level": "1", "page": "letter", "orientation": "portrait",
            "template": "activity-book", "title": "Our cat", "seed": "3"}
    r = post(client, "/api/puzzle", photos / "chelsea.jpg", form)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/pdf"
    assert 'filename="chelsea.pdf"' in r.headers["content-disposition"]
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--difficulty", "medium",
            "--level", "1", "--page", "letter", "--orientation", "portrait", "--template",
            "activity-book", "--title", "Our cat", "--seed", "3")
    assert r.content == (tmp_path / "cli.pdf").read_bytes()


def test_pdf_with_dots_and_ends_equals_the_cli(client, photos, tmp_path):
    form = {"dots": "40", "start": "50,60", "end": "400,250"}
    r = post(client, "/api/puzzle?format=pdf", photos / "chelsea.jpg", form)
    assert r.status_code == 200, r.text
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--dots", "40",
            "--start", "50,60", "--end", "400,250")
    assert r.content == (tmp_path / "cli.pdf").read_bytes()


def _check_contract(out, width, height):
    """make's --json object as CONTRACT.md states it (checked here, not read from there)."""
    assert out["version"] == 1
    assert out["source"] == {"path": "chelsea.jpg", "width": width, "height": height}
    assert isinstance(out["levels"], int) and 1 <= out["level"] <= out["levels"]
    assert "total" in out["timings"] and all(v >= 0 for v in out["timings"].values())
    for key in ("detected_edges", "odd_vertices", "graph_edges", "duplicate_edges",
                "auxiliary_edges", "path_length", "retraced_length", "auxiliary_length",
                "fidelity_p95_mm"):
        assert isinstance(out["stats"][key], (int, float)), key
    w, h = out["page"]["size_mm"]
    assert sorted((round(w, 1), round(h, 1))) in ([210.0, 297.0], [215.9, 279.4])
    assert out["page"]["margin_mm"] > 0
    assert len(out["path"]) >= 2 and all(0 <= x <= w and 0 <= y <= h for x, y in out["path"])
    assert out["start"] == out["path"][0] and out["end"] == out["path"][-1]
    assert out["dot_radius_mm"] > 0 and out["label_font_pt"] > 0
    assert [d["n"] for d in out["dots"]] == list(range(1, len(out["dots"]) + 1))
    for d in out["dots"]:
        x0, y0, x1, y1 = d["label"]
        assert 0 <= d["x"] <= w and 0 <= d["y"] <= h and x0 < x1 and y0 < y1


def test_json_follows_the_contract_and_the_cli(client, photos, tmp_path):
    r = post(client, "/api/puzzle?format=json", photos / "chelsea.jpg", {"difficulty": "easy"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    out = r.json()
    _check_contract(out, 451, 300)
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--difficulty", "easy",
            "--json", tmp_path / "cli.json")
    ref = json.loads((tmp_path / "cli.json").read_text())
    for d in (out, ref):
        d.pop("timings")
    ref["source"]["path"] = "chelsea.jpg"
    assert out == ref          # every key the CLI gives (picture_mm, subject, ...) is here too


def test_phone_photo_turned_by_its_exif_orientation(client, photos):
    """A camera's JPEG stored on its side with EXIF orientation 6 is drawn upright."""
    from PIL import Image
    img = Image.open(photos / "chelsea.jpg").transpose(Image.Transpose.ROTATE_90)
    exif = Image.Exif()
    exif[0x0112] = 6                                  # "turn 90 degrees clockwise to view"
    buf = io.BytesIO()
    img.save(buf, "JPEG", quality=92, exif=exif)
    r = client.post("/api/puzzle?format=json", files={"photo": ("IMG_1234.JPG", buf.getvalue(),
                                                                "image/jpeg")})
    assert r.status_code == 200, r.text
    assert r.json()["source"] == {"path": "IMG_1234.JPG", "width": 451, "height": 300}


def test_png_pages_equal_the_cli(client, photos, tmp_path):
    pages = {}
    for page in (1, 2):
        r = post(client, f"/api/puzzle?format=png&page={page}", photos / "chelsea.jpg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/png", r.text
        pages[page] = r.content
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--png",
            tmp_path / "cli.png")
    assert pages[1] == (tmp_path / "cli.png").read_bytes()
    from PIL import Image
    a, b = (Image.open(io.BytesIO(pages[p])) for p in (1, 2))
    assert a.size == b.size and pages[1] != pages[2]


def test_preview_gives_both_pages(client, photos):
    r = post(client, "/api/preview", photos / "chelsea.jpg", {"difficulty": "hard"})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["source"] == {"path": "chelsea.jpg", "width": 451, "height": 300}
    assert 100 <= out["dots"] <= 200 and out["title"] == "Chelsea"
    from PIL import Image
    sizes = []
    for key in ("worksheet", "key"):
        head, data = out[key].split(",", 1)
        assert head == "data:image/png;base64"
        sizes.append(Image.open(io.BytesIO(base64.b64decode(data))).size)
    assert sizes[0] == sizes[1] and min(sizes[0]) > 300


def test_the_previews_detail_is_the_level_asked_or_the_templates(photos, monkeypatch):
    """What the page says beside the preview ("... at detail level D") is the level the
    puzzle of the subject was drawn at: the one asked, else the template's."""
    from dotpuzzle.web import options, work
    monkeypatch.setattr(work, "_DRAWINGS", {})
    path = str(photos / "chelsea.jpg")
    for form, want in (({}, 2), ({"level": "1"}, 1), ({"template": "adult"}, 3)):
        out, _ = work.preview(path, "chelsea.jpg", options.parse(dict(form, difficulty="easy")),
                              WORK)
        assert out["level"] == want, form


def test_previews_of_one_photo_trace_it_once(photos, monkeypatch):
    """A preview after a change of layout options reuses the worker's drawing of the photo,
    and gives the pages a fresh run gives."""
    from dotpuzzle import api
    from dotpuzzle.web import options, work
    traced = []
    trace = api.trace
    monkeypatch.setattr(api, "trace", lambda *a, **k: traced.append(1) or trace(*a, **k))
    monkeypatch.setattr(work, "_DRAWINGS", {})
    path, form = str(photos / "chelsea.jpg"), {"difficulty": "hard", "level": "3", "seed": "2",
                                               "page": "letter", "title": "T", "template": "adult",
                                               "subject": "60,20,420,290", "jumps": "lift"}
    work.preview(path, "chelsea.jpg", options.parse({}), WORK)
    again = work.preview(path, "chelsea.jpg", options.parse(form), WORK)
    assert len(traced) == (1 if work.cache_applies() else 2)
    work._DRAWINGS.clear()
    fresh = work.preview(path, "chelsea.jpg", options.parse(form), WORK)
    assert again[1] == fresh[1] and again[0]["dots"] == fresh[0]["dots"]
    work.preview(path, "chelsea.jpg", options.parse(dict(form, levels="4")), WORK)
    assert len(traced) == (3 if work.cache_applies() else 4)      # other tracing: traced anew
    work.forget(0)                                 # kept for a while only
    assert work._DRAWINGS == {}


def test_a_kept_drawing_does_not_look_for_the_subject_beside(photos, monkeypatch):
    """The subject is found beside the trace only when the photo is traced (a miss): a kept
    drawing asks for nothing of it again (not a mask's digest, not the cores' split)."""
    from dotpuzzle.web import options, work
    if not work.cache_applies():
        pytest.skip("no kept drawings")
    early = []
    real = work._early
    monkeypatch.setattr(work, "_early", lambda *a: early.append(1) or real(*a))
    monkeypatch.setattr(work, "_DRAWINGS", {})
    path = str(photos / "chelsea.jpg")
    work.preview(path, "chelsea.jpg", options.parse({"difficulty": "easy"}), WORK)
    work.preview(path, "chelsea.jpg", options.parse({"difficulty": "hard"}), WORK)
    assert early == [1]


def _jobs(client, monkeypatch):
    """The names of the jobs the server sends its workers from now on."""
    pool, sent = client.app.state.pool, []
    run = pool.run

    async def counted(name, *a, **k):
        sent.append(name)
        return await run(name, *a, **k)
    monkeypatch.setattr(pool, "run", counted)
    return sent


def test_download_after_preview_is_kept(client, photos, tmp_path, monkeypatch):
    """The PDF, JSON and pages after a preview of the same photo and options reach no worker
    (but the page at a resolution not drawn yet, drawn from the puzzle kept), are answered
    within a second, and are make's bytes."""
    import time
    form = {"difficulty": "medium", "seed": "11", "title": "Kept"}
    sent = _jobs(client, monkeypatch)
    assert post(client, "/api/preview", photos / "chelsea.jpg", form).status_code == 200
    assert sent == ["made"]
    t0 = time.perf_counter()
    pdf = post(client, "/api/puzzle", photos / "chelsea.jpg", form)
    seconds = time.perf_counter() - t0
    assert pdf.status_code == 200 and sent == ["made"] and seconds < 1.0, seconds
    js = post(client, "/api/puzzle?format=json", photos / "chelsea.jpg", form)
    assert js.status_code == 200 and js.headers["content-type"] == "application/json"
    assert sent == ["made"]
    png = post(client, "/api/puzzle?format=png&page=2", photos / "chelsea.jpg", form)
    assert png.status_code == 200 and sent == ["made", "render"]
    again = post(client, "/api/puzzle?format=png&page=2", photos / "chelsea.jpg", form)
    assert again.content == png.content and sent == ["made", "render"]
    # another file name is another title and source: made anew; its page in the same job
    assert post(client, "/api/puzzle?format=png", photos / "chelsea.jpg", form, name="b.jpg"
                ).status_code == 200 and sent == ["made", "render", "made"]
    assert post(client, "/api/puzzle", photos / "chelsea.jpg", form, name="b.jpg"
                ).status_code == 200 and sent == ["made", "render", "made"]
    pv = post(client, "/api/preview", photos / "chelsea.jpg", form, name="b.jpg")
    assert pv.status_code == 200 and sent == ["made", "render", "made", "render", "render"]
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--difficulty", "medium",
            "--seed", "11", "--title", "Kept", "--json", tmp_path / "cli.json")
    assert pdf.content == (tmp_path / "cli.pdf").read_bytes()
    ref, out = json.loads((tmp_path / "cli.json").read_text()), js.json()
    for d in (out, ref):
        d.pop("timings")
    ref["source"]["path"] = "chelsea.jpg"
    assert out == ref


def test_other_options_reuse_the_drawing_with_make_bytes(client, photos, tmp_path):
    """A PDF laid out from a drawing the worker kept (another difficulty, page and jumps
    than the preview's) is make's bytes with those options."""
    base = {"seed": "5", "start": "60,60", "end": "390,240"}
    assert post(client, "/api/preview", photos / "chelsea.jpg", base).status_code == 200
    form = dict(base, difficulty="hard", page="letter", jumps="lift", level="3")
    r = post(client, "/api/puzzle", photos / "chelsea.jpg", form)
    assert r.status_code == 200, r.text
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--seed", "5",
            "--start", "60,60", "--end", "390,240", "--difficulty", "hard", "--page", "letter",
            "--jumps", "lift", "--level", "3")
    assert r.content == (tmp_path / "cli.pdf").read_bytes()


def test_mask_upload_equals_the_cli_and_is_keyed_by_its_bytes(client, photos, tmp_path):
    """subject=mask with the picture as the file field mask: make's bytes with --subject
    MASK; another mask for the same photo and options is other work, not the kept one."""
    from PIL import Image
    masks = []
    for i, box in enumerate([(120, 60, 360, 290), (20, 20, 200, 200)]):
        m = Image.new("L", (451, 300), 0)
        m.paste(255, box)
        masks.append(tmp_path / f"mask{i}.png")
        m.save(masks[-1])
    got = []
    for m in masks:
        r = client.post("/api/puzzle", data={"subject": "mask", "difficulty": "easy"},
                        files={"photo": ("chelsea.jpg", (photos / "chelsea.jpg").read_bytes(),
                                         "image/jpeg"),
                               "mask": ("mask.png", m.read_bytes(), "image/png")})
        assert r.status_code == 200, r.text
        got.append(r.content)
    run_cli("make", photos / "chelsea.jpg", "-o", tmp_path / "cli.pdf", "--subject", masks[1],
            "--difficulty", "easy")
    assert got[1] == (tmp_path / "cli.pdf").read_bytes() and got[0] != got[1]


def test_enlarged_page_at_a_resolution(client, photos):
    from PIL import Image
    sizes = {}
    for dpi in (100, 200):
        r = post(client, f"/api/puzzle?format=png&page=1&dpi={dpi}", photos / "chelsea.jpg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/png", r.text
        sizes[dpi] = Image.open(io.BytesIO(r.content)).size
    assert [round(a / b, 2) for a, b in zip(sizes[200], sizes[100])] == [2.0, 2.0]
    assert sizes[200][0] >= 1600                           # A4's 210 mm at 200 dpi
    for bad in ("0", "301", "big", "-5"):
        assert_error(post(client, f"/api/puzzle?format=png&dpi={bad}", photos / "chelsea.jpg"),
                     400, "dpi", "30..300")


def _outline_points(d):
    return [tuple(map(float, p.split(","))) for part in re.split(r"[MZ]", d) if part
            for p in part.split("L")]


def test_subject_outline_once_per_photo(client, photos, monkeypatch):
    """POST /api/subject: the found subject's outline in photo pixels, around its box; the
    second ask of the photo, and a puzzle after it, find no subject again."""
    sent = _jobs(client, monkeypatch)
    r = post(client, "/api/subject", photos / "chelsea.jpg", {"difficulty": "easy"})
    assert r.status_code == 200, r.text
    out = r.json()
    w, h = out["source"]["width"], out["source"]["height"]
    x0, y0, x1, y1 = out["subject"]["bbox"]
    pts = _outline_points(out["outline"])
    assert len(pts) >= 8 and all(-1 <= x <= w + 1 and -1 <= y <= h + 1 for x, y in pts)
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    slack = 0.02 * max(w, h) + 2             # the simplified outline, in photo pixels
    assert abs(min(xs) - x0) < slack and abs(max(xs) - x1) < slack
    assert abs(min(ys) - y0) < slack and abs(max(ys) - y1) < slack
    again = post(client, "/api/subject", photos / "chelsea.jpg", {"difficulty": "hard"})
    assert again.json() == out and sent == ["subject"]
    key = client.app.state.cache
    found = [v for k, v in key._data.items() if k[0] == "subject"]
    assert found, "the subject is kept"
    whole = post(client, "/api/subject", photos / "chelsea.jpg", {"subject": "all"})
    assert whole.json()["outline"] == "" and sent == ["subject", "subject"]


def test_made_uses_the_subject_given(photos, monkeypatch):
    """A worker's job with the photo's subject found already does not look for it again."""
    import pickle
    from dotpuzzle import api
    from dotpuzzle.web import options, work
    path, opts = str(photos / "chelsea.jpg"), options.parse({"difficulty": "easy"})
    found, _ = work.subject(path, "chelsea.jpg", opts, WORK)
    monkeypatch.setattr(work, "_DRAWINGS", {})
    ref = work.made(path, "chelsea.jpg", opts, WORK)
    monkeypatch.setattr(work, "_DRAWINGS", {})

    def never(*a, **k):
        raise AssertionError("the subject was looked for again")
    monkeypatch.setattr(api, "photo_subject", never)
    out = work.made(path, "chelsea.jpg", opts, WORK, found=found)
    assert out["pdf"] == ref["pdf"] and out["subject"] is None
    assert pickle.loads(ref["subject"]).bbox == pickle.loads(found).bbox


def test_store_is_bounded_and_shares_a_job():
    import asyncio
    from dotpuzzle.web.cache import Cache
    c = Cache(max_bytes=100)
    for i in range(5):
        c.put(i, f"v{i}", 30)
    assert list(c._data) == [2, 3, 4] and c.bytes == 90          # the oldest dropped
    c.get(2)
    c.put(5, "v5", 30)
    assert list(c._data) == [4, 2, 5] and c.bytes <= 100          # least recently used
    c.put(6, "huge", 101)
    assert 6 not in c and c.bytes == 90

    async def go():
        made = []

        async def make():
            made.append(1)
            await asyncio.sleep(0.05)
            return "x", 10
        a, b = await asyncio.gather(c.get_or_make("k", make), c.get_or_make("k", make))
        assert (a, b, len(made)) == ("x", "x", 1)
        assert await c.get_or_make("k", make) == "x" and len(made) == 1

        async def gone():
            await asyncio.sleep(0.05)
            raise ClientGone
        first = asyncio.ensure_future(c.get_or_make("g", gone))
        await asyncio.sleep(0)
        assert await c.get_or_make("g", make) == "x"              # made for the one left
        with pytest.raises(ClientGone):
            await first
    asyncio.run(go())


def test_cli_refuses_an_unprintable_title(photos, tmp_path, capsys):
    out = tmp_path / "cat.pdf"
    assert cli(["make", str(photos / "chelsea.jpg"), "-o", str(out), "--title", "Cat \U0001F431",
                "--work-size", str(WORK)]) == 2
    err = capsys.readouterr().err
    assert err == ("dotpuzzle: --title Cat \U0001F431: the page's font cannot print "
                   "\U0001F431 (U+1F431); leave it out\n")
    assert not out.exists()
    from dotpuzzle.drawing.fonts import unprintable
    assert unprintable("Zoë's café, 5 €\t\u0416") == ["\t", "\u0416"]
    from dotpuzzle.api import default_title
    assert default_title("\U0001F431 my_cat.jpg") == "My Cat"        # left out, not a box
    assert default_title("\U0001F431.jpg") == "Connect the dots"


def test_set_equals_batch_all_levels(client, photos, tmp_path):
    r = post(client, "/api/set", photos / "chelsea.jpg", {"book_title": "Cats"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/pdf"
    run_cli("batch", photos / "chelsea.jpg", "-o", tmp_path / "out", "--all-levels", "--book",
            tmp_path / "set.pdf", "--book-title", "Cats", "--jobs", "1")
    assert r.content == (tmp_path / "set.pdf").read_bytes()


def test_set_after_a_preview_traces_once(photos, tmp_path, monkeypatch):
    """The set laid out from the drawing a preview left in the worker: no trace again, and
    still the bytes of batch --all-levels --book."""
    from dotpuzzle import api
    from dotpuzzle.web import options, work
    traced = []
    trace = api.trace
    monkeypatch.setattr(api, "trace", lambda *a, **k: traced.append(1) or trace(*a, **k))
    monkeypatch.setattr(work, "_DRAWINGS", {})
    path, form = str(photos / "chelsea.jpg"), {"seed": "2", "jumps": "lift"}
    opts = options.parse(form)
    work.preview(path, "chelsea.jpg", opts, WORK)
    (tmp_path / "req").mkdir()
    data = work.puzzle_set(path, "chelsea.jpg", options.parse(form, known=options.FIELDS +
                                                                 options.BOOK_FIELDS), WORK,
                           tmp_path / "req", "Cats", True)
    assert len(traced) == (1 if work.cache_applies() else 2)
    run_cli("batch", photos / "chelsea.jpg", "-o", tmp_path / "out", "--all-levels", "--book",
            tmp_path / "set.pdf", "--book-title", "Cats", "--cover", "--seed", "2", "--jumps",
            "lift", "--jobs", "1")
    assert data == (tmp_path / "set.pdf").read_bytes()


def _book_files(photos):
    return [("photo", ("chelsea.jpg", (photos / "chelsea.jpg").read_bytes(), "image/jpeg")),
            ("photo", ("notes.txt", b"not a photo at all", "text/plain")),
            ("photo", ("motorcycle.jpg", (photos / "motorcycle.jpg").read_bytes(), "image/jpeg"))]


def test_book_with_progress_equals_batch_book(client, photos, tmp_path):
    r = client.post("/api/book", files=_book_files(photos), data={"difficulty": "easy"},
                    headers={"accept": "application/x-ndjson"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-ndjson")
    events = [json.loads(line) for line in r.text.splitlines()]
    assert [(e["done"], e["total"]) for e in events] == [(0, 3), (1, 3), (2, 3), (3, 3), (3, 3)]
    assert [e.get("ok") for e in events[1:4]] == [True, False, True]
    assert events[-1]["skipped"] == [{"name": "notes.txt",
                                      "error": "notes.txt: " + UNREADABLE}]
    run_cli("batch", photos / "chelsea.jpg", photos / "motorcycle.jpg", "-o", tmp_path / "out",
            "--book", tmp_path / "book.pdf", "--difficulty", "easy", "--jobs", "1")
    book = base64.b64decode(events[-1]["pdf"])
    assert book == (tmp_path / "book.pdf").read_bytes()
    plain = client.post("/api/book", files=_book_files(photos)[:2], data={"difficulty": "easy"})
    assert plain.status_code == 200 and plain.headers["content-type"] == "application/pdf"
    from pypdf import PdfReader
    assert len(PdfReader(io.BytesIO(plain.content)).pages) == 2        # a puzzle, its key
    assert [s["name"] for s in json.loads(plain.headers["x-dotpuzzle-skipped"])] == ["notes.txt"]


def test_book_refusals(client, photos):
    assert_error(client.post("/api/book", data={"difficulty": "easy"},
                             files=[("x", ("a.txt", b"x", "text/plain"))]), 400, "photo")
    r = client.post("/api/book", files=[("photo", ("a.txt", b"not a photo", "text/plain"))],
                    headers={"accept": "application/x-ndjson"})
    last = json.loads(r.text.splitlines()[-1])
    assert last["status"] == 400 and "no photo could be made" in last["error"]
    assert_error(client.post("/api/book", files=_book_files(photos), data={"dots": "3"}), 400,
                 "dots")
    assert_error(client.post("/api/book", files=_book_files(photos),
                             data={"book_title": "Pets \U0001F436"}), 400, "book_title",
                 "cannot print")


# -- bad inputs ------------------------------------------------------------------------------

def _png_header_only(w, h):
    """A PNG that claims w x h pixels: a decompression bomb's header, refused before decoding."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 1000)) + chunk(b"IEND", b""))


BAD_PHOTOS = [
    ("empty.jpg", b"", "empty file"),
    ("notes.jpg", b"hello, not a photo", "not an image file dotpuzzle can read"),
    ("bomb.png", _png_header_only(20000, 20000), "megapixels"),
    ("IMG_0001.HEIC", b"\0\0\0\x18ftypheic\0\0\0\0mif1heic" + b"\0" * 200, "HEIC"),
]


@pytest.mark.parametrize("name,data,words", BAD_PHOTOS, ids=[b[0] for b in BAD_PHOTOS])
def test_bad_photos_are_refused(client, name, data, words):
    r = client.post("/api/puzzle", files={"photo": (name, data, "image/jpeg")})
    body = assert_error(r, 400, "photo", words)
    assert body["error"].startswith(name) or words == "empty file"
    assert "/" not in body["error"].split(":")[0], "no server path in the message"
    assert "Pillow" not in body["error"] and "PIL" not in body["error"], "plain words"
    assert client.get("/healthz").text == "ok"


def test_truncated_photo_is_refused(client, photos):
    data = (photos / "chelsea.jpg").read_bytes()[:3000]
    assert_error(client.post("/api/puzzle", files={"photo": ("cut.jpg", data, "image/jpeg")}),
                 400, "photo",
                 "cut.jpg: (the photo is damaged|not an image file dotpuzzle can read)")


BAD_OPTIONS = [
    ({"dots": "5"}, "dots", "10..2000"),
    ({"dots": "many"}, "dots", "whole number"),
    ({"dots": "40", "difficulty": "easy"}, "dots", "not both"),
    ({"level": "9"}, "level", "1..3"),
    ({"level": "9", "levels": "9"}, "levels", "1..8"),
    ({"difficulty": "impossible"}, "difficulty", "easy"),
    ({"page": "a5"}, "page", "a4"),
    ({"orientation": "diagonal"}, "orientation", "portrait"),
    ({"template": "../../etc/passwd"}, "template", "no such template"),
    ({"template": "/etc/hostname"}, "template", "no such template"),
    ({"start": "10,10"}, "start", "both"),
    ({"start": "10", "end": "20,20"}, "start", "X,Y"),
    ({"start": "nan,1", "end": "20,20"}, "start", "X,Y"),
    ({"subject": "1,2"}, "subject", "rectangle"),
    ({"subject": "50,50,10,10"}, "subject", "above and left"),
    ({"subject": "mask"}, "subject", "mask"),
    ({"jumps": "fly"}, "jumps", "draw or lift"),
    ({"seed": "x"}, "seed", "whole number"),
    ({"seed": "-5"}, "seed", "0 or more"),
    ({"title": "t" * 201}, "title", "200"),
    ({"title": "Our cat \U0001F431"}, "title", "cannot print \U0001F431 \\(U\\+1F431\\)"),
    ({"work_size": "0"}, "work_size", "unknown field"),
]


@pytest.mark.parametrize("form,field,words", BAD_OPTIONS,
                         ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD_OPTIONS)])
def test_bad_options_are_refused_by_field(client, photos, form, field, words):
    assert_error(post(client, "/api/puzzle", photos / "chelsea.jpg", form), 400, field, words)


def test_options_checked_against_the_photo(client, photos):
    r = post(client, "/api/puzzle", photos / "chelsea.jpg", {"start": "5000,10", "end": "1,1"})
    assert_error(r, 400, "start", "outside the photo")
    assert post(client, "/api/puzzle", photos / "chelsea.jpg").status_code == 200


def test_bad_requests(client, photos):
    assert_error(client.post("/api/puzzle", data={"dots": "50"},
                             files={"picture": ("a.jpg", b"x", "image/jpeg")}), 400, "photo",
                 "no photo")
    assert_error(client.post("/api/puzzle", data={"dots": "50"}), 400, "photo", "multipart")
    assert_error(client.post("/api/puzzle", json={"photo": "x"}), 400, "photo", "multipart")
    assert_error(client.post("/api/puzzle", content=b"--x\r\nbroken",
                             headers={"content-type": "multipart/form-data; boundary=x"}),
                 400, "photo")
    assert_error(post(client, "/api/puzzle?format=docx", photos / "chelsea.jpg"), 400, "format")
    assert_error(post(client, "/api/puzzle?format=png&page=3", photos / "chelsea.jpg"), 400,
                 "page")
    assert_error(client.get("/api/puzzle"), 405)
    assert_error(client.get("/nothing-here"), 404)
    assert client.get("/healthz").text == "ok"


def test_upload_over_the_cap_is_refused(client):
    big = b"\xff\xd8" + b"\0" * (25 * 1024 * 1024)
    r = client.post("/api/puzzle", files={"photo": ("huge.jpg", big, "image/jpeg")})
    assert_error(r, 413, "photo", "25 MB")
    assert client.get("/healthz").text == "ok"


def test_upload_is_counted_while_it_streams(tmp_path):
    """413 as soon as the count passes the cap: the rest of the body is never read."""
    import asyncio
    chunks = [b'--b\r\nContent-Disposition: form-data; name="photo"; filename="a.jpg"\r\n\r\n']
    chunks += [b"\0" * 65536] * 100
    read = []

    class Request:
        headers = {"content-type": "multipart/form-data; boundary=b"}

        async def stream(self):
            for c in chunks:
                read.append(len(c))
                yield c

    with pytest.raises(UploadError) as e:
        asyncio.run(read_form(Request(), tmp_path, max_bytes=1_000_000))
    assert e.value.status == 413
    assert sum(read) < 1_100_000 and len(read) < len(chunks)


# -- the pool: busy, time limit, lost workers ------------------------------------------------

def test_busy_pool_answers_503_with_retry_after(client, photos):
    pool = client.app.state.pool
    tickets = [pool.admit() for _ in range(pool.size + pool.queue)]
    try:
        r = post(client, "/api/puzzle", photos / "chelsea.jpg")
        assert_error(r, 503, None, "busy")
        assert int(r.headers["retry-after"]) >= 1
        with pytest.raises(Busy):
            pool.admit()
    finally:
        for t in tickets:
            t.release()
    assert post(client, "/api/puzzle", photos / "chelsea.jpg").status_code == 200


def test_time_limit_stops_and_replaces_the_worker(client, photos):
    pool = client.app.state.pool
    before, replaced, limit = set(pool.pids), pool.replaced, pool.timeout
    pool.timeout = 0.05
    try:            # options no request made before: the work is not in the server's store
        r = post(client, "/api/puzzle", photos / "chelsea.jpg", {"seed": "77"})
    finally:
        pool.timeout = limit
    assert_error(r, 503, None, "longer than")
    assert pool.replaced == replaced + 1 and len(set(pool.pids) - before) == 1
    assert post(client, "/api/puzzle", photos / "chelsea.jpg").status_code == 200


def test_pool_replaces_a_worker_that_dies():
    import asyncio

    async def go():
        # a new worker may first import the engine (seconds, on a loaded machine): the
        # limit is short only for the job meant to overrun it
        pool = Pool(workers=1, queue=0, timeout=120, warm=False)
        await pool.start()
        try:
            pid = pool.pids[0]
            with pytest.raises(WorkerLost):
                await pool.run("crash")
            assert pool.pids[0] != pid
            assert await pool.run("sleep", 0) == 0
            pool.timeout = 1.0
            with pytest.raises(Timeout):
                await pool.run("sleep", 5)
            pool.timeout = 120
            assert await pool.run("sleep", 0) == 0
            assert pool.replaced == 2

            async def left():
                return True
            with pytest.raises(ClientGone):          # the client left while it waited
                await pool.run("crash", gone=left)
            assert await pool.run("sleep", 0) == 0 and pool.replaced == 2
            pool.timeout = 2.0                       # the wait for a worker is bounded too
            waits = await asyncio.gather(*(pool.run("sleep", 1.2) for _ in range(3)),
                                         return_exceptions=True)
            assert waits[:2] == [1.2, 1.2] and isinstance(waits[2], Busy), waits
        finally:
            await pool.close()
    asyncio.run(go())


# -- the server's surroundings ---------------------------------------------------------------

def test_one_log_line_per_request(client, caplog):
    with caplog.at_level(logging.INFO, logger="dotpuzzle.web"):
        client.get("/healthz")
        client.get("/nothing")
    lines = [json.loads(r.getMessage()) for r in caplog.records if r.name == "dotpuzzle.web"]
    assert [(x["method"], x["path"], x["status"]) for x in lines] == \
        [("GET", "/healthz", 200), ("GET", "/nothing", 404)]
    assert lines[0]["size"] == 2 and lines[0]["seconds"] >= 0


def test_loopback_answers_only_its_own_names(tmp_path):
    app = create_app(workers=1, tmp_root=str(tmp_path), warm=False,
                     allowed_hosts=["127.0.0.1", "localhost"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with TestClient(app, base_url="http://localhost:8000") as c:
            assert c.get("/healthz").status_code == 200
            assert_error(c.get("/healthz", headers={"host": "evil.example:8000"}), 400)


def test_serve_warns_off_loopback(monkeypatch, capsys):
    import uvicorn
    from dotpuzzle.web import server
    ran = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: ran.append(kw))
    monkeypatch.setattr(server, "_check_port", lambda host, port: None)
    assert server.serve("127.0.0.1", 8123, workers=1) == 0
    assert "warning" not in capsys.readouterr().err
    assert server.serve("0.0.0.0", 8123, workers=1) == 0
    err = capsys.readouterr().err
    assert [line for line in err.splitlines() if "warning" in line] == \
        ["dotpuzzle: warning: serving on 0.0.0.0:8123 to the network; the page has no login, "
         "so anyone who can reach it can use it"]
    assert [kw["host"] for kw in ran] == ["127.0.0.1", "0.0.0.0"]


def test_serve_command(monkeypatch, capsys):
    """``dotpuzzle serve`` passes its options on; without its parts, one line and status 2."""
    import dotpuzzle.web as web
    calls = []
    monkeypatch.setattr(web, "serve", lambda *a, **k: calls.append((a, k)) or 0)
    assert cli(["serve", "--host", "0.0.0.0", "--port", "8123", "--workers", "2",
                "--work-size", "512", "--set", "alpha=5"]) == 0
    assert calls == [(("0.0.0.0", 8123, 2), {"work_size": 512, "sets": ("alpha=5",), "paper": False,
                                             "subject_model": None})]
    assert cli(["serve", "--subject-model", "u2netp"]) == 0
    assert calls[-1][1]["subject_model"] == "u2netp"
    monkeypatch.setattr(web, "missing", lambda: ["starlette"])
    assert cli(["serve"]) == 2
    assert capsys.readouterr().err == \
        "dotpuzzle: this installation lacks the web page's parts: install dotpuzzle again " \
        "(pip install dotpuzzle, or pip install . in its folder)\n"


@pytest.mark.parametrize("argv,words", [
    (["--workers", "9"], "--workers 9: must lie in 1..4"),
    (["--set", "alpha=x"], "--set alpha=x: "),
    (["--port", "0"], "--port: "),
])
def test_serve_refuses_bad_options(capsys, argv, words):
    assert cli(["serve", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dotpuzzle: ") and words in err and err.count("\n") == 1, err



# -- hostile clients: slow bodies, other sites, uploads left half-way -------------------------

def _multipart(photo_bytes, name="a.jpg", boundary="b0undary"):
    head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; "
            f"filename=\"{name}\"\r\nContent-Type: image/jpeg\r\n\r\n").encode()
    return head + photo_bytes + f"\r\n--{boundary}--\r\n".encode(), boundary


def _request_head(port, path, length, boundary, extra=""):
    return (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: {length}\r\n"
            f"Content-Type: multipart/form-data; boundary={boundary}\r\n{extra}\r\n").encode()


def _answer(sock, seconds=60):
    """Status and JSON body of a raw socket's HTTP answer (its Content-Length read)."""
    sock.settimeout(seconds)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        assert chunk, f"the connection closed without an answer: {data!r}"
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = int(re.search(rb"(?i)content-length: *(\d+)", head).group(1))
    while len(body) < length:
        body += sock.recv(65536)
    return int(head.split()[1]), json.loads(body)


@pytest.fixture
def live(tmp_path):
    """A real server on loopback (uvicorn in a thread): one worker, no queue, bodies limited
    to 4 s."""
    import socket
    import threading
    import time
    import uvicorn
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    app = create_app(workers=1, queue=0, work_size=64, tmp_root=str(tmp_path), warm=False,
                     body_seconds=4)
    srv = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    th = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    th.start()
    t0 = time.time()
    while not srv.started:
        assert th.is_alive() and time.time() - t0 < 90, "the server did not start"
        time.sleep(0.05)
    yield app, sock.getsockname()[1]
    srv.should_exit = True
    th.join(30)
    sock.close()


def test_slow_uploads_hold_no_worker_and_are_cut_at_the_time_limit(live, photos):
    """Three clients trickling a valid upload a byte at a time (more than workers + queue)
    leave the pool free: a normal request is served meanwhile; each slow body is refused
    (408, JSON) at its time limit."""
    import contextlib
    import socket
    import threading
    import time
    import httpx
    app, port = live
    pool, ran = app.state.pool, []
    real_run = pool.run

    async def quick(name, *args, **kw):       # a worker's real job, without the engine's
        ran.append(name)                      # first compile (a minute on a loaded machine)
        slept = await real_run("sleep", 0)    # what work.made gives, its JSON this one
        return {"pdf": b"", "json": {"job": name, "slept": slept}, "summary": {}, "pages": {},
                "puzzle": b"", "subject": None}
    pool.run = quick
    body, boundary = _multipart((photos / "chelsea.jpg").read_bytes())
    slow = []
    for _ in range(3):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(_request_head(port, "/api/puzzle", len(body), boundary) + body[:200])
        slow.append(s)
    stop = threading.Event()

    def trickle():
        for i in range(200, len(body)):
            if stop.wait(0.05):
                return
            for s in slow:
                try:
                    s.send(body[i:i + 1])
                except OSError:
                    pass
    th = threading.Thread(target=trickle, daemon=True)
    th.start()
    time.sleep(0.5)                              # the slow requests have reached the app
    t0 = time.time()
    try:
        r = httpx.post(f"http://127.0.0.1:{port}/api/puzzle?format=json", timeout=120,
                       files={"photo": ("chelsea.jpg", (photos / "chelsea.jpg").read_bytes(),
                                        "image/jpeg")}, data={"dots": "20"})
        assert r.status_code == 200, r.text
        assert r.json() == {"job": "made", "slept": 0} and ran == ["made"]
        answers = [_answer(s) for s in slow]
        for s in slow:                          # and the connection closed: not read on
            with contextlib.suppress(ConnectionResetError):
                assert s.recv(65536) == b""
    finally:
        stop.set()
        th.join(5)
        for s in slow:
            s.close()
    assert all(status == 408 for status, _ in answers), answers
    assert all("longer than 4 s" in body["error"] and body["field"] == "photo"
               for _, body in answers)
    assert time.time() - t0 < 60 and app.state.reading == 0
    assert list(Path(app.state.tmp_root).iterdir()) == []


def test_a_client_that_leaves_mid_upload_is_one_log_line(live, photos, caplog, monkeypatch):
    import socket
    import time
    app, port = live
    weblog = logging.getLogger("dotpuzzle.web")     # as create_app leaves it (serve's own
    monkeypatch.setattr(weblog, "handlers", [])       # handler, from a test before, aside)
    monkeypatch.setattr(weblog, "propagate", True)
    body, boundary = _multipart((photos / "chelsea.jpg").read_bytes())
    with caplog.at_level(logging.INFO, logger="dotpuzzle.web"):
        with socket.create_connection(("127.0.0.1", port)) as s:
            s.sendall(_request_head(port, "/api/puzzle", len(body), boundary) +
                      body[:len(body) // 2])
            time.sleep(0.3)
        t0 = time.time()
        while time.time() - t0 < 30 and not any(r.name == "dotpuzzle.web"
                                                for r in caplog.records):
            time.sleep(0.05)
    records = [r for r in caplog.records if r.name == "dotpuzzle.web"]
    assert [r.levelno for r in records] == [logging.INFO], [r.getMessage() for r in records]
    assert records[0].exc_info is None and "\n" not in records[0].getMessage()
    line = json.loads(records[0].getMessage())
    assert line["path"] == "/api/puzzle" and line["status"] == 499
    assert list(Path(app.state.tmp_root).iterdir()) == []


def test_bodies_read_at_once_are_bounded(client, photos):
    from dotpuzzle.web.answers import MAX_READING
    st = client.app.state
    st.reading += MAX_READING
    try:
        r = post(client, "/api/puzzle", photos / "chelsea.jpg")
        assert_error(r, 503, None, "too many uploads")
        assert r.headers["retry-after"] == "5"
        assert_error(client.post("/api/book", files={"photo": ("a.jpg", b"x")}), 503)
    finally:
        st.reading -= MAX_READING
    assert st.reading == 0 and client.app.state.pool._admitted == 0


def test_requests_from_another_site_are_refused(client, photos):
    evil = {"origin": "http://evil.example"}
    r = post(client, "/api/puzzle", photos / "chelsea.jpg", {"dots": "20"}, headers=evil)
    assert_error(r, 403, None, "another web site")
    for origin in ("null", "http://testserver:8080", "https://testserver", "http://[::1"):
        assert_error(client.post("/api/preview", headers={"origin": origin}), 403)
    assert_error(client.get("/api/options", headers=evil), 403)
    # the page's own origin, and none at all (curl, scripts): served
    own = {"origin": "http://testserver"}
    assert_error(client.post("/api/puzzle?format=docx", headers=own, files={
        "photo": ("a.jpg", b"x", "image/jpeg")}), 400, "format")
    assert client.get("/api/options", headers={"origin": "http://TESTSERVER:80"}).status_code \
        == 200
    assert client.get("/api/options").status_code == 200


def test_a_bad_mask_is_named_by_its_own_name(client, photos, tmp_root):
    files = {"photo": ("chelsea.jpg", (photos / "chelsea.jpg").read_bytes(), "image/jpeg"),
             "mask": ("rosie-mask.png", b"this is no picture", "image/png")}
    for path in ("/api/puzzle", "/api/preview"):
        r = client.post(path, files=files, data={"subject": "mask", "dots": "20"})
        assert_error(r, 400, "mask", "rosie-mask.png")
        text = r.json()["error"]
        assert str(tmp_root) not in text and "upload-" not in text and "Error)" not in text, text
        assert text.startswith("mask rosie-mask.png: not a picture that can be read")


def test_serve_stopped_by_ctrl_c_leaves_nothing_in_tmpdir(tmp_path):
    """``dotpuzzle serve`` until Ctrl-C: its request folder and the fork server's socket
    folder (``pymp-*``) are gone from TMPDIR afterwards."""
    import os
    import signal
    import socket
    import subprocess
    import sys
    import time
    import httpx
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = subprocess.Popen([sys.executable, "-c", "from dotpuzzle.cli.main import entry; entry()",
                          "serve", "--port", str(port), "--workers", "1"],
                         env=dict(os.environ, TMPDIR=str(tmp)), stderr=subprocess.PIPE,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0, up = time.time(), False
        while not up and time.time() - t0 < 120 and p.poll() is None:
            try:
                up = httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=2).text == "ok"
            except httpx.HTTPError:
                time.sleep(0.2)
        assert up, "the server did not start"
        assert any(f.name.startswith("pymp-") for f in tmp.iterdir())     # the fork server's
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert b"Traceback" not in err
    assert list(tmp.iterdir()) == []


def test_serve_binds_loopback_unless_told(monkeypatch):
    import inspect
    import dotpuzzle.web as web
    from dotpuzzle.web import server
    calls = []
    monkeypatch.setattr(web, "serve", lambda *a, **k: calls.append(a) or 0)
    assert cli(["serve"]) == 0
    assert calls[0][:2] == ("127.0.0.1", 8000)
    assert inspect.signature(server.serve).parameters["host"].default == "127.0.0.1"
