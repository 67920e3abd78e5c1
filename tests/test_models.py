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
    assert zoo.available() == ["u2netp-d3"]               # nothing downloaded yet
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


def test_hash_mismatch_is_refused_and_not_kept(tiny, monkeypatch):
    entry, cache, hits = tiny
    monkeypatch.setitem(zoo.KNOWN, "tiny", zoo.Published("tiny", "tiny.onnx", entry.bytes,
                                                         "0" * 64, 320))
    with pytest.raises(UsageError, match="does not have the published sha256") as e:
        zoo.resolve_model("tiny")
    assert e.value.param == "subject_model" and hits == ["/models/tiny.onnx"]
    assert not cache.exists() or list(cache.iterdir()) == []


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
    assert "isnet-general-use, u2netp, u2netp-d3" in e.value.message


def test_the_table_is_the_published_one():
    # the shipped file is what the table says; the official files as rembg publishes them
    shipped = zoo.shipped_model()
    assert zoo.file_sha256(shipped.path) == zoo.SHIPPED.sha256 == shipped.sha256
    assert zoo.KNOWN["u2netp"].sha256.startswith("309c8469") and zoo.KNOWN["u2netp"].size == 320
    isnet = zoo.KNOWN["isnet-general-use"]
    assert (isnet.size, isnet.mean, isnet.std) == (1024, (0.5,) * 3, (1.0,) * 3)
    assert zoo.resolve_model(None) == zoo.resolve_model("") == zoo.resolve_model("u2netp-d3") \
        == shipped
    assert zoo.model_identity(None) is None and zoo.model_identity(shipped.path) is None
    assert zoo.model_identity("u2netp") == ("u2netp", zoo.KNOWN["u2netp"].sha256)


def test_onnx_file_is_checked(tmp_path):
    copy = tmp_path / "mine.onnx"
    shutil.copy(zoo.shipped_model().path, copy)
    m = zoo.resolve_model(str(copy))
    # known by its sha256: the shipped model's name, its input side read from the file
    assert (m.name, m.size, m.mean) == ("u2netp-d3", 320, zoo.IMAGENET_MEAN)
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
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(UsageError, match="not an ONNX model") as e:
        zoo.resolve_model(str(bad))
    assert e.value.param == "subject_model" and "\n" not in str(e.value)
    with pytest.raises(UsageError, match="no such file"):
        zoo.resolve_model(str(tmp_path / "none.onnx"))
