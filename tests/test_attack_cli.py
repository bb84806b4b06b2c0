"""`advgrasp-xsim attack` end to end: outputs written, bad input ends in one line and exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

REPO = Path(__file__).resolve().parents[1]
SHORT = ["--alpha", "0.8", "--cycles", "2", "--no-progress"]
REQUIRED = {"method", "seed", "lc_before", "lc_after", "gs_before", "gs_after", "objective_before", "objective_after",
            "chamfer", "hausdorff", "l2", "evaluations", "seconds", "cycles", "watertight", "self_intersecting"}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "attack", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=600)


def test_attack_writes_the_adversarial_mesh_and_report(tmp_path):
    out = tmp_path / "run"
    r = _cli("--object", "builtin:cylinder", "--method", "advgrasp", "--seed", "3", "--out", str(out), *SHORT)
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "attack.json").read_text())
    assert REQUIRED <= set(report)
    assert report["method"] == "advgrasp" and report["seed"] == 3
    assert report["objective_after"] < report["objective_before"]
    assert report["watertight"] is True and report["self_intersecting"] is False
    assert [c["cycle"] for c in report["cycles"]] == [1, 2]
    assert {"cage_size_m", "control_points", "accepted", "best_objective"} <= set(report["cycles"][0])
    stl = trimesh.load(out / "adversarial.stl", force="mesh")
    obj = trimesh.load(out / "adversarial.obj", force="mesh", process=False)
    assert stl.is_watertight and stl.volume > 0
    assert len(obj.vertices) == report["vertices"] and len(obj.faces) == report["faces"]


def test_json_output_is_the_report(tmp_path):
    r = _cli("--object", "builtin:box", "--method", "alc", "--out", str(tmp_path), "--json", *SHORT)
    assert r.returncode == 0, r.stderr
    printed = json.loads(r.stdout)
    assert printed == json.loads((tmp_path / "attack.json").read_text())


def test_a_grasp_that_does_not_hold_the_object_is_a_clear_error(tmp_path):
    grasp = tmp_path / "grasp.json"
    # both fingers press on the same face in the same direction: nothing balances gravity, LC = 0
    grasp.write_text(json.dumps({"gripper": "two_finger", "contacts": [[-0.03, 0.01, 0.0], [-0.03, -0.01, 0.0]],
                                 "closing": [[1, 0, 0], [1, 0, 0]]}))
    r = _cli("--object", "builtin:box", "--grasp", str(grasp), "--out", str(tmp_path / "o"), *SHORT)
    assert r.returncode == 2
    assert r.stderr.strip().startswith("error: ") and "LC = 0" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_an_object_too_large_for_the_cage_is_reported(tmp_path):
    r = _cli("--object", "builtin:box", "--out", str(tmp_path), "--max-cage-points", "5000", "--no-progress")
    assert r.returncode == 2
    assert "too large for the cage settings" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args, message", [
    (["--method", "fgsm"], "unknown method"),
    (["--alpha", "1.5"], "alpha"),
    (["--t0", "1e-6"], "--t-min"),
])
def test_bad_settings_are_one_line_errors(tmp_path, args, message):
    r = _cli("--object", "builtin:box", "--out", str(tmp_path), "--no-progress", *args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


@pytest.mark.scanned
@pytest.mark.parametrize("method", ["alc", "ags", "advgrasp"])
def test_attack_runs_on_a_scanned_object(tmp_path, method, objects_dir):
    r = _cli("--object", "objects:tomato_soup_can", "--objects-dir", str(objects_dir), "--method", method,
             "--out", str(tmp_path), *SHORT)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "attack.json").read_text())
    target = {"alc": "lc", "ags": "gs", "advgrasp": "objective"}[method]
    assert rep[f"{target}_after"] < rep[f"{target}_before"]
    assert rep["watertight"] and not rep["self_intersecting"]
