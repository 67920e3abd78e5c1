"""--subject-model: known models downloaded once from (loopback) servers into a cache and
checked against their sha256, ONNX files checked, the option carried through CLI and batch."""
import hashlib
import http.server
import json
import shutil
import socket
import threading

import pytest

from dotpuzzle.cli.main import main
from dotpuzzle.errors import UsageError
from dotpuzzle.subject import zoo

from conftest import SAMPLES

PAYLOAD = b"not really a model, but bytes with a known sha256\n" * 200


class _Files(http.server.SimpleHTTPRequestHandler):
    hits: list

    def do_GET(self):
        self.hits.append(self.path)
        if self.path.endswith("/cut.onnx"):         # the connection lost half-way
            self.send_response(200)
            self.send_header("Content-Length", str(len(PAYLOAD)))
            self.end_headers()
            self.wfile.write(PAYLOAD[:len(PAYLOAD) // 2])
            self.wfile.flush()
            self.close_connection = True
            return
        super().do_GET()

    def log_message(self, *a):       # quiet
        pass


@pytest.fixture
def server(tmp_path):
    """A loopback HTTP server of the folder ``served`` (its hits counted), and the base URL."""
    root = tmp_path / "served"
    root.mkdir()
    hits = []
    handler = type("H", (_Files,), {"hits": hits})
    httpd = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), lambda *a, **k: handler(*a, directory=str(root), **k))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield root, f"http://127.0.0.1:{httpd.server_address[1]}/models", hits
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture
def tiny(monkeypatch, tmp_path, server):
    """A known model ``tiny`` of PAYLOAD's bytes, served; the cache a temporary folder."""
    root, url, hits = server
    (root / "models").mkdir()
    (root / "models" / "tiny.onnx").write_bytes(PAYLOAD)
    entry = zoo.Published("tiny", "tiny.onnx", len(PAYLOAD),
                          hashlib.sha256(PAYLOAD).hexdigest(), 320)
    monkeypatch.setitem(zoo.KNOWN, "tiny", entry)
    cache = tmp_path / "cache"
    monkeypatch.setenv("DOTPUZZLE_MODELS_DIR", str(cache))
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", url)
    zoo._cached.cache_clear()
    yield entry, cache, hits
    zoo._cached.cache_clear()


def _closed_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_known_model_is_downloaded_once_into_the_cache(tiny):
    entry, cache, hits = tiny
    assert zoo.available() == ["u2netp"]               # nothing downloaded yet
    m = zoo.resolve_model("tiny")
    assert hits == ["/models/tiny.onnx"]
    assert m.name == "tiny" and m.sha256 == entry.sha256 and m.size == 320
    assert open(m.path, "rb").read() == PAYLOAD and m.path == str(cache / "tiny.onnx")
    assert sorted(p.name for p in cache.iterdir()) == ["tiny.onnx"]
    zoo._cached.cache_clear()                               # as a new process would find it
    assert zoo.resolve_model("tiny") == m and len(hits) == 1
    assert "tiny" in zoo.available()
    assert zoo.resolve_model("tiny", download=False) == m   # the web's way: no download


def test_not_downloaded_and_no_download_allowed(tiny):
    with pytest.raises(UsageError, match="not downloaded on this machine") as e:
        zoo.resolve_model("tiny", download=False)
    assert e.value.param == "subject_model" and tiny[2] == []


def test_no_download_allowed_refuses_a_corrupt_file(tiny):
    entry, cache, hits = tiny
    cache.mkdir()
    (cache / "tiny.onnx").write_bytes(PAYLOAD[:-1] + b"?")
    with pytest.raises(UsageError, match="not downloaded on this machine"):
        zoo.resolve_model("tiny", download=False)
    assert hits == []


def test_hash_mismatch_is_refused_and_not_kept(tiny, monkeypatch):
    entry, cache, hits = tiny
    monkeypatch.setitem(zoo.KNOWN, "tiny", zoo.Published("tiny", "tiny.onnx", entry.bytes,
                                                         "0" * 64, 320))
    with pytest.raises(UsageError, match="does not have the published sha256") as e:
        zoo.resolve_model("tiny")
    assert e.value.param == "subject_model" and hits == ["/models/tiny.onnx"]
    assert not cache.exists() or list(cache.iterdir()) == []


