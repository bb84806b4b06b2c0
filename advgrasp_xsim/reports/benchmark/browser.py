"""Open a report in a real headless browser (Debian `chromium`): check what the rendered page shows, take a
screenshot.

The check copies the page beside itself with one small script appended that, once the page has loaded in a
window of the given size (1,280 x 800 by default), writes into the DOM how many images there are, how many
failed to decode (naturalWidth 0), how many tables have no body rows, where the headline figure is (on the
first screen or not), the smallest scale an image is shown at, and, with every folded block opened, which
tables and figures are wider than the page; `--dump-dom` returns the DOM after the load. The report itself
carries no script.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars")
CHECK_ID = "advgrasp-render-check"
CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var tables = Array.prototype.slice.call(document.querySelectorAll('table'));
  var out = {
    images: imgs.length,
    broken_images: imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length,
    tables: tables.length,
    empty_tables: tables.filter(function (t) {
      return t.tBodies.length === 0 || t.tBodies[0].rows.length === 0; }).length,
    min_image_width: imgs.reduce(function (m, i) { return Math.min(m, i.naturalWidth); }, 1e9),
    title: document.title,
    window: [window.innerWidth, window.innerHeight]
  };
  var head = document.querySelector('#headline img');
  if (head) {
    var r = head.getBoundingClientRect();
    out.headline = {top: r.top, bottom: r.bottom, left: r.left, right: r.right};
  }
  Array.prototype.forEach.call(document.querySelectorAll('details'), function (d) { d.open = true; });
  var page = document.documentElement.clientWidth;
  function wide(el) {
    var r = el.getBoundingClientRect();
    var box = el.parentElement ? el.parentElement.clientWidth : page;
    return r.width > 0 && (r.right > page + 0.5 || r.left < -0.5 || el.scrollWidth > box + 0.5);
  }
  out.overflowing = Array.prototype.slice.call(document.querySelectorAll('table, figure, img')).filter(wide)
    .map(function (el) {
      var c = el.querySelector && el.querySelector('caption');
      return el.tagName + ':' + (c ? c.textContent : (el.alt || '')).slice(0, 80);
    });
  out.page_scroll_width = document.documentElement.scrollWidth;
  out.page_width = page;
  var shown = imgs.filter(function (i) { return i.naturalWidth > 0 && i.getBoundingClientRect().width > 0; });
  out.min_image_scale = shown.reduce(function (m, i) {
    return Math.min(m, i.getBoundingClientRect().width / i.naturalWidth); }, 1e9);
  var pre = document.createElement('pre');
  pre.id = '%s';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>""" % CHECK_ID


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="advgrasp-chromium-") as profile:
        return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                              timeout=timeout)


def rendered_check(index_html: Path, timeout: float = 120.0, width: int = 1280, height: int = 800) -> dict[str, Any]:
    """Images, broken images, tables and empty tables, the headline figure's place, the smallest image scale
    and the overflowing tables and figures, as the browser rendered `index_html` in a width x height window."""
    page = Path(index_html).resolve()
    probe = page.with_name(f".{page.stem}.render-check.html")
    probe.write_text(page.read_text().replace("</body>", CHECK_SCRIPT + "</body>", 1))
    try:
        r = _run([f"--window-size={width},{height}", "--virtual-time-budget=15000", "--dump-dom", probe.as_uri()],
                 timeout)
    finally:
        probe.unlink(missing_ok=True)
    m = re.search(rf'<pre id="{CHECK_ID}">(.*?)</pre>', r.stdout, re.S)
    if m is None:
        raise RuntimeError(f"the page did not report its check (exit {r.returncode}): {r.stderr[-2000:]}")
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def screenshot(index_html: Path, png: Path, width: int = 1280, height: int = 1600, timeout: float = 120.0,
               section: str | None = None, open_cards: int = 0) -> Path:
    """A PNG of the top of the rendered page; `section` (an anchor: tables, cards, agreement, ...) shows that
    section alone at the top, `open_cards` unfolds the first cards. Works on a copy; the report is unchanged."""
    page = Path(index_html).resolve()
    html = page.read_text()
    if section is not None:
        css = f"<style>body>*:not(section):not(h1){{display:none}}section:not(#{section}){{display:none}}</style>"
        html = html.replace("</head>", css + "</head>", 1)
    for _ in range(open_cards):
        html = html.replace("<details>", "<details open>", 1)
    probe = page.with_name(f".{page.stem}.screenshot.html")
    probe.write_text(html)
    png = Path(png).resolve()
    try:
        r = _run([f"--screenshot={png}", f"--window-size={width},{height}", "--virtual-time-budget=5000",
                  probe.as_uri()], timeout)
    finally:
        probe.unlink(missing_ok=True)
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot (exit {r.returncode}): {r.stderr[-2000:]}")
    return png
