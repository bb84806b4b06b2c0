"""`advgrasp-xsim report` end to end on a tiny real store written by `bench run`, and its one-line errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from advgrasp_xsim.backends.registry import is_installed
from advgrasp_xsim.runner.store import load_benchmark_data

CLI = [sys.executable, "-m", "advgrasp_xsim.cli"]


def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.engine
@pytest.mark.skipif(not is_installed("pybullet"), reason="pybullet not installed (pip install pybullet)")
def test_report_from_a_real_store(tmp_path: Path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from runner_suite import write_suite

    suite = write_suite(tmp_path, names=("box",))
    store = tmp_path / "RUN.sqlite"
    r = run("bench", "run", "--suite", str(suite), "--store", str(store), "--methods", "origin,advgrasp",
            "--engines", "pybullet", "--metrics", "mingf,maxlm", "--attack-cycles", "1", "--attack-alpha", "0.8",
            "--workers", "1", "--objects-dir", str(tmp_path / "objects"), "--progress", "off")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "report"
    r = run("report", "--store", str(store), "--out", str(out), "--title", "Tiny run")
    assert r.returncode == 0, r.stderr
    assert (out / "index.html").is_file() and "<title>Tiny run</title>" in (out / "index.html").read_text()
    assert (out / "figures" / "shape_box_dexnet_1_advgrasp.png").is_file()  # both meshes from the store
    data = load_benchmark_data(store)
    rows = list(csv.DictReader(open(out / "tables" / "robustness_cards.csv")))
    for m in data.measurements:
        if m.variant != "advgrasp" or m.status != "done":
            continue
        origin = next(x for x in data.measurements if x.variant == "origin" and x.metric == m.metric)
        row = next(r for r in rows if r["engine"] == "pybullet" and r["metric"].lower().startswith(m.metric))
        assert float(row["original"].lstrip("<>")) == pytest.approx(origin.value or origin.bound_value, abs=5e-3)
        assert float(row["adversarial"].lstrip("<>")) == pytest.approx(m.value or m.bound_value, abs=5e-3)
    md = (out / "REPORT.md").read_text()
    assert "method alc has no finished attack" not in md  # the run did not ask for ALC
    table = list(csv.DictReader(open(out / "tables" / "table1_pybullet.csv")))
    mingf = next(r for r in table if r["metric"] == "mingf" and r["variant"] == "origin")
    origin = next(x for x in data.measurements if x.variant == "origin" and x.metric == "mingf")
    assert float(mingf["mean"]) == origin.value and mingf["n"] == "1"


def test_report_user_errors(tmp_path: Path) -> None:
    r = run("report", "--store", str(tmp_path / "missing.sqlite"), "--out", str(tmp_path / "o"), timeout=60)
    assert r.returncode == 2 and r.stderr.strip().startswith("error:") and len(r.stderr.strip().splitlines()) == 1
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database")
    r = run("report", "--store", str(junk), "--out", str(tmp_path / "o"), timeout=60)
    assert r.returncode == 2 and r.stderr.strip().startswith("error:") and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
