"""The runner's job keys, its store and the bench command's bad-input lines (no engine runs here)."""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner import run as run_mod
from advgrasp_xsim.runner.jobs import Selection, Settings, hold_grip, parse_hold_force, plan
from advgrasp_xsim.runner.store import SCHEMA_VERSION, Store, load_benchmark_data, mesh_path, write_mesh
from advgrasp_xsim.suite.model import load_suite
from runner_suite import write_suite

REPO = Path(__file__).resolve().parents[1]
SEL = Selection(objects=["box", "can"], families=["dexnet"], ranks=None, methods=["origin", "alc"],
                engines=["pybullet", "mujoco"], metrics=["mingf", "hold"])


@pytest.fixture(scope="module")
def suite_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_suite(tmp_path_factory.mktemp("suite"))


def _keys(jobs, kind=None):
    return {j.key for j in jobs if kind is None or j.kind == kind}


def test_keys_are_stable_and_change_only_with_the_settings_they_depend_on(suite_file):
    suite = load_suite(suite_file)
    st = Settings()
    base = plan(suite, SEL, st)
    assert len(base) == 2 * (1 + 2 * 2 * 2) and len(_keys(base)) == len(base)  # per object: 1 attack, 8 measures
    assert _keys(plan(suite, SEL, Settings())) == _keys(base)
    # fingertip: new measurements, same attacks
    tips = plan(suite, SEL, replace(st, fingertip="point"))
    assert _keys(tips, "attack") == _keys(base, "attack")
    assert not _keys(tips, "measure") & _keys(base, "measure")
    # friction: everything (the attack's objective uses it too)
    assert not _keys(plan(suite, SEL, replace(st, mu=0.5))) & _keys(base)
    # seed: the attacks and the measurements of their meshes; the origin's measurements keep their keys
    seeded = plan(suite, SEL, replace(st, seed=1))
    origin = {j.key for j in base if j.kind == "measure" and j.spec["variant"] == "origin"}
    assert _keys(seeded) & _keys(base) == origin
    # a metric subset is a subset of the jobs
    sub = plan(suite, replace(SEL, metrics=["hold"]), st)
    assert _keys(sub) < _keys(base)
    # attack settings: attacks and the measurements waiting on them, not the origin measurements
    att = plan(suite, SEL, replace(st, attack={"cycles": 2}))
    assert origin <= _keys(att) and not (_keys(att, "attack") & _keys(base, "attack"))
    assert all(j.depends_on in _keys(att, "attack")
               for j in att if j.kind == "measure" and j.spec["variant"] != "origin")


def test_an_origin_rule_hold_reads_its_originals_mingf_in_the_same_engine(suite_file):
    suite = load_suite(suite_file)
    jobs = plan(suite, SEL, Settings())
    by_key = {j.key: j for j in jobs}
    holds = [j for j in jobs if j.spec.get("metric") == "hold"]
    assert len(holds) == 8
    for h in holds:
        ref = by_key[h.reference]
        assert (ref.spec["metric"], ref.spec["variant"], ref.spec["engine"]) == ("mingf", "origin", h.engine)
        assert ref.spec["grasp"] == h.spec["grasp"] and ref.spec["object"] == h.spec["object"]
        assert h.spec["options"]["hold_force"] == "origin:1.25" and h.spec["options"]["reference_key"] == ref.key
    # the rule is in the key of the holds only
    other = plan(suite, SEL, Settings(hold_force="origin:1.5"))
    assert _keys(other) - _keys(jobs) and {by_key[k].spec["metric"] for k in _keys(jobs) - _keys(other)} == {"hold"}
    fixed = [j for j in plan(suite, SEL, Settings(hold_force="50")) if j.spec.get("metric") == "hold"]
    assert all(j.reference is None and j.spec["options"]["grip_force_n"] == 50.0 for j in fixed)
    # an adversarial-only, hold-only selection still plans the original's MinGF it needs, once per engine
    only = plan(suite, replace(SEL, methods=["alc"], metrics=["hold"]), Settings())
    refs = [j for j in only if j.spec.get("metric") == "mingf"]
    assert {(j.spec["variant"], j.spec["engine"], j.spec["object"]["name"]) for j in refs} == {
        ("origin", e, o) for e in SEL.engines for o in SEL.objects} and len(refs) == 4
    assert {j.reference for j in only if j.spec.get("metric") == "hold"} == _keys(refs)


