"""The report page opened in a real headless browser: every image decodes and every table has rows."""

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
    got = rendered_check(files.html)
    assert got["title"] == "Cross-engine robustness report"
    assert got["images"] == 9 and got["broken_images"] == 0 and got["min_image_width"] > 100
    assert got["tables"] >= 20 and got["empty_tables"] == 0
    # the check itself sees a broken image and an empty table
    page = files.html.read_text().replace("</body>", '<img src="data:image/png;base64,AAAA"><table><thead><tr>'
                                                     "<th>x</th></tr></thead><tbody></tbody></table></body>")
    bad = tmp_path / "bad.html"
    bad.write_text(page)
    got = rendered_check(bad)
    assert got["images"] == 10 and got["broken_images"] == 1 and got["empty_tables"] == 1
