"""`suite build | show | grasp` end to end on a small objects directory made of built-in solids.

The build runs real PyBullet lift trials (MuJoCo / SAPIEN recording is off to keep the test short); the
same seed must give the same suite whatever the number of worker processes, and every bad input must end
in one `error:` line with exit code 2.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from advgrasp_xsim import catalog
from advgrasp_xsim.models import Grasp, load_json_model
from advgrasp_xsim.suite.build import build_suite, resolve_objects, write_suite
from advgrasp_xsim.suite.model import FAMILIES, load_suite, verify_meshes
from advgrasp_xsim.suite.settings import LiftSettings, SuiteSettings

CLI = [sys.executable, "-m", "advgrasp_xsim.cli"]
SOLIDS = {"cube": "builtin:box?size=0.05,0.07,0.06", "can": "builtin:cylinder?radius=0.03&height=0.1"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=600)


def one_error_line(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    # progress lines of a build may come first; the error is one line and the last
    assert len(errors) == 1 and lines[-1] == errors[0], r.stderr
    assert "Traceback" not in r.stderr
    return errors[0]


@pytest.fixture(scope="module")
def objdir(tmp_path_factory) -> Path:
    """An objects directory with a MANIFEST.json, holding two built-in solids exported as OBJ files."""
    root = tmp_path_factory.mktemp("objects")
    manifest = []
    for name, src in SOLIDS.items():
        mesh, _ = catalog.resolve_mesh(src)
        (root / name).mkdir()
        mesh.export(root / name / "mesh.obj")
        manifest.append({"name": name, "mesh": f"{name}/mesh.obj"})
    (root / "MANIFEST.json").write_text(json.dumps(manifest))
    return root


@pytest.fixture(scope="module")
def built(objdir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("suite") / "s.json"
    r = run("suite", "build", "--objects-dir", str(objdir), "--out", str(out), "--seed", "3", "--workers", "2",
            "--record-engines", "none", "--max-trials", "8")
    assert r.returncode == 0, r.stderr
    assert "cube:" in r.stderr and "can:" in r.stderr  # plain progress lines when not a terminal
    return out


def test_built_suite_holds_pinned_objects_and_held_diverse_grasps(built, objdir):
    suite = load_suite(built)
    verify_meshes(suite, objdir)
    assert [o.name for o in suite.objects] == list(SOLIDS) and suite.seed == 3
    assert "suite build" in suite.command and "--seed 3" in suite.command
    s = suite.settings
    for key in ("dexnet", "graspnet", "gendex", "diversity", "collision", "lift"):
        assert key in s
    for o in suite.objects:
        assert o.mesh_file == f"{o.name}/mesh.obj" and o.mass_kg == 1.0
        for f in FAMILIES:
            gs = o.family_grasps(f)
            kept = len(gs)
            short = [x for x in o.shortfalls if x.family == f]
            assert (kept == 5 and not short) or (short and short[0].kept == kept)
            assert [g.rank for g in gs] == list(range(1, kept + 1))
            assert o.candidates[f]["held"] == kept and o.candidates[f]["trials"] <= 8
            for g in gs:
                assert g.holds["pybullet"].status == "held" and g.analytic["force_closure"]
                assert set(g.holds) == {"pybullet"}
    text = built.read_text()
    assert "NaN" not in text and "Infinity" not in text


def test_same_seed_same_suite_whatever_the_workers(built, objdir, tmp_path):
    # the CLI built cube and can in two worker processes; cube alone, in this process, must come out the same
    settings = SuiteSettings(lift=LiftSettings(record_engines=(), max_trials_per_family=8))
    again, _ = build_suite(resolve_objects(["cube"], objdir), objdir, 3, settings, "x", workers=1)
    write_suite(again, tmp_path / "again.json")
    mine = json.loads((tmp_path / "again.json").read_text())["objects"][0]
    theirs = json.loads(built.read_text())["objects"][0]
    assert mine == theirs


def test_show_and_grasp_write_a_grasp_file_other_commands_accept(built, objdir, tmp_path):
    r = run("suite", "show", str(built), "--objects-dir", str(objdir), "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert len(rows) == 2 * len(FAMILIES) and all(row["holds"]["mujoco"] == "-" for row in rows)
    r = run("suite", "show", str(built), "--objects-dir", str(objdir))
    assert r.returncode == 0 and "graspnet" in r.stdout
    suite = load_suite(built)
    g = suite.objects[0].family_grasps("dexnet")[0]
    out = tmp_path / "g.json"
    r = run("suite", "grasp", str(built), "cube", "dexnet", "1", "--out", str(out), "--objects-dir", str(objdir))
    assert r.returncode == 0, r.stderr
    assert load_json_model(Grasp, out) == g.grasp
    r = run("metrics", "--object", str(objdir / "cube" / "mesh.obj"), "--grasp", str(out), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["gs"] == pytest.approx(g.analytic["gs"], rel=1e-6)


def test_a_suite_for_other_meshes_is_refused(built, objdir, tmp_path):
    other = tmp_path / "objects"
    other.mkdir()
    (other / "MANIFEST.json").write_text((objdir / "MANIFEST.json").read_text())
    for name, src in SOLIDS.items():
        mesh, _ = catalog.resolve_mesh(src)
        mesh.apply_scale(1.01)  # a slightly different scan
        (other / name).mkdir()
        mesh.export(other / name / "mesh.obj")
    for cmd in (["show", str(built)], ["grasp", str(built), "can", "gendex", "1", "--out", str(tmp_path / "g.json")]):
        line = one_error_line(run("suite", *cmd, "--objects-dir", str(other)))
        assert "sha256 differs" in line
    assert not (tmp_path / "g.json").exists()


def test_truncated_or_hand_edited_suites_are_refused(built, objdir, tmp_path):
    text = built.read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(text[: len(text) // 2])
    assert "not valid JSON" in one_error_line(run("suite", "show", str(bad), "--objects-dir", str(objdir)))
    data = json.loads(text)
    edits = {
        "rank": lambda d: d["objects"][0]["grasps"][0].update(rank=0),
        "gripper": lambda d: d["objects"][0]["grasps"][0].update(family="gendex"),
        "version": lambda d: d.update(version=99),
        "duplicate": lambda d: d["objects"].append(d["objects"][0]),
        "sha": lambda d: d["objects"][1].update(mesh_sha256="zz"),
    }
    for what, edit in edits.items():
        d = json.loads(text)
        edit(d)
        bad.write_text(json.dumps(d))
        line = one_error_line(run("suite", "show", str(bad), "--objects-dir", str(objdir)))
        assert ("version 99" in line) if what == "version" else ("invalid suite" in line), (what, line)
    line = one_error_line(run("suite", "grasp", str(built), "cube", "dexnet", "9", "--out", str(tmp_path / "g"),
                              "--objects-dir", str(objdir)))
    assert "no dexnet grasp of rank 9" in line
    del data


def test_build_refuses_bad_objects(objdir, tmp_path):
    out = tmp_path / "s.json"
    line = one_error_line(run("suite", "build", "--objects-dir", str(objdir), "--objects", "cube,mustard_bottle",
                              "--out", str(out)))
    assert "mustard_bottle" in line and "MANIFEST.json" in line
    # far wider than either gripper opens: no family finds a grasp
    line = one_error_line(run("suite", "build", "--objects", "builtin:box?size=0.3,0.3,0.3&edge=0.05",
                              "--out", str(out), "--record-engines", "none", "--workers", "1"))
    assert "no valid grasp in any family" in line
    assert not out.exists()
