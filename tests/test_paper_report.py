"""The comparison with the method's tables: per object means, ratios, residuals, targets and the files."""

from __future__ import annotations

import math

import pytest

from advgrasp_xsim.reports.paper import best_candidate, build_comparison, target_notes, write_report

PAPER = {"source": "test tables", "table1": {
    f"o{i}": {"two_finger": {"maxlm_kg": {"origin": 4.0}, "mingf_n": {"origin": 20.0}}} for i in range(4)}}


def _row(obj: str, metric: str, value: float | None, candidate: str = "point", engine: str = "pybullet",
         rank: int = 1, bound: str | None = "=") -> dict:
    return {"engine": engine, "candidate": candidate, "object": obj, "family": "dexnet", "rank": rank,
            "gripper": "two_finger", "metric": metric, "value": value, "bound": bound if value is not None else None,
            "bound_value": value}


def test_cells_average_the_grasps_and_residuals_follow_the_ratios():
    rows = [_row("o0", "maxlm", 3.0), _row("o0", "maxlm", 5.0, rank=2),  # mean 4.0: ratio 1
            _row("o1", "maxlm", 2.0), _row("o2", "maxlm", 8.0), _row("o3", "maxlm", None)]
    comp = build_comparison(rows, PAPER)
    cells = {c.object: c for c in comp.cells}
    assert cells["o0"].ours == pytest.approx(4.0) and cells["o0"].grasps == 2
    assert cells["o3"].ours is None and cells["o3"].invalid == 1 and cells["o3"].ratio is None
    r = comp.residual("pybullet", "point", "two_finger", "maxlm")
    assert r is not None and r.n == 3 and r.within == 1
    assert r.median_ratio == pytest.approx(1.0)
    assert r.median_abs_log == pytest.approx(math.log(2.0))


def test_the_best_candidate_and_the_targets_say_met_or_not(tmp_path):
    rows = []
    for i in range(4):
        rows += [_row(f"o{i}", "maxlm", 4.0), _row(f"o{i}", "mingf", 20.0),
                 _row(f"o{i}", "maxlm", 8.0, "pad"), _row(f"o{i}", "mingf", 10.0, "pad"),
                 _row(f"o{i}", "maxlm", 4.3, engine="mujoco")]
    comp = build_comparison(rows, PAPER)
    assert best_candidate(comp) == "point"
    notes = "\n".join(target_notes(comp, "point"))
    assert "not met: 4 of 4 objects within 15 %" in notes  # 14 of 20 objects are needed
    assert "MinGF median ratio 0.8-1.25): met" in notes
    assert "mujoco within 10 % of PyBullet on the median Origin MaxLM): met: 4.30 against 4.00" in notes
    write_report(comp, tmp_path / "paper", "python benchmarks/bench_paper.py", "point", notes.splitlines())
    for name in ("REPORT.md", "index.html", "scatter.png", "comparison.csv"):
        assert (tmp_path / "paper" / name).stat().st_size > 0
    assert "| pybullet | pad | two_finger | MaxLM | 4 | 2.00 | 0/4 |" in (tmp_path / "paper" / "REPORT.md").read_text()
