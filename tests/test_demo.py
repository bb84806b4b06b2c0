"""The demo command: the whole pipeline on the built-in box in one engine (files, JSON, table), and its user
errors as one-line messages."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from advgrasp_xsim.cli import app
from advgrasp_xsim.errors import UserError

runner = CliRunner()


@pytest.mark.engine
def test_demo_writes_meshes_numbers_and_summary(tmp_path):
    pytest.importorskip("pybullet")
    out = tmp_path / "demo"
    r = runner.invoke(app, ["demo", "--engines", "pybullet", "--out", str(out), "--workers", "1", "--seed", "3"])
    assert r.exit_code == 0, r.output
    for name in ("original.obj", "original.stl", "adversarial.obj", "adversarial.stl", "attack.json",
                 "results.json", "SUMMARY.md"):
        assert (out / name).is_file(), name
    data = json.loads((out / "results.json").read_text())
    assert data["seed"] == 3 and data["attack"]["seed"] == 3 and data["attack"]["params"]["cycles"] == 2
    a0, a1 = data["analytic"]["original"], data["analytic"]["adversarial"]
    assert a0["lc"] == pytest.approx(data["attack"]["lc_before"])
    assert a1["lc"] == pytest.approx(data["attack"]["lc_after"])
    assert a0["min_grip_force_n"] == pytest.approx(9.81 / 1.2, rel=1e-6)  # 1 kg box, mu 0.6: m g / (2 mu)
    for k in ("original", "adversarial"):
        for m in ("mingf", "maxlm", "maxed"):
            res = data["simulated"][k]["pybullet"][m]
            assert "result" in res, res
            assert res["result"]["engine"] == "pybullet" and res["result"]["fingertip"] == "point"
    assert data["simulated"]["original"]["pybullet"]["maxed"]["result"]["fixed"]["directions"] == 16
    summary = (out / "SUMMARY.md").read_text()
    assert "| LC (lift capability) |" in summary and "pybullet" in summary
    assert "LC (lift capability)" in r.stdout and "adversarial" in r.stdout


@pytest.mark.parametrize("args, fragment", [
    (["--engines", "havok"], "unknown 'havok'"),
    (["--fingertip", "claw"], "--fingertip"),
    (["--workers", "0"], "--workers"),
    (["--object", "builtin:teapot"], "unknown built-in object"),
])
def test_demo_user_errors(tmp_path, args, fragment):
    r = runner.invoke(app, ["demo", "--out", str(tmp_path / "d"), *args])
    assert r.exit_code != 0 and isinstance(r.exception, UserError) and fragment in str(r.exception)


def test_demo_out_must_be_a_directory(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = runner.invoke(app, ["demo", "--out", str(f)])
    assert isinstance(r.exception, UserError) and "not a directory" in str(r.exception)
