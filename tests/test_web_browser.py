"""The page in a real browser: headless Chromium (Debian's chromium and chromium-driver)
driven by Selenium against the server on loopback. It uploads a photo, drags a box around the
subject (the found subject's outline gives way to it), changes the difficulty, waits for the
preview, opens it large, downloads the PDF and compares it with the API's bytes for the same
fields, and saves a screenshot (to $DOTPUZZLE_WEB_SCREENSHOT when set: that is how
docs/gallery/web.png is made); then a file the server refuses leaves the photo as it was.
Skipped, with the reason, only when no Chromium is installed.
"""
from __future__ import annotations

import os
import shutil
import socket
import threading
import time
import warnings
from pathlib import Path

import pytest

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))
                 if p), None)
DRIVER = shutil.which("chromedriver")

if not (CHROMIUM and DRIVER):
    _why = ("no Chromium installed (apt-get install chromium chromium-driver): "
            f"chromium={CHROMIUM}, chromedriver={DRIVER}")
    warnings.warn(f"test_web_browser skipped: {_why}")
    pytest.skip(_why, allow_module_level=True)

import httpx                                             # noqa: E402
import uvicorn                                           # noqa: E402
from selenium import webdriver                           # noqa: E402
from selenium.webdriver.chrome.service import Service    # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By              # noqa: E402
from selenium.webdriver.common.keys import Keys          # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

from dotpuzzle.web import create_app                     # noqa: E402

WAIT = 90          # seconds: a loaded CI machine, the workers' first run


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = _free_port()
    app = create_app(workers=1, work_size=256, tmp_root=str(tmp_path_factory.mktemp("req")))
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                        access_log=False))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    t0 = time.time()
    while not srv.started:
        assert th.is_alive() and time.time() - t0 < WAIT, "the server did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    th.join(30)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    downloads = tmp_path_factory.mktemp("downloads")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                 "--window-size=1280,1700",
                 f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}"):
        opts.add_argument(flag)
    opts.add_experimental_option("prefs", {"download.default_directory": str(downloads),
                                           "download.prompt_for_download": False})
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    os.environ.setdefault("SE_OFFLINE", "true")          # never look for a driver online
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.execute_cdp_cmd("Browser.setDownloadBehavior",
                           {"behavior": "allow", "downloadPath": str(downloads)})
    driver.downloads = downloads
    yield driver
    driver.quit()


def _dots(driver):
    return driver.execute_script(
        "const i = document.getElementById('pv-worksheet');"
        "return (i.hidden || document.getElementById('previews').getAttribute('aria-busy')"
        " === 'true') ? null : parseInt(i.dataset.dots || '0', 10);")


