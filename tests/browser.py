"""Open the pages of a built book in headless Chromium (selenium + Debian's chromedriver) and report
what a reader's browser would show wrong: console errors, math MathJax did not render, images that
did not load or whose alt text is a file name or hash, internal links that lead nowhere, a ledger
table wider than the page (at 1280 px), and animations that are missing or show no frame."""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
_NOT_PAGES = {"webpack-macros.html", "sbt-webpack-macros.html"}  # theme templates Sphinx copies, not pages


def available() -> str | None:
    """None if the browser can run here, else why not."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).exists()]
    return f"not installed: {', '.join(missing)} (make test installs Debian's chromium and chromium-driver)" \
        if missing else None


def pages(html_dir: Path) -> list[Path]:
    """The book's pages (no static files, no theme templates)."""
    return sorted(p for p in html_dir.rglob("*.html")
                  if "_static" not in p.parts and "_sources" not in p.parts and p.name not in _NOT_PAGES)


def open_browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--window-size=1280,900"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(60)
    return driver


_MATH_DONE = """
const done = arguments[arguments.length - 1];
const report = () => done({
  math: document.querySelectorAll('.math').length,
  unrendered: [...document.querySelectorAll('.math')].filter(e => !e.querySelector('mjx-container'))
                .map(e => e.textContent.slice(0, 60)),
  brokenImages: [...document.images].filter(i => !(i.complete && i.naturalWidth > 0))
                .map(i => i.getAttribute('src')),
  links: [...document.querySelectorAll('a[href]')].map(a => a.href),
  alts: [...document.images].map(i => [i.getAttribute('src') || '', i.getAttribute('alt')]),
  animations: [...document.querySelectorAll('div.animation img')].filter(i => i.complete && i.naturalWidth > 0).length,
  overflowing: [...document.querySelectorAll('table.ledger')].filter(t =>
    t.getBoundingClientRect().right > document.documentElement.clientWidth + 1
    || t.scrollWidth > t.parentElement.clientWidth + 1).length,
  // a table of a cell's output wider than the output and no scroll bar between them: cut off
  cutOff: [...document.querySelectorAll('div.cell_output table')].filter(t => {
    const box = t.closest('div.cell_output');
    if (t.getBoundingClientRect().width <= box.clientWidth + 1) return false;
    for (let e = t.parentElement; e && e !== box.parentElement; e = e.parentElement) {
      const o = getComputedStyle(e).overflowX;
      if (o === 'auto' || o === 'scroll') return false;
    }
    return true;
  }).length,
});
// an animation's player shows its first frame from a script of its own: give it up to 20 s
const shown = () => [...document.querySelectorAll('div.animation img')]
  .every(i => i.complete && i.naturalWidth > 0);
const afterAnimations = (t0 = Date.now()) => (!document.querySelector('div.animation') || shown()
  || Date.now() - t0 > 20000) ? report() : setTimeout(() => afterAnimations(t0), 200);
if (document.querySelector('.math') && window.MathJax && MathJax.startup && MathJax.startup.promise) {
  MathJax.startup.promise.then(() => afterAnimations(), () => afterAnimations());
} else if (document.querySelector('.math')) {
  setTimeout(() => afterAnimations(), 3000);  // MathJax missing or slow: report what there is
} else { afterAnimations(); }
"""


def _ids(path: Path, cache: dict) -> set[str]:
    if path not in cache:
        cache[path] = set(re.findall(r'\bid="([^"]+)"', path.read_text(errors="ignore")))
    return cache[path]


_HASHY = re.compile(r"^(?:[0-9a-f]{16,}|.*\.(?:png|jpe?g|gif|svg))$", re.I)


def bad_alt(alt: str | None) -> bool:
    """Whether an image's alt text tells a reader nothing: missing, or a file name or hash."""
    return alt is None or _HASHY.match(alt.strip()) is not None


def check_page(driver, page: Path, html_dir: Path, id_cache: dict, animated: bool = False) -> list[str]:
    """The problems a reader would meet on ``page`` (empty when there are none); ``animated`` pages
    must show at least one animation (a matplotlib player whose image loaded)."""
    driver.get_log("browser")  # forget the previous page's messages
    driver.get(page.as_uri())
    found = driver.execute_async_script(_MATH_DONE)
    deadline = time.monotonic() + 20
    while animated and not found["animations"] and time.monotonic() < deadline:
        time.sleep(0.5)  # a player shows its first frame from a script of its own, sometimes late
        found = driver.execute_async_script(_MATH_DONE)
    problems = [f"console: {entry['message'][:200]}" for entry in driver.get_log("browser")
                if entry["level"] == "SEVERE"]
    problems += [f"math not rendered: {text!r}" for text in found["unrendered"]]
    problems += [f"image not loaded: {src}" for src in found["brokenImages"]]
    problems += [f"image without a useful alt text: {src[:80]} (alt={alt!r})" for src, alt in found["alts"]
                 if bad_alt(alt)]
    if found["overflowing"]:
        problems.append(f"{found['overflowing']} ledger table(s) wider than the page at 1280 px")
    if found["cutOff"]:
        problems.append(f"{found['cutOff']} table(s) wider than their cell's output with no scroll bar")
    if animated and not found["animations"]:
        problems.append("no animation shown")
    for href in found["links"]:
        url = urlparse(href)
        if url.scheme != "file":
            continue  # external links are not followed (the book loads nothing from the network)
        target = Path(unquote(url.path))
        if not target.exists():
            problems.append(f"link to a missing file: {href}")
        elif url.fragment and target.suffix == ".html" and unquote(url.fragment) not in _ids(target, id_cache):
            problems.append(f"link to a missing anchor: {href}")
    return problems


def check_book(html_dir: Path, animated: set[str] = frozenset()) -> dict[str, list[str]]:
    """Every page's problems, ``{page: [problem, ...]}`` for the pages that have any; the pages of
    ``animated`` (paths relative to ``html_dir``) must show an animation."""
    driver = open_browser()
    out, id_cache = {}, {}
    try:
        for page in pages(html_dir):
            rel = str(page.relative_to(html_dir))
            problems = check_page(driver, page, html_dir, id_cache, animated=rel in animated)
            if problems:
                out[rel] = problems
    finally:
        driver.quit()
    return out
