"""Faults during a benchmark run, small versions of benchmarks/bench_faults.py: the store's file system
filling, the mesh directory and the decomposition cache becoming unwritable, workers killed from outside,
and a second run on a store being written. No finished job is lost, a run that cannot go on stops with one
line, a resume finishes the rest, and `bench status` says what happened."""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from advgrasp_xsim.runner import store as store_mod
from advgrasp_xsim.runner.store import Store, StoreWriteError, load_benchmark_data, write_mesh

from .harness import assert_one_line_error, invoke

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))
from runner_suite import write_suite  # noqa: E402

#: four measurements (box and can, hold and MinGF, PyBullet point tips, no attack, no classifier): seconds
ARGS = ["--engines", "pybullet", "--metrics", "mingf,hold", "--fingertip", "point", "--methods", "origin",
        "--workers", "2", "--progress", "off"]


def _run_args(suite: Path, store: Path) -> list[str]:
    return ["bench", "run", "--suite", str(suite), "--store", str(store),
            "--objects-dir", str(suite.parent / "objects"), *ARGS]


def _one_line(o, args: list[str]) -> str:
    """The promise for a run that cannot go on: exit 2 and one `error:` line (the store it kept stays)."""
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    assert o.code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (args, o.stderr)
    return lines[0]


def _query(store: Path, sql: str) -> dict:
    con = sqlite3.connect(store)
    try:
        return dict(con.execute(sql).fetchall())
    finally:
        con.close()


def _states(store: Path) -> dict[str, int]:
    return _query(store, "SELECT status, count(*) FROM jobs GROUP BY status")


def _results(store: Path) -> dict[str, str]:
    return _query(store, "SELECT key, record FROM results")


@pytest.fixture
def suite(tmp_path: Path) -> Path:
    pytest.importorskip("pybullet")
    return write_suite(tmp_path / "suite")


@pytest.mark.engine
def test_a_full_store_stops_the_run_with_one_line_keeps_what_it_had_and_a_resume_finishes(suite, tmp_path,
                                                                                          monkeypatch):
    """SQLite's own full-disk error (a page limit on the writer's connection, as a full file system gives)
    two commits into the run."""
    store = tmp_path / "run.sqlite"
    real_init = Store.__init__
    commits = {"left": 2}

    def filling_init(self, path):
        real_init(self, path)
        real_finish = self.finish

        def finish(key, kind, record):
            if commits["left"] == 0:
                pages = self.con.execute("PRAGMA page_count").fetchone()[0]
                self.con.execute(f"PRAGMA max_page_count = {pages}")  # the file system is now full
            commits["left"] -= 1
            real_finish(key, kind, record)

        self.finish = finish

    monkeypatch.setattr(store_mod.Store, "__init__", filling_init)
    args = _run_args(suite, store)
    line = _one_line(invoke(args, tmp_path), args)
    assert "database or disk is full" in line and "every finished job is kept" in line
    kept = _results(store)
    assert len(kept) == 2 and _states(store).get("done") == 2
    status = json.loads(invoke(["bench", "status", "--store", str(store), "--json"], tmp_path).stdout)
    assert status["writer"] is None
    assert len(status["runs"]) == 1 and status["runs"][0]["finished_at"] is None
    end = status["runs"][0]["end"]  # the note fits when the last page has room for it, else no end is recorded
    assert ("database or disk is full" in end) if end.startswith("stopped") else end.startswith("no end recorded")
    monkeypatch.setattr(store_mod.Store, "__init__", real_init)
    o = invoke(args, tmp_path)
    assert o.code == 0, o.stderr
    assert _states(store) == {"done": 4}
    after = _results(store)
    assert {k: after[k] for k in kept} == kept  # the jobs finished before the fault were not run again
    runs = json.loads(invoke(["bench", "status", "--store", str(store), "--json"], tmp_path).stdout)["runs"]
    assert [r["end"].split(" ")[0] for r in runs][1:] == ["finished"]


@pytest.mark.engine
def test_a_store_that_fails_with_room_left_for_the_note_says_why_in_status(suite, tmp_path, monkeypatch):
    """An I/O error on one commit (the database still takes the small note afterwards): the run stops, and
    `bench status` names the cause."""
    store = tmp_path / "run.sqlite"
    real_finish = Store.finish
    calls = {"n": 0}

    def failing_finish(self, key, kind, record):
        calls["n"] += 1
        if calls["n"] == 2:
            raise store_mod._write_error(self.path, sqlite3.OperationalError("disk I/O error"))
        return real_finish(self, key, kind, record)

    monkeypatch.setattr(store_mod.Store, "finish", failing_finish)
    args = _run_args(suite, store)
    line = _one_line(invoke(args, tmp_path), args)
    assert "disk I/O error" in line
    assert _states(store).get("done") == 1
    status = json.loads(invoke(["bench", "status", "--store", str(store), "--json"], tmp_path).stdout)
    end = status["runs"][-1]["end"]
    assert end.startswith("stopped after") and "disk I/O error" in end
    assert "disk I/O error" in invoke(["bench", "status", "--store", str(store)], tmp_path).stdout