def test_photo_to_pdf_in_a_browser(server, browser, tmp_path):
    d = browser
    d.get(server + "/")
    assert "dotpuzzle" in d.title
    photo = tmp_path / "chelsea.jpg"
    shutil.copy(SAMPLES / "chelsea.jpg", photo)
    d.find_element(By.ID, "photo").send_keys(str(photo))
    first = WebDriverWait(d, WAIT).until(_dots)
    assert 20 <= first <= 40                           # classroom's default: easy
    # the subject found is outlined on the photo, around the cat
    outline = d.execute_script(
        "const f = document.getElementById('found'); return f.hasAttribute('hidden') ? null :"
        " [f.getAttribute('d'), f.getBBox().x, f.getBBox().y, f.getBBox().width,"
        " f.getBBox().height];")
    assert outline and outline[0].startswith("M"), outline
    _, fx, fy, fw, fh = outline
    assert 0 <= fx and fx + fw <= 451 and 0 <= fy and fy + fh <= 300 and 50 < fw < 400
    assert d.find_element(By.ID, "legend-found").is_displayed()

    # drag a box around the cat's head: it becomes the subject field
    svg = d.find_element(By.ID, "overlay")
    w, h = svg.size["width"], svg.size["height"]
    ActionChains(d).move_to_element_with_offset(svg, int(-w * 0.42), int(-h * 0.45)) \
        .click_and_hold().move_by_offset(int(w * 0.8), int(h * 0.9)).release().perform()
    box = d.find_element(By.ID, "box-field").get_attribute("value")
    x0, y0, x1, y1 = map(float, box.split(","))
    assert 0 <= x0 < x1 <= 450 and 0 <= y0 < y1 <= 299 and x1 - x0 > 150
    assert d.find_element(By.ID, "subject-mode").get_attribute("value") == "box"
    assert d.find_element(By.ID, "box").is_displayed()
    assert d.execute_script("return document.getElementById('found').hasAttribute('hidden');")
    assert not d.find_element(By.ID, "legend-found").is_displayed()

    Select(d.find_element(By.ID, "difficulty")).select_by_value("medium")
    dots = WebDriverWait(d, WAIT).until(lambda d: (n := _dots(d)) and n >= 50 and n)
    assert 50 <= dots <= 100
    fields = d.execute_script("return fields();")
    assert fields == {"difficulty": "medium", "subject": box}

    # a click on the preview opens the page large: the worksheet at 200 dpi, every number
    d.find_element(By.ID, "open-worksheet").click()
    large = WebDriverWait(d, WAIT).until(lambda d: d.execute_script(
        "const i = document.getElementById('large-img');"
        "return document.getElementById('large').open && i.dataset.dpi === '200' && i.complete"
        " ? [i.naturalWidth, i.getBoundingClientRect().width] : null;"))
    assert large[0] >= 1600 and large[1] >= 1000, large   # A4 at 200 dpi, shown 1000 px wide
    d.switch_to.active_element.send_keys(Keys.ESCAPE)
    WebDriverWait(d, 10).until(lambda d: not d.execute_script(
        "return document.getElementById('large').open;"))

    assert d.switch_to.active_element.get_attribute("id") == "open-worksheet"  # focus back
    d.execute_script("document.activeElement.blur();")
    shot = Path(os.environ.get("DOTPUZZLE_WEB_SCREENSHOT") or tmp_path / "web.png")
    d.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000

    d.find_element(By.ID, "download").click()
    pdf = d.downloads / "chelsea.pdf"
    WebDriverWait(d, WAIT).until(lambda _: pdf.exists() and not
                                 list(d.downloads.glob("*.crdownload")))
    api = httpx.post(server + "/api/puzzle", data=fields, timeout=WAIT,
                     files={"photo": ("chelsea.jpg", photo.read_bytes(), "image/jpeg")})
    assert api.status_code == 200
    assert pdf.read_bytes() == api.content

    severe = [e for e in d.get_log("browser") if e["level"] == "SEVERE"]
    assert not severe, severe                         # no script error, nothing refused by CSP

    # a bad value is said next to its field, in words
    Select(d.find_element(By.ID, "difficulty")).select_by_value("dots")
    dots_box = d.find_element(By.ID, "dots")
    dots_box.clear()
    dots_box.send_keys("5\t")
    err = WebDriverWait(d, WAIT).until(
        lambda d: d.find_element(By.ID, "err-dots").text or None)
    assert err == "dots 5: must lie in 10..2000"
    assert dots_box.get_attribute("aria-invalid") == "true"

    # a title the page's font cannot print is refused next to the title field
    Select(d.find_element(By.ID, "difficulty")).select_by_value("medium")
    d.execute_script("const t = document.getElementById('title'); t.value = 'Our cat \U0001F431';"
                     "t.dispatchEvent(new Event('change'));")
    err = WebDriverWait(d, WAIT).until(
        lambda d: d.find_element(By.ID, "err-title").text or None)
    assert "cannot print" in err and "U+1F431" in err, err
    d.execute_script("const t = document.getElementById('title'); t.value = '';"
                     "t.dispatchEvent(new Event('change'));")
    WebDriverWait(d, WAIT).until(lambda d: _dots(d) and d.execute_script(
        "return !document.getElementById('download').disabled;"))

    # a file the server cannot use leaves the photo, its marks and previews as they were
    before = d.execute_script(
        "return [document.getElementById('shown').src, document.getElementById('box-field').value,"
        " document.getElementById('pv-worksheet').src];")
    bad = tmp_path / "notes.jpg"
    bad.write_bytes(b"this is not a photo")
    cut = tmp_path / "cut.jpg"                         # the browser shows a part, the server
    cut.write_bytes(photo.read_bytes()[:3000])         # refuses it: the photo is put back
    for f, words in ((bad, "notes.jpg: not an image file dotpuzzle can read"),
                     (cut, "cut.jpg: ")):
        d.execute_script("document.getElementById('err-photo').textContent = '';")
        d.find_element(By.ID, "photo").send_keys(str(f))
        err = WebDriverWait(d, WAIT).until(
            lambda d: d.find_element(By.ID, "err-photo").text or None)
        assert err.startswith(words), err
        WebDriverWait(d, WAIT).until(lambda d: d.execute_script(
            "const i = document.getElementById('shown'); return i.complete;"))
        after = d.execute_script(
            "const i = document.getElementById('shown'); return [i.src,"
            " document.getElementById('box-field').value,"
            " document.getElementById('pv-worksheet').src, i.naturalWidth === 451];")
        assert after == before + [True]               # no broken image, the same photo
        assert not d.find_element(By.ID, "download").get_attribute("disabled")

    d.set_window_size(390, 844)                       # a phone's width: nothing runs off it
    wide = d.execute_script("return document.documentElement.scrollWidth;")
    assert wide <= d.execute_script("return window.innerWidth;")