def test_a_download_cut_short_is_refused_and_not_kept(tiny, monkeypatch):
    entry, cache, hits = tiny
    monkeypatch.setitem(zoo.KNOWN, "cut", zoo.Published("cut", "cut.onnx", entry.bytes,
                                                        entry.sha256, 320))
    with pytest.raises(UsageError, match="could not be .* connection was lost during the"):
        zoo.resolve_model("cut")
    assert hits == ["/models/cut.onnx"] and (not cache.exists() or not any(cache.iterdir()))


def test_a_cache_that_cannot_be_written_is_said(tiny, monkeypatch, tmp_path):
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("DOTPUZZLE_MODELS_DIR", str(tmp_path / "file" / "models"))
    with pytest.raises(UsageError, match="cannot write into .*DOTPUZZLE_MODELS_DIR"):
        zoo.resolve_model("tiny")


def test_a_corrupt_cached_file_is_fetched_again(tiny):
    entry, cache, hits = tiny
    cache.mkdir()
    (cache / "tiny.onnx").write_bytes(PAYLOAD[:-1] + b"?")
    assert open(zoo.resolve_model("tiny").path, "rb").read() == PAYLOAD and len(hits) == 1


def test_server_down_or_missing_file_is_one_line(tiny, monkeypatch):
    served = zoo.models_url()
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", f"http://127.0.0.1:{_closed_port()}/m")
    with pytest.raises(UsageError, match="could not be downloaded") as e:
        zoo.resolve_model("tiny")
    msg = str(e.value)
    assert "\n" not in msg and "cannot connect" in msg and "shipped model needs no download" \
        in msg
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", served)
    monkeypatch.setitem(zoo.KNOWN, "gone", zoo.Published("gone", "gone.onnx", 1, "0" * 64, 320))
    with pytest.raises(UsageError, match=r"could not be downloaded .*HTTP 404"):
        zoo.resolve_model("gone")


def test_unknown_name_names_the_known():
    with pytest.raises(UsageError) as e:
        zoo.check_model("u2net-large")
    assert e.value.param == "subject_model"
    assert "isnet-general-use, u2net, u2netp" in e.value.message


def test_the_table_is_the_published_one():
    # the shipped file is what the table says; the official files as rembg publishes them
    shipped = zoo.shipped_model()
    assert zoo.file_sha256(shipped.path) == zoo.SHIPPED.sha256 == shipped.sha256
    assert zoo.KNOWN["u2netp"].sha256.startswith("309c8469") and zoo.KNOWN["u2netp"].size == 320
    isnet = zoo.KNOWN["isnet-general-use"]
    assert (isnet.size, isnet.mean, isnet.std) == (1024, (0.5,) * 3, (1.0,) * 3)
    assert zoo.resolve_model(None) == zoo.resolve_model("") == zoo.resolve_model("u2netp") \
        == shipped
    assert zoo.model_identity(None) is None and zoo.model_identity(shipped.path) is None
    assert zoo.model_identity("u2netp") is None            # the shipped one, by its name
    assert zoo.model_identity("u2net") == zoo.model_identity(" U2Net ") == \
        ("u2net", zoo.KNOWN["u2net"].sha256)


def test_onnx_file_is_checked(tmp_path):
    copy = tmp_path / "mine.onnx"
    shutil.copy(zoo.shipped_model().path, copy)
    m = zoo.resolve_model(str(copy))
    # known by its sha256: the shipped model's name, its input side read from the file
    assert (m.name, m.size, m.mean) == ("u2netp", 320, zoo.IMAGENET_MEAN)
    (tmp_path / "mine.json").write_text(json.dumps({"mean": [0.5, 0.5, 0.5], "std": [1, 1, 1]}))
    zoo._file_model.cache_clear()
    m = zoo.resolve_model(str(copy))
    assert m.mean == (0.5,) * 3 and m.std == (1.0,) * 3
    (tmp_path / "mine.json").write_text(json.dumps({"size": 512}))
    zoo._file_model.cache_clear()
    with pytest.raises(UsageError, match="its input is 320x320"):
        zoo.resolve_model(str(copy))
    (tmp_path / "mine.json").write_text(json.dumps({"std": [0, 1, 1]}))
    zoo._file_model.cache_clear()
    with pytest.raises(UsageError, match="std must be above 0"):
        zoo.resolve_model(str(copy))
    # a link to the file: its .json is looked for beside the link first
    (tmp_path / "mine.json").unlink()
    (tmp_path / "links").mkdir()
    (tmp_path / "links" / "other.onnx").symlink_to(copy)
    (tmp_path / "links" / "other.json").write_text(json.dumps({"mean": [0.25, 0.25, 0.25]}))
    zoo._file_model.cache_clear()
    linked = zoo.resolve_model(str(tmp_path / "links" / "other.onnx"))
    assert linked.mean == (0.25,) * 3 and linked.name == "u2netp"      # known by its sha256
    # the link's .json wins over the one beside the file it resolves to
    (tmp_path / "mine.json").write_text(json.dumps({"mean": [0.75, 0.75, 0.75]}))
    zoo._file_model.cache_clear()
    assert zoo.resolve_model(str(tmp_path / "links" / "other.onnx")).mean == (0.25,) * 3
    (tmp_path / "links" / "other.json").unlink()
    zoo._file_model.cache_clear()
    assert zoo.resolve_model(str(tmp_path / "links" / "other.onnx")).mean == (0.75,) * 3
    (tmp_path / "mine.json").unlink()
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(UsageError, match="not an ONNX model") as e:
        zoo.resolve_model(str(bad))
    assert e.value.param == "subject_model" and "\n" not in str(e.value)
    with pytest.raises(UsageError, match="no such file"):
        zoo.resolve_model(str(tmp_path / "none.onnx"))


