"""The report page opened in a real headless browser at 1,280 x 800: every image decodes, every table has rows,
no table or figure is wider than the page, the headline figure is on the first screen and no figure is shown
so small that its text falls under 10 px."""

from __future__ import annotations

from pathlib import Path

import pytest

from advgrasp_xsim.reports.benchmark.browser import find_chromium, rendered_check
from advgrasp_xsim.reports.benchmark.build import write_report

from .fixture_store import fixture_data, origin_sha

pytestmark = pytest.mark.skipif(find_chromium() is None,
                                reason="chromium not installed (Debian: apt-get install chromium; .ci/run installs it)")


def test_rendered_page_images_and_tables(tmp_path: Path) -> None:
    data, meshes = fixture_data()
    files = write_report(data, tmp_path / "rep", meshes.get, origin_shas={"box_a": origin_sha()})
    got = rendered_check(files.html, width=1280, height=800)
    # the viewport of a 1,280 x 800 window (headless chromium keeps some height for the window's own frame)
    assert got["title"] == "Cross-engine robustness report" and got["window"][0] == 1280
    assert 600 <= got["window"][1] <= 800
    assert got["images"] == 11 and got["broken_images"] == 0 and got["min_image_width"] > 100
    assert got["tables"] >= 20 and got["empty_tables"] == 0
    assert got["overflowing"] == [] and got["page_scroll_width"] <= got["page_width"]
    head = got["headline"]
    assert 0 <= head["top"] < head["bottom"] <= got["window"][1] and head["right"] <= 1280
    # figures are drawn with text of at least 13.9 px (10 pt at 100 dpi): shown at >= 72 % it stays >= 10 px
    assert got["min_image_scale"] >= 0.72
    # the check itself sees a broken image and an empty table
    page = files.html.read_text().replace("</body>", '<img src="data:image/png;base64,AAAA"><table><thead><tr>'
                                                     "<th>x</th></tr></thead><tbody></tbody></table></body>")
    bad = tmp_path / "bad.html"
    bad.write_text(page)
    got = rendered_check(bad)
    assert got["images"] == 12 and got["broken_images"] == 1 and got["empty_tables"] == 1
    # ... a table wider than the page, and a headline pushed below the first screen
    wide = "<table><caption>wide</caption><tbody><tr>" + "<td>xxxxxxxxxxxxxxxxxxxx</td>" * 80 + "</tr></tbody></table>"
    page = files.html.read_text().replace('<div class="answer" id="headline">',
                                          '<div style="height:900px"></div><div class="answer" id="headline">')
    bad.write_text(page.replace("</body>", wide + "</body>"))
    got = rendered_check(bad)
    assert any(x.startswith("TABLE:wide") for x in got["overflowing"]) and got["headline"]["top"] > got["window"][1]