def test_hold_force_rules_parse_and_a_missing_original_grip_is_no_result():
    assert parse_hold_force("origin:1.25").factor == 1.25 and parse_hold_force(" 50 ").newton == 50.0
    assert parse_hold_force("origin:2").text == "origin:2" and parse_hold_force("50").text == "50"
    for bad in ("origin:0", "orign:1.25", "fifty", "-3", "origin:", "1e9"):
        with pytest.raises(ValueError, match="--hold-force"):
            parse_hold_force(bad)
    ok = {"status": "done", "bound": "=", "bound_value": 8.0}
    assert hold_grip(1.25, ok) == (10.0, "done", None)
    assert hold_grip(1.25, {"status": "done", "bound": "<=", "bound_value": 0.2})[0] == pytest.approx(0.25)
    force, status, reason = hold_grip(1.25, {"status": "done", "bound": ">", "bound_value": 50.0})
    assert force is None and status == "invalid" and "> 50 N" in reason
    assert hold_grip(1.25, {"status": "invalid", "reason": "ejected"})[1:] == (
        "invalid", "its original's MinGF is invalid: ejected")
    assert hold_grip(1.25, {"status": "failed", "reason": "boom"})[1:] == (
        "failed", "its original's MinGF failed: boom")
    assert hold_grip(1.25, None)[:2] == (None, "failed")


def test_mesh_store_is_content_addressed(tmp_path):
    store = tmp_path / "run.sqlite"
    sha = write_mesh(store, b"v 0 0 0\n")
    assert mesh_path(store, sha).read_bytes() == b"v 0 0 0\n"
    assert mesh_path(store, sha) == tmp_path / "run.sqlite.meshes" / f"{sha}.obj"
    assert write_mesh(store, b"v 0 0 0\n") == sha and len(list((tmp_path / "run.sqlite.meshes").iterdir())) == 1


def test_store_refuses_bad_files_and_newer_schemas(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database at all\n")
    with pytest.raises(UserError, match="not an SQLite database"):
        Store(junk)
    with pytest.raises(UserError, match="not an SQLite database"):
        load_benchmark_data(junk)
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(UserError, match="not a benchmark store"):
        Store(other)
    newer = tmp_path / "newer.sqlite"
    Store(newer).close()
    con = sqlite3.connect(newer)
    con.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 1,))
    con.commit()
    con.close()
    with pytest.raises(UserError, match="newer than this toolkit"):
        Store(newer)
    with pytest.raises(UserError, match="newer than this toolkit"):
        load_benchmark_data(newer)


def test_a_store_has_one_writer(tmp_path):
    s = Store(tmp_path / "a.sqlite")
    try:
        with pytest.raises(UserError, match=rf"being written by another bench run \(pid {os.getpid()}: "):
            Store(tmp_path / "a.sqlite")
    finally:
        s.close()
    Store(tmp_path / "a.sqlite").close()


def test_missing_torch_is_one_line_before_the_run(monkeypatch):
    real = run_mod.importlib.util.find_spec
    monkeypatch.setattr(run_mod.importlib.util, "find_spec",
                        lambda name, *a: None if name == "torch" else real(name, *a))
    with pytest.raises(UserError, match="needs PyTorch: pip install torch"):
        run_mod.check_classifier("pointnetgpd")
    run_mod.check_classifier(None)
    with pytest.raises(UserError, match="not found"):
        run_mod.check_classifier("no_such_module_here:score")


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": f"{REPO}:{REPO / 'tests'}", "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", *args], capture_output=True,
                          text=True, env=env, timeout=120)


def _one_error_line(r: subprocess.CompletedProcess, text: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], r.stderr


def test_bad_inputs_end_in_one_line(tmp_path, suite_file):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("hello\n")
    _one_error_line(_cli("status", "--store", str(junk)), "not an SQLite database")
    objects = suite_file.parent / "objects"
    common = ["--suite", str(suite_file), "--objects-dir", str(objects), "--engines", "pybullet"]
    _one_error_line(_cli("run", *common, "--store", str(junk)), "not an SQLite database")
    newer = tmp_path / "newer.sqlite"
    Store(newer).close()
    con = sqlite3.connect(newer)
    con.execute("UPDATE schema_version SET version = 99")
    con.commit()
    con.close()
    _one_error_line(_cli("run", *common, "--store", str(newer)), "newer than this toolkit")
    _one_error_line(_cli("run", *common, "--store", str(tmp_path / "x.sqlite"), "--quick", "--objects", "box"),
                    "--quick fixes")
    _one_error_line(_cli("export", "--store", str(newer), "--csv", str(tmp_path / "a.csv"), "--parquet",
                         str(tmp_path / "b.pq")), "exactly one of")
    # a suite whose mesh changed since it was built
    changed = tmp_path / "changed"
    suite2 = write_suite(changed, names=("box",))
    with open(changed / "objects" / "box" / "mesh.obj", "a") as f:
        f.write("# edited\n")
    _one_error_line(_cli("run", "--suite", str(suite2), "--objects-dir", str(changed / "objects"), "--engines",
                         "pybullet", "--store", str(tmp_path / "y.sqlite")), "not the mesh this suite was built on")
    assert not (tmp_path / "y.sqlite").exists()


