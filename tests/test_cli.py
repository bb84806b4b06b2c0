"""The CLI end to end: tables, JSON keys, and one-line errors with a non-zero exit for every user mistake."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "advgrasp_xsim.cli"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120)


def test_metrics_json_has_the_documented_keys():
    r = run("metrics", "--object", "builtin:box", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    for key in ("lc", "gs", "force_closure", "min_grip_force_n", "com", "mass", "contacts", "normals"):
        assert key in data
    assert data["min_grip_force_n"] == pytest.approx(9.81 / 1.2, rel=1e-6)


def test_metrics_options_change_the_physics(tmp_path):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]]}))
    r = run("metrics", "--object", "builtin:box", "--grasp", str(g), "--mass", "2", "--mu", "0.5", "--json")
    data = json.loads(r.stdout)
    assert data["mass"] == 2 and data["min_grip_force_n"] == pytest.approx(2 * 9.81 / 1.0, rel=1e-6)
    r = run("metrics", "--object", "builtin:box", "--gravity", "0,0,-1", "--json")
    assert json.loads(r.stdout)["min_grip_force_n"] == pytest.approx(1 / 1.2, rel=1e-6)


def test_metrics_table():
    r = run("metrics", "--object", "builtin:cylinder", "--gripper", "three_finger")
    assert r.returncode == 0 and "lift capability" in r.stdout and "force closure" in r.stdout


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--object", "nope.obj"], "not found"),
        (["--object", "builtin:box", "--grasp", "missing.json"], "not found"),
        (["--object", "builtin:box", "--mu", "-1"], "mu"),
        (["--object", "builtin:box", "--gravity", "1,2"], "gravity"),
        (["--object", "builtin:box", "--gripper", "five_finger"], "gripper"),
        (["--object", "builtin:unknown"], "unknown built-in"),
    ],
)
def test_user_errors_are_one_line(args, fragment):
    r = run("metrics", *args)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and fragment in lines[0], r.stderr


def test_bad_json_and_missing_finger(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    r = run("metrics", "--object", "builtin:box", "--grasp", str(bad))
    assert r.returncode != 0 and "not valid JSON" in r.stderr and "Traceback" not in r.stderr
    miss = tmp_path / "miss.json"
    miss.write_text(json.dumps({"contacts": [[0.03, 0, 0], [-0.03, 0.5, 0]], "closing": [[-1, 0, 0], [1, 0, 0]]}))
    r = run("metrics", "--object", "builtin:box", "--grasp", str(miss))
    assert r.returncode != 0 and "finger 1" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bad_mesh_file(tmp_path):
    p = tmp_path / "big.stl"
    import trimesh

    trimesh.creation.box(extents=(60, 100, 60)).export(p)
    r = run("metrics", "--object", str(p))
    assert r.returncode != 0 and "millimetres" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.scanned
def test_metrics_on_a_scanned_object(objects_dir):
    r = run("metrics", "--object", "objects:tomato_soup_can", "--objects-dir", str(objects_dir), "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["force_closure"] and data["min_grip_force_n"] > 0
