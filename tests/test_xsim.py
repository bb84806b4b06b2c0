"""The cross-engine `xsim` command: table and JSON, analytic column, spread, a missing engine reported while
the others still run, and the parallel path."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from advgrasp_xsim.backends import registry
from advgrasp_xsim.backends.registry import BackendEntry
from advgrasp_xsim.cli import app
from advgrasp_xsim.commands.xsim import spread

pytest.importorskip("pybullet")
runner = CliRunner()


def xsim(*args: str):
    return runner.invoke(app, ["xsim", "--object", "builtin:box", "--fingertip", "point", *args])


def test_spread():
    assert spread([8.0]) == (None, None)
    s, rel = spread([8.0, 9.0, 10.0])
    assert s == pytest.approx(2.0) and rel == pytest.approx(2.0 / 9.0)


def test_xsim_json_in_one_process():
    r = xsim("--engines", "pybullet", "--metrics", "mingf", "--workers", "1", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    row = data["metrics"]["mingf"]
    assert row["unit"] == "N" and row["analytic"] == pytest.approx(9.81 / 1.2, rel=1e-6)
    res = row["engines"]["pybullet"]["result"]
    assert res["engine"] == "pybullet" and res["engine_version"].startswith("pybullet ")
    assert res["value"] == pytest.approx(row["analytic"], rel=0.10)
    assert data["engines"]["pybullet"]["settings"]["timestep_s"] > 0


def test_missing_engine_is_reported_and_the_others_still_run(monkeypatch):
    monkeypatch.setitem(registry.ENGINES, "phantom",
                        BackendEntry("advgrasp_xsim.backends.phantom", "PhantomBackend", "phantom-physics",
                                     "phantom_physics_not_installed"))
    r = xsim("--engines", "pybullet,phantom", "--metrics", "mingf", "--workers", "1", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert "pip install phantom-physics" in data["engines"]["phantom"]["error"]
    assert data["metrics"]["mingf"]["engines"]["phantom"]["short"] == "error"
    assert data["metrics"]["mingf"]["engines"]["pybullet"]["value"] is not None


def test_parallel_processes_give_the_same_answer_as_one_process():
    one = json.loads(xsim("--engines", "pybullet", "--metrics", "mingf,maxlm", "--workers", "1", "--json").stdout)
    two = json.loads(xsim("--engines", "pybullet", "--metrics", "mingf,maxlm", "--workers", "2", "--json").stdout)
    for m in ("mingf", "maxlm"):
        assert one["metrics"][m]["engines"]["pybullet"]["value"] == two["metrics"][m]["engines"]["pybullet"]["value"]


def test_table_output():
    r = xsim("--engines", "pybullet", "--metrics", "mingf", "--workers", "1")
    assert r.exit_code == 0 and "MinGF" in r.stdout and "analytic" in r.stdout


@pytest.mark.parametrize("args, fragment", [(["--engines", "havok"], "unknown 'havok'"),
                                            (["--metrics", "speed"], "unknown 'speed'"),
                                            (["--mode", "slow"], "--mode"), (["--fingertip", "claw"], "--fingertip")])
def test_bad_options(args, fragment):
    from advgrasp_xsim.errors import UserError

    r = xsim(*args)
    assert r.exit_code != 0 and isinstance(r.exception, UserError) and fragment in str(r.exception)
