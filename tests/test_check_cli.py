"""`advgrasp-xsim check`: the same verdicts as the API, exit codes, baselines and drift, suite input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

from advgrasp_xsim.backends.registry import is_installed
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.testing import checks
from advgrasp_xsim.testing.cases import MeshCase
from advgrasp_xsim.testing.crossengine import engines_agreement
from advgrasp_xsim.testing.explain import explain_lift

CLI = [sys.executable, "-m", "advgrasp_xsim.cli", "check"]
BOX = "builtin:box?size=0.06,0.1,0.06"
TWO = ["pybullet", "mujoco"]
needs_two = pytest.mark.skipif(not all(is_installed(e) for e in TWO), reason="needs pybullet and mujoco installed")
needs_pybullet = pytest.mark.skipif(not is_installed("pybullet"), reason="needs pybullet installed")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300)


def across_x(z: float, y: float = 0.0) -> Grasp:
    return Grasp(contacts=[(0.03, y, z), (-0.03, y, z)], closing=[(-1, 0, 0), (1, 0, 0)])


def write_grasps(path: Path, grasps: list[Grasp]) -> Path:
    path.write_text("# my planner's grasps\n" + "".join(g.model_dump_json() + "\n" for g in grasps))
    return path


@pytest.mark.engine
@needs_two
def test_check_gives_the_api_verdicts(tmp_path):
    grasps = [across_x(0.0), across_x(0.01), across_x(0.0, y=0.02)]
    f = write_grasps(tmp_path / "g.jsonl", grasps)
    out = run("--grasps", str(f), "--object", BOX, "--engines", ",".join(TWO), "--properties", "lift,engines",
              "--mu", "0.5", "--gamma", "0.005", "--json")
    assert out.returncode in (0, 1), out.stderr
    data = json.loads(out.stdout)
    got = {(r["property"], r["engine"], r["case_id"]): r["verdict"] for r in data["records"]}
    want = {}
    cm = ContactModel(mu=0.5, gamma=0.005)
    for i, g in enumerate(grasps, 1):
        case = MeshCase.make(BOX, g, cm)
        lift = {e: explain_lift(checks.lift_agreement(e, case), case) for e in TWO}
        for e, rec in lift.items():
            want[("lift", e, f"{BOX}#{i}")] = rec.verdict
        want[("engines", ",".join(TWO), f"{BOX}#{i}")] = engines_agreement(TWO, case, lift).verdict
    assert got == want
    assert data["exit_code"] == out.returncode == (1 if "fail" in want.values() else 0)
    counts = data["summary"]["lift"]["pybullet"]
    assert sum(counts.values()) == 3 and set(counts) == {"pass", "fail", "explained", "n/a"}


@pytest.mark.engine
@needs_pybullet
def test_a_failing_property_exits_1_with_the_counterexample(tmp_path):
    # gamma 0: no force closure (GS 0), yet a grasp through the CoM holds every small pulse (docs/AGREEMENT.md,
    # Finding 2): a real failure of the closure property
    f = write_grasps(tmp_path / "g.jsonl", [across_x(0.0)])
    out = run("--grasps", str(f), "--object", BOX, "--engines", "pybullet", "--properties", "closure",
              "--gamma", "0")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "counterexample (builtin:box?size=0.06,0.1,0.06#1)" in out.stdout
    assert "no force closure (GS 0), yet it holds 1 kg at 50 N" in out.stdout
    assert "through (30, 0, 0), (-30, 0, 0) mm" in out.stdout and "FAILED" in out.stdout


@pytest.mark.engine
@needs_pybullet
def test_baseline_round_trips_and_reports_mu_as_drift(tmp_path):
    f = write_grasps(tmp_path / "g.jsonl", [across_x(0.0), across_x(0.01)])
    base = tmp_path / "baseline.json"
    common = ["--grasps", str(f), "--object", BOX, "--engines", "pybullet", "--properties", "lift"]
    first = run(*common, "--save-baseline", str(base))
    assert first.returncode == 0, first.stdout + first.stderr
    saved = json.loads(base.read_text())
    assert saved["settings"]["mu"] == 0.6 and len(saved["records"]) == 2
    rec = saved["records"][f"lift|pybullet|{BOX}#1"]
    assert rec["verdict"] == "pass" and rec["numbers"]["simulated_n"] > 0

    same = run(*common, "--baseline", str(base), "--json")
    assert same.returncode == 0, same.stdout + same.stderr
    drift = json.loads(same.stdout)["drift"]
    assert drift["drifted"] == [] and drift["settings_changed"] == {} and not drift["beyond_tolerance"]

    changed = run(*common, "--mu", "0.4", "--baseline", str(base))
    assert changed.returncode == 1, changed.stdout + changed.stderr
    assert "setting changed: mu: 0.6 -> 0.4" in changed.stdout
    assert f"DRIFT lift in pybullet on {BOX}#1: analytic_n" in changed.stdout
    assert "simulated_n" in changed.stdout


@pytest.mark.engine
@needs_pybullet
def test_check_reads_a_suite(tmp_path):
    from advgrasp_xsim.suite.model import SUITE_VERSION, Suite, SuiteGrasp, SuiteObject, file_sha256

    objects = tmp_path / "objects"
    (objects / "block").mkdir(parents=True)
    mesh = trimesh.creation.box(extents=(0.05, 0.08, 0.06))
    mesh.export(objects / "block" / "mesh.obj")
    (objects / "MANIFEST.json").write_text(json.dumps([{"name": "block", "mesh": "block/mesh.obj"}]))
    grasps = [SuiteGrasp(family="dexnet", rank=r, score=1.0 / r, score_name="robust_epsilon", width_m=0.05,
                         grasp=Grasp(contacts=[(0.025, 0, z), (-0.025, 0, z)], closing=[(-1, 0, 0), (1, 0, 0)]))
              for r, z in ((1, 0.0), (2, 0.01))]
    obj = SuiteObject(name="block", source="objects:block", mesh_file="block/mesh.obj",
                      mesh_sha256=file_sha256(objects / "block" / "mesh.obj"), mass_kg=0.5, com_m=(0, 0, 0),
                      inertia_kg_m2=[[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]], extents_m=(0.05, 0.08, 0.06),
                      grasps=grasps)
    suite = Suite(version=SUITE_VERSION, seed=0, package_version="0.1.0", command="by hand", objects=[obj])
    path = tmp_path / "suite.json"
    path.write_text(suite.model_dump_json())
    out = run("--suite", str(path), "--objects-dir", str(objects), "--engines", "pybullet", "--properties", "lift",
              "--json")
    assert out.returncode == 0, out.stdout + out.stderr
    recs = json.loads(out.stdout)["records"]
    assert [r["case_id"] for r in recs] == ["block/dexnet#1", "block/dexnet#2"]
    assert all(r["verdict"] == "pass" and "mass 0.5 kg" in r["case"] for r in recs)
    # a mesh that is not the suite's is refused before any engine runs
    trimesh.creation.box(extents=(0.05, 0.08, 0.07)).export(objects / "block" / "mesh.obj")
    bad = run("--suite", str(path), "--objects-dir", str(objects), "--engines", "pybullet")
    assert bad.returncode == 2 and "sha256 differs" in bad.stderr


@pytest.mark.parametrize("args, message", [
    (["--object", BOX], "give exactly one of --grasps FILE"),
    (["--grasps", "G"], "--grasps needs --object"),
    (["--grasps", "G", "--object", BOX, "--properties", "lift,speed"], "unknown: speed"),
    (["--grasps", "missing.jsonl", "--object", BOX], "--grasps missing.jsonl: file not found"),
    (["--grasps", "BAD", "--object", BOX], "line 2 is not valid JSON"),
    (["--grasps", "G", "--object", BOX, "--engines", "bullet3"], "unknown engine 'bullet3'"),
    (["--grasps", "G", "--object", BOX, "--examples", "0"], "--examples must be >= 1"),
    (["--grasps", "G", "--object", BOX, "--baseline", "missing.json"], "--baseline missing.json: file not found"),
])
def test_user_errors_exit_2(tmp_path, monkeypatch, capsys, args, message):
    from advgrasp_xsim import cli

    write_grasps(tmp_path / "G", [across_x(0.0)])
    (tmp_path / "BAD").write_text(across_x(0.0).model_dump_json() + "\n{not json\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["advgrasp-xsim", "check", *args])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
