"""The `trial` command end to end: JSON fields, user errors, scanned objects."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from advgrasp_xsim.backends.registry import is_installed

ROOT = Path(__file__).resolve().parents[1]
needs_pybullet = pytest.mark.skipif(not is_installed("pybullet"),
                                    reason="pybullet not installed (pip install pybullet)")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "trial", *args], cwd=ROOT,
                          capture_output=True, text=True)


@needs_pybullet
def test_trial_json_has_the_required_fields():
    p = _run("--object", "builtin:box", "--metric", "mingf", "--fingertip", "point", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("engine", "metric", "value", "unit", "mode", "held_at_start", "trials", "sim_seconds",
                "wall_seconds", "engine_version", "settings"):
        assert key in d
    assert d["engine"] == "pybullet" and d["metric"] == "mingf" and d["unit"] == "N" and d["mode"] == "fast"
    assert 7.4 < d["value"] < 9.0 and d["held_at_start"] is True


@needs_pybullet
def test_trial_with_a_grasp_file_and_three_fingers(tmp_path):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"gripper": "three_finger",
                             "contacts": [[0.03, 0, 0], [-0.015, 0.026, 0], [-0.015, -0.026, 0]]}))
    p = _run("--object", "builtin:cylinder", "--grasp", str(g), "--metric", "maxlm", "--cap", "2", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["gripper"] == "three_finger" and d["fingertip"] == "pad"
    assert d["status"] == "capped" and d["bound"] == ">=" and d["bound_value"] == 2.0


@pytest.mark.parametrize("args, message", [
    (["--metric", "speed"], "--metric must be one of"),
    (["--metric", "maxlm", "--mass", "2"], "--mass does not apply to maxlm"),
    (["--metric", "mingf", "--grip-force", "20"], "--grip-force does not apply"),
    (["--metric", "mingf", "--engine", "havok"], "unknown engine"),
    (["--metric", "mingf", "--fingertip", "claw"], "--fingertip must be one of"),
])
def test_user_errors_are_one_line(args, message):
    p = _run("--object", "builtin:box", *args)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines()[-1].startswith("error: ") and message in p.stderr


@needs_pybullet
@pytest.mark.scanned
def test_trial_on_a_scanned_object(objects_dir):
    """chips_can is a convex hull: no decomposition, so this stays quick (see the PyBullet pad test for CoACD)."""
    p = _run("--object", "objects:chips_can", "--objects-dir", str(objects_dir), "--metric", "mingf",
             "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["status"] == "ok" and d["object"] == "objects:chips_can"
