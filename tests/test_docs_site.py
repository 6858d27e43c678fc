"""The built site in a real browser: Debian's headless Chromium (driven by chromium-driver through
selenium) opens the landing page, an env page and the FMU page, every image on them loads and no
JavaScript error is logged, screenshots go to the test's temporary folder, and the search finds
"residual". Needs the site: `python3 dev.py docs --test` builds it and runs these (marker `docs`);
elsewhere (the default suite, CI) they skip."""
from __future__ import annotations

import functools
import http.server
import os
import shutil
import threading
from pathlib import Path

import pytest

SITE = os.environ.get("COBOT7_DOCS_SITE")
pytestmark = [pytest.mark.docs,
              pytest.mark.skipif(not SITE, reason="needs the built site: python3 dev.py docs --test")]

#: page -> the least number of images it shows (the landing page's GIF, the env's GIF; the FMU
#: page has none of its own, so it checks only that what it has loads)
PAGES = {"index.html": 1, "generated/envs/trackline-v0.html": 1, "fmu.html": 0}


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # the test's output is its assertions
        pass


@pytest.fixture(scope="module")
def site_url():
    root = Path(SITE)
    assert (root / "index.html").is_file(), f"{root} holds no built site"
    handler = functools.partial(_QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not (chromium and driver_path):
        pytest.fail("needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1280,900"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(executable_path=driver_path))
    yield driver
    driver.quit()


def _open(browser, url: str) -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get(url)
    WebDriverWait(browser, 30).until(lambda d: d.execute_script("return document.readyState") == "complete")
    WebDriverWait(browser, 30).until(
        lambda d: d.execute_script("return Array.from(document.images).every(i => i.complete)"))


def _js_errors(browser) -> list[str]:
    """The console's errors, less Chromium's own request for /favicon.ico (no page names one)."""
    return [e["message"] for e in browser.get_log("browser")
            if e["level"] == "SEVERE" and "/favicon.ico " not in e["message"]]


@pytest.mark.parametrize("page", sorted(PAGES))
def test_a_page_renders_with_every_image_loaded_and_no_javascript_error(browser, site_url, page, tmp_path):
    _open(browser, site_url + page)
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth, i.naturalHeight])")
    broken = [src for src, w, h in images if not (w > 0 and h > 0)]
    assert not broken, f"{page}: images that did not load: {broken}"
    assert len(images) >= PAGES[page], f"{page}: {len(images)} images"
    assert browser.find_element("css selector", "article h1").text.strip(), f"{page} has no title"
    assert not _js_errors(browser), page
    shot = tmp_path / (page.replace("/", "_") + ".png")
    assert browser.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
    if os.environ.get("COBOT7_DOCS_SHOTS"):  # to look at them: a folder to copy them into
        shutil.copy(shot, Path(os.environ["COBOT7_DOCS_SHOTS"]) / shot.name)


def test_the_env_page_shows_the_envs_own_animation(browser, site_url):
    _open(browser, site_url + "generated/envs/trackline-v0.html")
    srcs = browser.execute_script("return Array.from(document.images).map(i => i.currentSrc)")
    assert any(s.endswith("trackline-v0.gif") for s in srcs), srcs
    text = browser.find_element("css selector", "article").text
    for section in ("Action Space", "Observation Space", "Rewards", "Episode End", "Arguments", "Version History"):
        assert section in text, section


def test_search_finds_residual(browser, site_url, tmp_path):
    from selenium.webdriver.support.ui import WebDriverWait

    _open(browser, site_url + "search.html?q=residual")
    WebDriverWait(browser, 30).until(
        lambda d: d.execute_script("return document.querySelectorAll('#search-results ul.search li').length") > 0)
    hits = browser.execute_script("return Array.from(document.querySelectorAll('#search-results ul.search li a'))"
                                  ".map(a => a.getAttribute('href'))")
    assert any("envs.html" in h or "control.html" in h for h in hits), hits
    assert not _js_errors(browser)
    browser.save_screenshot(str(tmp_path / "search.png"))
