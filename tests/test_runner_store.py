"""The runner's job keys, its store and the bench command's bad-input lines (no engine runs here)."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner import run as run_mod
from advgrasp_xsim.runner.jobs import Selection, Settings, plan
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
    assert all(j.depends_on in _keys(att, "attack") for j in att if j.kind == "measure" and j.spec["variant"] != "origin")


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
    monkeypatch.setattr(run_mod.importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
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
