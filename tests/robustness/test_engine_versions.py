"""Tested engine versions at run time: one warning line outside the tested series, a Robotiq calibration
measured with another release refused (never applied), and `doctor` saying what is installed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from advgrasp_xsim.backends import versions
from advgrasp_xsim.backends.robotiq.calibration import check_measured_with, load_transmission
from advgrasp_xsim.errors import UserError

from .harness import assert_one_line_error, invoke

REPO = Path(__file__).resolve().parents[2]


def test_the_tested_releases_are_the_locked_ones():
    """One place for versions: backends/versions.py says what constraints.txt pins (and CI installs)."""
    pins = dict(re.findall(r"^([a-z0-9-]+)==(\S+)$", (REPO / "constraints.txt").read_text(), re.M))
    assert {e: pins[e] for e in versions.TESTED} == versions.TESTED


@pytest.mark.parametrize("engine, version, tested", [("mujoco", "4.0.1", True), ("mujoco", "4.0.2", True),
                                                     ("mujoco", "4.1.0", False), ("pybullet", "3.3.0", False),
                                                     ("sapien", "3.0.3+cu121", True), ("sapien", "2.2.2", False)])
def test_the_tested_range_is_the_tested_release_series(engine, version, tested):
    assert versions.in_tested_range(engine, version) is tested
    note = versions.version_note(engine, version)
    assert (note is None) is tested
    if note is not None:
        assert f"{engine} {versions.TESTED[engine]}" in note and "\n" not in note


@pytest.fixture
def untested_pybullet(monkeypatch):
    pytest.importorskip("pybullet")
    real = versions.installed_version
    monkeypatch.setattr(versions, "installed_version", lambda e: "3.9.0" if e == "pybullet" else real(e))
    monkeypatch.setattr(versions, "_warned", set())


def test_an_untested_engine_prints_one_warning_line_naming_the_tested_version(untested_pybullet, tmp_path):
    o = invoke(["trial", "--object", "builtin:box", "--engine", "pybullet", "--metric", "mingf", "--fingertip",
                "point", "--json"], tmp_path)
    assert o.code == 0, o.stderr
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: ")
    assert "pybullet 3.9.0 is outside the tested range" in lines[0] and "pybullet 3.2.7" in lines[0]
    assert json.loads(o.stdout)  # the run itself went on


def test_the_tested_engine_prints_no_warning(tmp_path):
    pytest.importorskip("pybullet")
    if versions.installed_version("pybullet") != versions.TESTED["pybullet"]:
        pytest.skip("pybullet here is not the tested release")
    o = invoke(["trial", "--object", "builtin:box", "--engine", "pybullet", "--metric", "mingf", "--fingertip",
                "point", "--json"], tmp_path)
    assert o.code == 0 and o.stderr == "", o.stderr


def test_a_calibration_from_another_release_is_refused_saying_how_to_remeasure():
    curve = load_transmission("mujoco", "robotiq_2f85")
    check_measured_with(curve, curve.engine_version)  # the release it was measured with: applied
    with pytest.raises(UserError) as err:
        check_measured_with(curve, "mujoco 4.1.0")
    msg = str(err.value)
    assert "measured with mujoco 4.0.1, this is mujoco 4.1.0" in msg
    assert "gripper calibrate --engine mujoco" in msg and "pip install mujoco==4.0.1" in msg


def test_the_robotiq_hand_refuses_a_calibration_of_another_release(grippers_dir, monkeypatch, tmp_path):
    """End to end: a trial with the articulated hand in an engine that reports another release stops with
    one line before any pad force is applied."""
    pytest.importorskip("pybullet")
    from advgrasp_xsim.backends.robotiq.pybullet_hand import PyBulletRobotiqBackend

    monkeypatch.setattr(PyBulletRobotiqBackend, "version", property(lambda self: "pybullet 3.2.8"))
    args = ["trial", "--object", "builtin:box", "--engine", "pybullet", "--metric", "mingf", "--gripper-model",
            "robotiq"]
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert "measured with pybullet 3.2.7, this is pybullet 3.2.8" in line


def test_doctor_lists_engines_calibrations_folders_and_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ADVGRASP_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("ADVGRASP_OBJECTS", raising=False)
    o = invoke(["doctor", "--json"], tmp_path)
    assert o.code == 0 and o.stderr == "", o.stderr
    data = json.loads(o.stdout)
    engines = {r["engine"]: r for r in data["engines"]}
    assert set(engines) == {"pybullet", "mujoco", "sapien"}
    for name, r in engines.items():
        assert r["tested"] == versions.TESTED[name] and r["installed"] == versions.installed_version(name)
        assert r["status"] == ("not installed" if r["installed"] is None else
                               "tested" if versions.in_tested_range(name, r["installed"]) else "untested")
    assert len(data["calibrations"]) == 6
    assert data["objects"]["path"] is None and "ADVGRASP_OBJECTS" in data["objects"]["status"]
    assert data["cache"] == {"path": str(tmp_path / "cache" / "coacd"), "exists": False, "files": 0, "bytes": 0,
                             "writable": True}
    (tmp_path / "cache" / "coacd").mkdir(parents=True)
    (tmp_path / "cache" / "coacd" / "x.npz").write_bytes(b"12345")
    monkeypatch.setenv("ADVGRASP_OBJECTS", str(tmp_path / "nowhere"))
    data = json.loads(invoke(["doctor", "--json"], tmp_path).stdout)
    assert data["cache"]["files"] == 1 and data["cache"]["bytes"] == 5
    assert data["objects"]["path"] == str(tmp_path / "nowhere") and "MANIFEST" in data["objects"]["status"]


def test_doctor_warns_once_about_an_untested_engine(untested_pybullet, tmp_path):
    o = invoke(["doctor"], tmp_path)
    assert o.code == 0
    assert "untested" in o.stdout
    warnings = [ln for ln in o.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warnings) == 1 and "pybullet 3.2.7" in warnings[0]


@pytest.mark.engine
def test_a_bench_run_says_it_once_at_its_start(untested_pybullet, tmp_path):
    import sys

    sys.path.insert(0, str(REPO / "tests"))
    from runner_suite import write_suite

    suite = write_suite(tmp_path / "suite", names=("box",))
    args = ["bench", "run", "--suite", str(suite), "--store", str(tmp_path / "run.sqlite"), "--objects-dir",
            str(suite.parent / "objects"), "--engines", "pybullet", "--metrics", "hold", "--fingertip", "point",
            "--methods", "origin", "--workers", "1", "--progress", "off"]
    o = invoke(args, tmp_path)
    assert o.code == 0, o.stderr
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: pybullet 3.9.0 is outside the tested range")
