"""What the one-line errors say, and the repairs that are no longer made: strict meshes, costed requests,
validated manifests, strict JSON, atomic output folders, PyBullet's hull limit, the quiet engine import,
plain-language notes."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from advgrasp_xsim import jsonout
from advgrasp_xsim.attack import run as attack_run
from advgrasp_xsim.attack.run import AttackParams, AttackResult, attack_notes
from advgrasp_xsim.catalog import MAX_BUILTIN_FACES, estimated_faces, resolve_mesh
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import load_object, read_mesh_file
from advgrasp_xsim.outputs import atomic_dir, check_out_dir

from .corpus import box_obj
from .harness import assert_one_line_error, invoke

REPO = Path(__file__).resolve().parents[2]


def test_a_nan_vertex_is_an_error_naming_its_line_not_a_repaired_corner(tmp_path):
    p = tmp_path / "box.obj"
    p.write_text(box_obj({3: "v nan 0.05 -0.03"}))
    with pytest.raises(UserError, match=r"line 4 .*finite"):
        read_mesh_file(p)
    p.write_text(box_obj())
    assert len(read_mesh_file(p).vertices) == 8  # the same file without the NaN reads whole


def test_the_face_estimate_bounds_the_real_subdivision_and_refuses_before_building():
    import trimesh

    box = trimesh.creation.box(extents=[0.06, 0.1, 0.06])
    real, _ = resolve_mesh("builtin:box")
    assert len(real.faces) <= estimated_faces(box, 0.01) <= 4 * len(real.faces)
    assert estimated_faces(box, 1e-6) > MAX_BUILTIN_FACES
    with pytest.raises(UserError, match=r"200,000"):
        resolve_mesh("builtin:box?edge=1e-6")
    with pytest.raises(UserError, match=r"at most 2 m"):
        resolve_mesh("builtin:box?size=1e308")


@pytest.mark.parametrize("gravity, fragment", [("0,0,0", "below the minimum 0.01"),
                                               ("1e308,0,0", "above the limit 1000"),
                                               ("0,0,-inf", "finite")])
def test_meaningless_gravity_is_refused(gravity, fragment, tmp_path):
    args = ["metrics", "--object", "builtin:box", f"--gravity={gravity}"]
    assert fragment in assert_one_line_error(invoke(args, tmp_path), args, mentions="--gravity")


@pytest.mark.parametrize("args, fragment", [
    (["trial", "--metric", "maxlm", "--cap", "1"], "starts at 1 kg"),
    (["trial", "--metric", "maxlm", "--cap", "-1"], "--cap"),
    (["trial", "--metric", "maxed", "--cap", "0.5"], "starts at 1 N"),
    (["trial", "--metric", "maxed", "--directions", "100000000"], "<= 1000"),
    (["attack", "--seed", "-1"], ">= 0"),
    (["attack", "--t0", "inf"], "finite"),
    (["attack", "--epsilon", "inf"], "finite"),
    (["attack", "--lambda1", "inf"], "finite"),
    (["attack", "--alpha", "0.99999"], "above the limit 100,000"),
    (["demo", "--seed", "-1"], ">= 0"),
])
def test_request_limits_are_stated(args, fragment, tmp_path):
    extra = ["--out", str(tmp_path / "out")] if args[0] in ("attack", "demo") else []
    full = [args[0], *(["--object", "builtin:box"] if args[0] != "demo" else []), *extra, *args[1:]]
    assert fragment in assert_one_line_error(invoke(full, tmp_path), full)


def test_fingers_closing_the_same_way_or_away_are_refused_by_metrics(tmp_path):
    for closing, fragment in (([[1, 0, 0], [1, 0, 0]], "close the same way"),
                              ([[1, 0, 0], [-1, 0, 0]], "points away")):
        g = tmp_path / "g.json"
        g.write_text(json.dumps({"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]],
                                 "closing": closing}))
        args = ["metrics", "--object", "builtin:box", "--grasp", str(g)]
        assert fragment in assert_one_line_error(invoke(args, tmp_path), args)
        g.unlink()


def test_usage_errors_are_one_line_without_a_panel(tmp_path):
    for args, fragment in ((["metrics"], "Missing option '--object'"),
                           (["metrics", "--object", "builtin:box", "--mass", "abc"], "--mass needs a number"),
                           (["metrics", "--object", "builtin:box", "--colour"], "No such option: --colour"),
                           (["nosuchcommand"], "No such command")):
        err = assert_one_line_error(invoke(args, tmp_path), args)
        assert fragment in err and "╭" not in err


def test_no_arguments_prints_the_help(tmp_path):
    o = invoke([], tmp_path)
    assert o.code == 0 and "attack" in o.stdout and o.stderr == ""


def test_deep_json_is_one_line(tmp_path):
    g = tmp_path / "deep.json"
    g.write_text("[" * 200_000 + "]" * 200_000)
    args = ["metrics", "--object", "builtin:box", "--grasp", str(g)]
    assert "nested too deeply" in assert_one_line_error(invoke(args, tmp_path), args)


def test_a_manifest_that_is_not_a_list_of_entries_is_refused(tmp_path):
    root = tmp_path / "objects"
    root.mkdir()
    for data, fragment in (({"a": 1}, "JSON list"), (None, "null"), (["a"], "entry 0"),
                           ([{"name": "a"}], "mesh")):
        (root / "MANIFEST.json").write_text(json.dumps(data))
        with pytest.raises(UserError, match=fragment):
            load_object("objects:a", root)


def test_strict_json_replaces_non_finite_numbers_and_says_where():
    text = jsonout.dumps({"a": [1.0, math.inf], "b": {"c": math.nan}, "d": np.float64(2.5)})
    data = json.loads(text)  # would fail on NaN / Infinity with a strict parser below
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict constant {c}"))
    assert data == {"a": [1.0, None], "b": {"c": None}, "d": 2.5, "non_finite": {"a[1]": "inf", "b.c": "nan"}}


def test_an_output_folder_is_all_or_nothing(tmp_path):
    out = tmp_path / "deep" / "out"
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as stage:
            (stage / "a.txt").write_text("a")
            raise RuntimeError("disk full half-way")
    assert list(tmp_path.iterdir()) == []  # no staging folder, no created parents
    existing = tmp_path / "keep"
    existing.mkdir()
    (existing / "old.txt").write_text("old")
    with atomic_dir(existing) as stage:
        (stage / "new.txt").write_text("new")
    assert sorted(p.name for p in existing.iterdir()) == ["new.txt", "old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]
    with atomic_dir(tmp_path / "fresh") as stage:
        (stage / "x").write_text("x")
    mask = os.umask(0o022)
    os.umask(mask)
    assert (tmp_path / "fresh").stat().st_mode & 0o777 == 0o777 & ~mask
    with pytest.raises(UserError, match="empty"):
        check_out_dir("")


def test_a_failed_attack_write_leaves_no_file(tmp_path, monkeypatch):
    def fail_after_the_mesh(result, mesh, folder):
        mesh.export(folder / "adversarial.obj", file_type="obj")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(attack_run, "write_outputs", fail_after_the_mesh)
    out = tmp_path / "out"
    args = ["attack", "--object", "builtin:box", "--out", str(out), "--cycles", "1", "--alpha", "0.5",
            "--no-progress"]
    err = assert_one_line_error(invoke(args, tmp_path), args)
    assert "No space left" in err and not out.exists()


def test_attack_notes_say_when_lc_and_gs_move_apart():
    base = dict(lc_before=0.80, gs_before=0.0166, objective_before=1.0, objective_after=0.5, params=AttackParams())
    r = AttackResult.model_construct(**base, lc_after=0.85, gs_after=0.0120)
    assert any("LC rose" in n and "GS fell" in n and "lambda1" in n for n in attack_notes(r))
    r = AttackResult.model_construct(**base, lc_after=0.70, gs_after=0.0120)
    assert attack_notes(r) == []


def test_simulation_notes_say_when_a_hold_contradicts_the_analytic_model():
    from advgrasp_xsim.reports.demo import simulation_notes

    held = {"status": "ok", "value": 9.0, "bound": "=", "bound_value": 9.0}
    report = {"engines": {"pybullet": {}},
              "analytic": {k: {"force_closure": k == "original", "gs": 0.0 if k != "original" else 0.01,
                               "min_grip_force_n": 8.0} for k in ("original", "adversarial")},
              "simulated": {k: {"pybullet": {"mingf": {"result": held}}} for k in ("original", "adversarial")}}
    notes = simulation_notes(report)
    assert len(notes) == 1 and "adversarial object held in simulation" in notes[0] and "no force closure" in notes[0]


@pytest.mark.engine
def test_pybullet_takes_a_hull_beyond_its_vertex_limit_after_stated_decimation():
    pytest.importorskip("pybullet")
    import pybullet as pb

    from advgrasp_xsim.backends.pybullet import HULL_TOLERANCE_M, MAX_HULL_VERTICES, fit_hull

    rng = np.random.default_rng(0)
    v = rng.normal(size=(150_000, 3))
    v = 0.05 * v / np.linalg.norm(v, axis=1, keepdims=True)  # a 5 cm sphere: every point is a hull vertex
    hv, hf = fit_hull(v, np.zeros((0, 3), dtype=int), "sphere")
    import trimesh

    assert len(hv) <= MAX_HULL_VERTICES
    assert np.allclose(np.linalg.norm(hv, axis=1), 0.05)  # a subset of the sphere's own points
    hull = trimesh.Trimesh(hv, hf)
    offsets = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
    assert offsets.min() >= 0.05 - HULL_TOLERANCE_M  # the sphere lies within the stated tolerance of the hull
    cid = pb.connect(pb.DIRECT)
    try:
        assert pb.createCollisionShape(pb.GEOM_MESH, vertices=hv.tolist(), physicsClientId=cid) >= 0
    finally:
        pb.disconnect(cid)
    with pytest.raises(UserError, match="PyBullet takes at most"):
        fit_hull(v, np.zeros((0, 3), dtype=int), "sphere", tol_m=1e-9)


@pytest.mark.engine
def test_the_pybullet_banner_does_not_reach_the_user():
    pytest.importorskip("pybullet")
    r = subprocess.run([sys.executable, "-c", "import advgrasp_xsim.backends.pybullet; print('ok')"],
                       capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 0 and r.stdout == "ok\n" and r.stderr == "", (r.stdout, r.stderr)


@pytest.mark.engine
def test_a_pybullet_trial_runs_on_a_mesh_whose_hull_exceeds_the_vertex_limit(tmp_path):
    pytest.importorskip("pybullet")
    from advgrasp_xsim.backends.pybullet import MAX_HULL_VERTICES

    mesh, _ = resolve_mesh("builtin:sphere?edge=0.001")
    assert len(mesh.vertices) > MAX_HULL_VERTICES  # so the decimation path runs
    args = ["trial", "--object", "builtin:sphere?edge=0.001", "--engine", "pybullet", "--metric", "mingf", "--json"]
    o = invoke(args, tmp_path)
    assert o.code == 0, o.stderr
    assert json.loads(o.stdout)["status"] == "ok"


def test_a_hold_the_analytic_model_cannot_explain_is_said_in_words():
    from advgrasp_xsim.reports.notes import analytic_disagreement

    held = {"status": "ok", "display": "MinGF = 9 N"}
    note = analytic_disagreement("mujoco", "mingf", None, held)
    assert note is not None and "held in simulation" in note and "no contact forces" in note
    assert analytic_disagreement("mujoco", "mingf", 8.2, held) is None
    assert "not held" in analytic_disagreement("mujoco", "mingf", 8.2, {"status": "not_held_at_start"})


def test_an_output_file_is_replaced_in_one_rename_or_not_at_all(tmp_path):
    from advgrasp_xsim.outputs import atomic_file, check_out_file

    target = tmp_path / "sub" / "report.md"
    with pytest.raises(RuntimeError):
        with atomic_file(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    with atomic_file(target) as tmp:
        tmp.write_text("whole")
    assert target.read_text() == "whole" and sorted(p.name for p in target.parent.iterdir()) == ["report.md"]
    mask = os.umask(0o022)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # the usual mode, not mkstemp's private one
    with pytest.raises(UserError, match="is a directory"):
        check_out_file(tmp_path)


@pytest.mark.parametrize("args", [["metrics"],
                                  ["trial", "--object", "builtin:box", "--metric", "mingf", "--mass", "abc"],
                                  ["attack", "--object", "builtin:box", "--out", ""]])
def test_the_console_entry_point_prints_one_line_in_a_real_process(args, tmp_path):
    r = subprocess.run([sys.executable, "-c", "from advgrasp_xsim.cli import main; main()", *args],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    lines = r.stderr.splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert r.stdout == "" and list(tmp_path.iterdir()) == []


def test_a_conic_solver_failure_is_one_line(tmp_path, monkeypatch):
    import clarabel

    from advgrasp_xsim.metrics import lift

    class Stalled:
        def __init__(self, *a, **k):
            pass

        def solve(self):
            return type("Solution", (), {"status": clarabel.SolverStatus.NumericalError, "x": []})()

    monkeypatch.setattr(lift.clarabel, "DefaultSolver", Stalled)
    args = ["metrics", "--object", "builtin:box", "--gravity=0,0,-1000"]
    assert "Clarabel" in assert_one_line_error(invoke(args, tmp_path), args)


def test_bench_run_refuses_an_existing_file_that_is_not_a_store_and_leaves_it_as_it_was(tmp_path):
    """`bench run --store` creates or resumes a store (so the generic cases treat it as an output file); an
    existing file that is not SQLite is refused at parse time, before the suite is read, and never overwritten."""
    garbage = tmp_path / "notes.txt"
    garbage.write_bytes(b"my notes, not a store\n")
    args = ["bench", "run", "--suite", str(REPO / "suites" / "advgrasp20.json"), "--store", str(garbage)]
    line = assert_one_line_error(invoke(args, tmp_path), args, mentions="--store")
    assert "not a benchmark store" in line
    assert garbage.read_bytes() == b"my notes, not a store\n"


@pytest.mark.parametrize("flag, value, says", [
    ("--engines", "", "needs at least one"),
    ("--engines", " , ", "needs at least one"),
    ("--methods", "origin,nope", "unknown method 'nope'"),
    ("--families", "", "needs at least one"),
    ("--ranks", "1,0", "--ranks must be >= 1"),
    ("--ranks", "1,x", "--ranks needs integers"),
])
def test_bench_run_lists_are_checked_at_parse_time(tmp_path, flag, value, says):
    args = ["bench", "run", "--suite", str(REPO / "suites" / "advgrasp20.json"), "--store",
            str(tmp_path / "run.sqlite"), flag, value]
    line = assert_one_line_error(invoke(args, tmp_path), args, mentions=flag)
    assert says in line


def test_report_and_export_name_a_bad_store_before_reading_anything(tmp_path):
    garbage = tmp_path / "run.sqlite"
    garbage.write_bytes(b"\x00garbage")
    for args in (["report", "--store", str(garbage), "--out", str(tmp_path / "out")],
                 ["bench", "export", "--store", str(garbage), "--csv", str(tmp_path / "rows.csv")],
                 ["bench", "status", "--store", str(garbage)]):
        line = assert_one_line_error(invoke(args, tmp_path), args, mentions="--store")
        assert "not a benchmark store" in line
