"""The built docs site in a real browser (headless Chromium through Selenium): every page at 1280 px and
390 px loads every image, logs no console error, and has no horizontal overflow outside the deliberate
scroll containers (tables, code blocks); the home page's first screen (1280 × 800) shows the demo command
and the headline figure; the search finds "junction" on the glossary page.

Under CI (``COE_MJ_CI=1``, set by ``.ci/run``, which installs Debian's ``chromium`` and
``chromium-driver`` where they are missing) a missing browser fails the test; elsewhere it skips with
one line."""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
WIDTHS = ((1280, 800), (390, 844))

#: per page: images that did not load, and elements of the main column that stick out of it, other
#: than inside a container that scrolls on purpose (Material's table wrapper, code blocks)
CHECK = """
const main = document.querySelector('.md-content');
const edge = main.getBoundingClientRect().right + 1;
const broken = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src);
const out = [];
for (const el of main.querySelectorAll('*')) {
  if (el.getBoundingClientRect().right > edge && !el.closest('.md-typeset__scrollwrap, pre, .highlight'))
    out.push(el.tagName.toLowerCase() + ': ' + (el.textContent || '').trim().slice(0, 60));
}
return {broken: broken, out: out.slice(0, 3),
        page: document.documentElement.scrollWidth - document.documentElement.clientWidth};
"""


#: on the home page: the demo command and at least half of the headline figure within the first screen
FIRST_SCREEN = """
const h = window.innerHeight;
const pre = [...document.querySelectorAll('pre')].find(p => p.textContent.includes('coe-mj demo'));
const img = document.querySelector('img[src*="headline"]');
const r = img ? img.getBoundingClientRect() : null;
return {height: h, demo: !!pre && pre.getBoundingClientRect().bottom <= h,
        figure: !!r && img.complete && img.naturalWidth > 0
                && (Math.min(r.bottom, h) - r.top) >= r.height / 2};
"""


#: Material wraps each table in its scroll container from JavaScript, after the page's load event: on a
#: busy machine a check right after the load can run before it
WRAPPED = """
return document.querySelectorAll('.md-content table').length ===
       document.querySelectorAll('.md-content .md-typeset__scrollwrap table').length;
"""


def wait_for_material(driver, timeout: float = 15.0) -> None:
    """Until Material has wrapped every table of the page (or ``timeout`` seconds)."""
    deadline = time.monotonic() + timeout
    while not driver.execute_script(WRAPPED) and time.monotonic() < deadline:
        time.sleep(0.1)


def browser():
    """A headless Chromium driver, or the one-line reason there is none."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        return None, "selenium is not installed (bash scripts/setup.sh installs the dev extra)"
    if not chromium or not driver:
        return None, "no chromium and chromedriver on PATH (Debian: apt-get install chromium chromium-driver)"
    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    opts.binary_location = chromium
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(options=opts, service=Service(driver)), None


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built into a temporary folder, served on a free port of this machine."""
    out = tmp_path_factory.mktemp("site")
    mkdocs = Path(sys.executable).with_name("mkdocs")
    r = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert r.returncode == 0, r.stderr[-3000:]

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(out)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield out, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()


def test_every_page_reads_in_a_real_browser_at_both_widths(site):
    out, base = site
    driver, why = browser()
    if driver is None:
        if os.environ.get("COE_MJ_CI"):
            pytest.fail(f"under CI the browser test must run: {why}")
        pytest.skip(why)
    pages = sorted(p.parent.relative_to(out).as_posix() for p in out.rglob("index.html")
                   if not p.relative_to(out).as_posix().startswith(("results-data/", "assets/")))
    assert len(pages) > 20, pages
    problems = []
    try:
        for width, height in WIDTHS:
            driver.set_window_size(width, height)
            for page in pages:
                driver.get(base + ("" if page == "." else page + "/"))
                wait_for_material(driver)
                r = driver.execute_script(CHECK)
                errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
                where = f"{page} at {width} px"
                problems += [f"{where}: image did not load: {src}" for src in r["broken"]]
                problems += [f"{where}: console error: {e[:200]}" for e in errors]
                if r["page"] > 0:
                    problems.append(f"{where}: the page scrolls sideways by {r['page']} px")
                problems += [f"{where}: sticks out of the main column: {o}" for o in r["out"]]
        driver.set_window_size(1280, 800)
        driver.get(base)
        wait_for_material(driver)
        first = driver.execute_script(FIRST_SCREEN)
        if not first["demo"]:
            problems.append(f"the home page's first screen does not show the demo command: {first}")
        if not first["figure"]:
            problems.append(f"the home page's first screen does not show the headline figure: {first}")
        driver.get(base + "?q=junction")
        deadline, links = time.monotonic() + 20, []
        while not any("/glossary/" in a for a in links) and time.monotonic() < deadline:
            time.sleep(0.3)
            links = driver.execute_script(
                "return [...document.querySelectorAll('.md-search-result__link')].map(a => a.href)")
        if not any("/glossary/" in a for a in links[:3]):
            problems.append(f"searching 'junction' does not find the glossary first: {links[:5]}")
    finally:
        driver.quit()
    assert not problems, "\n".join(problems[:30])