# -- the command line -------------------------------------------------------------------

def run(argv, capsys):
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


@pytest.fixture
def served(monkeypatch, tmp_path, server):
    """The shipped model's file served as the known model ``served``."""
    root, url, hits = server
    (root / "models").mkdir()
    shipped = zoo.shipped_model()
    shutil.copy(shipped.path, root / "models" / "served.onnx")
    monkeypatch.setitem(zoo.KNOWN, "served", zoo.Published(
        "served", "served.onnx", zoo.SHIPPED.bytes, zoo.SHIPPED.sha256, 320))
    monkeypatch.setenv("DOTPUZZLE_MODELS_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", url)
    zoo._cached.cache_clear()
    yield tmp_path / "cache", hits
    zoo._cached.cache_clear()


MAKE = ["make", SAMPLES / "chelsea.jpg", "--work-size", 256, "--dots", 30, "--seed", 2]


def test_make_with_a_downloaded_model_and_a_model_file(served, tmp_path, capsys):
    cache, hits = served
    out = tmp_path / "p.pdf"
    rc, err = run(MAKE + ["-o", out], capsys)
    assert rc == 0, err
    default = out.read_bytes()
    # the same model downloaded by name (from loopback): downloaded once, the same bytes
    rc, err = run(MAKE + ["-o", out, "--subject-model", "served", "--json", tmp_path / "j"],
                  capsys)
    assert rc == 0, err
    assert out.read_bytes() == default and hits == ["/models/served.onnx"]
    assert "downloading the model served" in err
    assert json.loads((tmp_path / "j").read_text())["subject"]["method"] == "model:served"
    rc, err = run(MAKE + ["-o", out, "--subject-model", "served"], capsys)
    assert rc == 0 and len(hits) == 1 and "downloading" not in err
    # the shipped file given as a file
    copy = tmp_path / "net.onnx"
    shutil.copy(zoo.shipped_model().path, copy)
    rc, err = run(MAKE + ["-o", out, "--subject-model", copy, "--json", tmp_path / "j"], capsys)
    assert rc == 0, err
    assert out.read_bytes() == default
    # known by its sha256
    assert json.loads((tmp_path / "j").read_text())["subject"]["method"] == "model:u2netp"


def _refused(argv, capsys, tmp_path, *words):
    out = tmp_path / "p.pdf"
    rc, err = run(argv + ["-o", out], capsys)
    assert rc == 2, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("dotpuzzle: --subject-model ") and "Traceback" not in err
    for w in words:
        assert w in last
    assert not out.exists()
    return err


def test_make_refuses_bad_models(served, tmp_path, capsys, monkeypatch):
    cache, hits = served
    _refused(MAKE + ["--subject-model", "u2net-huge"], capsys, tmp_path,
             "unknown model", "isnet-general-use, served, u2net, u2netp")
    notonnx = tmp_path / "notes.onnx"
    notonnx.write_text("hello")
    _refused(MAKE + ["--subject-model", notonnx], capsys, tmp_path, "not an ONNX model")
    assert hits == []
    monkeypatch.setitem(zoo.KNOWN, "served", zoo.Published(
        "served", "served.onnx", zoo.SHIPPED.bytes, "f" * 64, 320))
    _refused(MAKE + ["--subject-model", "served"], capsys, tmp_path,
             "does not have the published sha256", "not kept")
    assert hits == ["/models/served.onnx"] and not any(cache.glob("*"))
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", f"http://127.0.0.1:{_closed_port()}")
    _refused(MAKE + ["--subject-model", "served"], capsys, tmp_path,
             "could not be downloaded", "needs no download")