def test_pointnetgpd_gets_two_finger_grasps_only_a_plugin_gets_every_grasp():
    suite = load_suite(Path(__file__).resolve().parents[1] / "suites" / "advgrasp20.json")
    sel = Selection(objects=["banana"], families=["dexnet", "gendex"], ranks=[1], methods=["origin", "alc"],
                    engines=["pybullet"], metrics=["hold"])

    def grippers(classifier: str) -> list[str]:
        jobs = plan(suite, sel, replace(Settings(), classifier=classifier))
        return sorted(j.spec["grasp"]["grasp"]["gripper"] for j in jobs if j.kind == "classify")

    assert grippers("pointnetgpd") == ["two_finger", "two_finger"]  # origin and alc of the dexnet grasp
    assert grippers("runner_fake_classifier:score") == ["three_finger", "three_finger", "two_finger", "two_finger"]


def test_pose_samples_are_rigid_paired_perturbations_and_keep_the_nominal_keys(suite_file):
    import numpy as np

    suite = load_suite(suite_file)
    base = plan(suite, SEL, Settings())
    posed = plan(suite, SEL, Settings(pose_samples=2))
    assert _keys(base) < _keys(posed)
    extra = [j for j in posed if j.key not in _keys(base)]
    protocol = [j for j in base if j.kind == "measure" and j.spec["metric"] != "hold"]
    assert len(extra) == 2 * len(protocol) and all(j.spec["metric"] != "hold" for j in extra)
    by_slot = {}
    for j in extra:
        s = j.spec
        by_slot.setdefault((s["object"]["name"], s["pose_sample"]["index"]), set()).add(
            json.dumps(s["grasp"]["grasp"], sort_keys=True))
        nominal = next(b for b in protocol if b.spec["object"] == s["object"] and b.spec["variant"] == s["variant"]
                       and b.spec["engine"] == s["engine"] and b.spec["metric"] == s["metric"])
        a, b = np.asarray(nominal.spec["grasp"]["grasp"]["contacts"]), np.asarray(s["grasp"]["grasp"]["contacts"])
        # rigid: the contacts keep their distances; the centroid moves by millimetres, not centimetres
        assert np.allclose(np.linalg.norm(a[0] - a[1]), np.linalg.norm(b[0] - b[1]))
        assert 0 < np.linalg.norm(a.mean(axis=0) - b.mean(axis=0)) < 0.02
        assert s["pose_sample"]["sigma_m"] == 0.003 and s["pose_sample"]["sigma_deg"] == 3.0
    # one pose per (grasp, index), the same for every variant and engine; two indices differ
    assert all(len(v) == 1 for v in by_slot.values())
    assert by_slot[("box", 1)] != by_slot[("box", 2)]


def test_classifier_keys_hold_the_shipped_weights(tmp_path, monkeypatch):
    """Retrained PointNetGPD weights give new classifier keys (a resumed store never mixes two networks'
    verdicts); a user's classifier has no weights field, and the record names the weights it was scored with."""
    from advgrasp_xsim.dnn import api
    from advgrasp_xsim.runner.jobs import Selection, Settings, plan
    from advgrasp_xsim.runner.run import build_record
    from advgrasp_xsim.suite.model import load_suite

    suite = load_suite(Path(__file__).resolve().parents[1] / "suites" / "advgrasp20.json")
    sel = Selection(objects=["banana"], families=["dexnet"], ranks=[1], methods=["origin"], engines=["pybullet"],
                    metrics=["mingf"])

    def classify_job(classifier):
        (job,) = [j for j in plan(suite, sel, Settings(classifier=classifier)) if j.kind == "classify"]
        return job

    shipped = classify_job("pointnetgpd")
    assert shipped.spec["weights_sha256"] == hashlib.sha256(api.WEIGHTS_PATH.read_bytes()).hexdigest()
    other = tmp_path / "pointnetgpd.pt"
    other.write_bytes(api.WEIGHTS_PATH.read_bytes() + b"\0")
    monkeypatch.setattr(api, "WEIGHTS_PATH", other)
    retrained = classify_job("pointnetgpd")
    assert retrained.key != shipped.key and retrained.spec["weights_sha256"] != shipped.spec["weights_sha256"]
    assert "weights_sha256" not in classify_job("tests.runner_fake_classifier:score").spec
    rec = build_record(retrained, {"status": "done", "reason": None, "record": {"score": 0.7, "good": True}}, None)
    assert rec["weights_sha256"] == retrained.spec["weights_sha256"]