def test_write_mesh_into_an_unwritable_directory_is_a_store_write_error(tmp_path):
    store = tmp_path / "run.sqlite"
    (tmp_path / "run.sqlite.meshes").write_text("a file where the mesh directory goes")
    with pytest.raises(StoreWriteError,
                       match=r"cannot write the store .*run.sqlite.meshes: .*; every finished job is kept"):
        write_mesh(store, b"v 0 0 0\n")


def test_an_unwritable_decomposition_cache_only_costs_time(tmp_path, monkeypatch):
    import trimesh

    from advgrasp_xsim.backends import decomposition
    from advgrasp_xsim.objects import from_mesh

    (tmp_path / "afile").write_text("x")
    monkeypatch.setenv("ADVGRASP_CACHE", str(tmp_path / "afile"))  # cache dir under a file: mkdir fails, even as root
    monkeypatch.setattr(decomposition, "_run_coacd", lambda mesh, t: [decomposition._hull(mesh.vertices[:8])])
    a = trimesh.creation.box(extents=(0.06, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.06, 0.02))
    b.apply_translation((0.02, 0.02, 0.0))
    obj = from_mesh(trimesh.boolean.union([a, b], engine="manifold"), name="ell")  # not convex
    pieces = decomposition.convex_pieces(obj)
    assert pieces.method == "coacd" and pieces.cache_file is None and len(pieces.hulls) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_a_second_run_on_a_store_being_written_is_refused_naming_the_process(suite, tmp_path):
    store = tmp_path / "run.sqlite"
    holder = Store(store)
    try:
        args = _run_args(suite, store)
        line = assert_one_line_error(invoke(args, tmp_path), args)
        assert f"being written by another bench run (pid {os.getpid()}: " in line
        status = json.loads(invoke(["bench", "status", "--store", str(store), "--json"], tmp_path).stdout)
        assert status["writer"].startswith(f"pid {os.getpid()}: ")
    finally:
        holder.close()
    assert json.loads(invoke(["bench", "status", "--store", str(store), "--json"], tmp_path).stdout)["writer"] is None


def test_a_worker_dead_before_its_job_arrives_fails_that_job_not_the_run(tmp_path):
    from advgrasp_xsim.runner.executors import LocalExecutor

    ex = LocalExecutor(1, tmp_path / "run.sqlite", timeout_s=None)
    try:
        deadline = time.monotonic() + 120
        while not ex.idle() and time.monotonic() < deadline:
            ex.wait(0.2)
        assert ex.idle(), "the worker never started"
        ex.pool.workers[0].proc.kill()
        ex.pool.workers[0].proc.join()
        ex.start(0, "job-1", {"kind": "measure"})
        out = ex.wait(0.1)
        assert [k for k, _ in out] == ["job-1"]
        assert out[0][1]["status"] == "failed" and "SIGKILL" in out[0][1]["reason"]
        assert "before the job started" in out[0][1]["reason"]
        assert ex.pool.workers[0].proc.is_alive() and ex.busy() == 0  # a fresh worker took the slot
    finally:
        ex.close()


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(x) for x in text]
    return out


@pytest.mark.engine
def test_workers_killed_from_outside_lose_no_finished_job_and_a_resume_finishes(suite, tmp_path):
    """A random worker SIGKILLed 1.5 s and 3 s into the run (two kills: the benchmark kills for minutes): the
    run ends normally with the killed jobs failed (their reason says so), and a resume makes everything done."""
    store = tmp_path / "run.sqlite"
    env = {**os.environ, "PYTHONPATH": f"{REPO}:{REPO / 'tests'}"}
    cmd = [sys.executable, "-m", "advgrasp_xsim.cli", *_run_args(suite, store)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    rng, kills, seen = random.Random(3), 0, 0
    try:
        while p.poll() is None:
            time.sleep(1.5 if kills < 2 else 0.2)
            kids = [k for k in _children(p.pid) if k != p.pid]
            workers = [k for k in kids if b"resource_tracker" not in Path(f"/proc/{k}/cmdline").read_bytes()]
            if workers and kills < 2 and p.poll() is None:
                try:
                    os.kill(rng.choice(workers), signal.SIGKILL)
                    kills += 1
                except ProcessLookupError:
                    pass
            if store.exists():
                now = len(_results(store))
                assert now >= seen  # nothing committed is ever lost
                seen = now
    finally:
        if p.poll() is None:
            p.kill()
        _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err[-2000:]
    assert kills >= 1
    states = _states(store)
    assert sum(states.values()) == 4 and set(states) <= {"done", "failed"}
    d = load_benchmark_data(store)
    for m in d.measurements:
        if m.status == "failed":
            assert "worker process died from SIGKILL" in (m.reason or "")
    r = subprocess.run([*cmd], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert _states(store) == {"done": 4}