def test_all_needs_no_model_and_downloads_none(served, tmp_path, capsys, monkeypatch):
    from dotpuzzle import api
    cache, hits = served
    assert api.model_for("served", "all") is None and hits == []
    assert api.model_for("served", "10,10,50,50").name == "served" and len(hits) == 1
    with pytest.raises(UsageError):
        api.check_make_options(subject="all", subject_model="nope")


# -- batch ------------------------------------------------------------------------------

def test_manifest_column_and_fingerprint(served, tmp_path):
    from dotpuzzle.batch import Job, read_manifest
    cache, hits = served
    shutil.copy(zoo.shipped_model().path, tmp_path / "mine.onnx")
    other = tmp_path / "other.onnx"
    other.write_bytes(open(zoo.shipped_model().path, "rb").read())
    m = tmp_path / "m.csv"
    m.write_text("photo,subject_model\na.jpg,served\nb.jpg,mine.onnx\nc.jpg,\n")
    jobs = read_manifest(m, Job(photo=""))
    assert [j.subject_model for j in jobs] == ["served", str(tmp_path / "mine.onnx"), None]
    assert hits == []                                  # checked, not downloaded
    m.write_text("photo,subject_model\na.jpg,u2net-huge\nb.jpg,nothere.onnx\n")
    with pytest.raises(UsageError) as e:
        read_manifest(m, Job(photo=""))
    assert "row 2, subject_model: 'u2net-huge': unknown model" in e.value.message
    assert "row 3, subject_model" in e.value.message and "no such file" in e.value.message
    # the fingerprint holds the model by name and sha256: another model is made anew; the
    # shipped one, by name or as a file, is the default's
    base = Job(photo="a.jpg", name="a")
    keys = {Job(photo="a.jpg", name="a", subject_model=s).key()
            for s in ("served", "u2net", "isnet-general-use")}
    assert len(keys) == 3 and base.key() not in keys
    assert Job(photo="a.jpg", name="a", subject_model="u2netp").key() == base.key()
    assert Job(photo="a.jpg", name="a", subject_model=zoo.shipped_model()).key() == base.key()
    mine = zoo.SubjectModel("mine", str(tmp_path / "mine.onnx"), 320, (0.5,) * 3, (1.0,) * 3)
    assert Job(photo="a.jpg", name="a", subject_model=mine).key() != base.key()   # the web's
    assert Job(photo="a.jpg", name="a", subject_model=str(other)).key() == base.key()
    tweaked = tmp_path / "tweaked.onnx"
    data = bytearray(other.read_bytes())
    data[len(data) // 2] ^= 1                            # a weight's bit: still a model
    tweaked.write_bytes(bytes(data))
    assert Job(photo="a.jpg", name="a", subject_model=str(tweaked)).key() != base.key()


def test_batch_fetches_its_models_once_before_any_puzzle(served, tmp_path, monkeypatch):
    from dotpuzzle.batch import Job, make_batch
    from dotpuzzle.batch import run as batch_run
    cache, hits = served
    jobs = [Job(photo=str(SAMPLES / "chelsea.jpg"), name=n, subject_model="served", dots=30,
                work_size=256) for n in ("a", "b")]
    got = batch_run.fetch_models(jobs + [Job(photo="x.jpg", name="c", subject="all",
                                             subject_model="u2netp")])
    assert [m.name for m in got] == ["served"] and hits == ["/models/served.onnx"]
    # offline: the batch stops before any puzzle, as a usage error
    zoo._cached.cache_clear()
    monkeypatch.setenv("DOTPUZZLE_MODELS_DIR", str(tmp_path / "empty"))
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", f"http://127.0.0.1:{_closed_port()}")
    with pytest.raises(UsageError, match="could not be downloaded"):
        make_batch(jobs, tmp_path / "out")
    assert not list((tmp_path / "out").glob("*.pdf"))


# -- the web form -----------------------------------------------------------------------

def test_web_form_names_only_models_already_here(served):
    from dotpuzzle.web import options as opt
    cache, hits = served
    assert opt.parse({}).subject_model is None
    assert opt.parse({"subject_model": "u2netp"}).subject_model == "u2netp"
    for name in ("served", "u2net", "/etc/passwd", "x.onnx"):       # not here: no download
        with pytest.raises(UsageError, match="not a model on this server") as e:
            opt.parse({"subject_model": name})
        assert e.value.param == "subject_model"
    assert hits == []
    zoo.resolve_model("served")                       # as `serve --subject-model served` does
    assert opt.parse({"subject_model": "served"}).subject_model == "served"
    mine = zoo.shipped_model()
    assert opt.parse({}, model=mine).subject_model == mine
    kw = opt.make_kwargs(opt.parse({"subject_model": "served"}))
    assert kw["subject_model"].name == "served" and len(hits) == 1


def test_serve_with_a_model_lists_it_and_refuses_others(served, tmp_path):
    from starlette.testclient import TestClient
    from dotpuzzle.web import create_app
    cache, hits = served
    app = create_app(workers=1, warm=False, subject_model="served",      # downloaded here
                     tmp_root=str(tmp_path))
    assert hits == ["/models/served.onnx"] and app.state.subject_model.name == "served"
    with TestClient(app) as client:
        got = client.get("/api/options").json()
        assert got["subject_model"] == "served"
        assert got["subject_models"] == ["served", "u2netp"]
        r = client.post("/api/puzzle", files={"photo": ("cat.jpg", b"x" * 100, "image/jpeg")},
                        data={"subject_model": "isnet-general-use"})
    assert r.status_code == 400 and r.json()["field"] == "subject_model"
    assert "choose served, u2netp" in r.json()["error"] and len(hits) == 1


def test_a_downloaded_model_runs(served):
    # the file fetched from loopback is the model: onnxruntime runs it, a saliency map out
    import numpy as np
    import onnxruntime as ort
    m = zoo.resolve_model("served")
    sess = ort.InferenceSession(m.path, providers=["CPUExecutionProvider"])
    x = np.zeros((1, 3, m.size, m.size), np.float32)
    x[:, :, 100:220, 100:220] = 1.0
    out = sess.run(None, {sess.get_inputs()[0].name: x})[0]
    assert out.shape[-2:] == (m.size, m.size) and np.isfinite(out).all() and np.ptp(out) > 0


def test_batch_refuses_a_bad_model_before_any_work(served, tmp_path, capsys, monkeypatch):
    cache, hits = served
    out = tmp_path / "out"
    rc, err = run(["batch", SAMPLES / "chelsea.jpg", "-o", out, "--subject-model", "nope"],
                  capsys)
    assert rc == 2 and err.startswith("dotpuzzle: --subject-model nope: unknown model")
    monkeypatch.setenv("DOTPUZZLE_MODELS_URL", f"http://127.0.0.1:{_closed_port()}")
    rc, err = run(["batch", SAMPLES / "chelsea.jpg", "-o", out, "--subject-model", "served"],
                  capsys)
    assert rc == 2 and "could not be downloaded" in err.strip().splitlines()[-1]
    assert not list(out.glob("*.pdf")) and not (out / "report.json").exists()


def test_workers_warm_the_sessions_of_their_models(monkeypatch, tmp_path):
    # batch's and serve's workers call the subject stage's session(path) once as they start
    from dotpuzzle import api
    from dotpuzzle.batch import pool
    from dotpuzzle.subject import model as stage
    from dotpuzzle.web import work
    loaded = []
    monkeypatch.setattr(stage, "session", loaded.append)
    monkeypatch.setattr(pool, "_deaf", lambda: None)     # (this process keeps its Ctrl-C)
    mine = zoo.SubjectModel("mine", str(tmp_path / "mine.onnx"))
    pool.warm_worker((zoo.shipped_model(), mine))
    assert loaded == [zoo.shipped_model().path, mine.path]
    monkeypatch.setattr(api, "make", lambda *a, **k: (None, None))
    monkeypatch.setattr(work, "pdf_bytes", lambda pz: b"")
    monkeypatch.setattr(work, "png_bytes", lambda pz, dpi: b"")
    loaded.clear()
    work.warm_up((mine,))
    assert loaded == [zoo.shipped_model().path, mine.path]
