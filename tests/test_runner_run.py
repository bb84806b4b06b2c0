"""`bench run` end to end on a tiny suite (a box and a cylinder, one grasp each, PyBullet, point tips):
resume after kill -9, crashed and hung jobs, a changed setting, local vs Ray, export round trip."""

from __future__ import annotations

import csv
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from advgrasp_xsim.runner.store import load_benchmark_data, mesh_path
from runner_suite import write_suite

pytestmark = pytest.mark.engine
pytest.importorskip("pybullet")

REPO = Path(__file__).resolve().parents[1]
ARGS = ["--engines", "pybullet", "--metrics", "mingf,hold", "--fingertip", "point", "--methods", "origin,alc",
        "--attack-cycles", "1", "--attack-alpha", "0.8", "--workers", "2", "--progress", "plain",
        "--classifier", "runner_fake_classifier:score"]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "ADVGRASP_BENCH_FAULT"}
    env["PYTHONPATH"] = f"{REPO}:{REPO / 'tests'}"
    env.update(extra)
    return env


def _cmd(suite: Path, store: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "advgrasp_xsim.cli", "bench", "run", "--suite", str(suite), "--store", str(store),
            "--objects-dir", str(suite.parent / "objects"), *ARGS, *extra]


def _run(suite: Path, store: Path, *extra: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    r = subprocess.run(_cmd(suite, store, *extra), capture_output=True, text=True, env=env or _env(), timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return r


def _rows(store: Path) -> dict[str, tuple]:
    """What must not depend on how the run went: per job key, status and every measured number."""
    d = load_benchmark_data(store)
    out: dict[str, tuple] = {}
    for a in d.attacks:
        out[a.key] = (a.status, a.mesh_sha256, a.lc_after, a.gs_after, a.evaluations)
    for m in d.measurements:
        out[m.key] = (m.status, m.variant, m.metric, m.value, m.bound, m.held, m.trials, m.mesh_sha256)
    for c in d.classifications:
        out[c.key] = (c.status, c.variant, c.score, c.good)
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The tiny suite and an uninterrupted run of it (2 attacks, 8 measurements, 4 classifier jobs)."""
    root = tmp_path_factory.mktemp("bench")
    suite = write_suite(root)
    store = root / "base.sqlite"
    _run(suite, store)
    return suite, store


def test_uninterrupted_run_records_every_job(tiny):
    suite, store = tiny
    d = load_benchmark_data(store)
    assert d.jobs_by_status == {"done": 14}
    assert len(d.attacks) == 2 and len(d.measurements) == 8 and len(d.classifications) == 4
    for a in d.attacks:
        assert mesh_path(store, a.mesh_sha256).is_file() and a.chamfer_m is not None and a.result["method"] == "alc"
    for sha in d.origin_meshes.values():
        assert mesh_path(store, sha).is_file()
    for m in d.measurements:
        assert m.engine_version.startswith("pybullet") and m.package_version and m.settings_hash
        expected_sha = d.origin_meshes[m.grasp.object] if m.variant == "origin" else next(
            a.mesh_sha256 for a in d.attacks if a.key == m.attack_key)
        assert m.mesh_sha256 == expected_sha
        # the engine saw the attack's surface where the fingers touch it (the origin: its own pieces)
        assert m.collision == ("convex" if m.variant == "origin" else "contact-exact") and m.collision_pieces >= 1
        if m.metric == "mingf":
            assert m.value is not None and 5.0 < m.value < 20.0 and m.analytic is not None
        else:
            assert m.held is not None and m.protocol_status in ("held", "slipped") and m.trials == 1
            origin_mingf = next(o.value for o in d.measurements if o.metric == "mingf" and o.variant == "origin"
                                and o.grasp == m.grasp)
            assert m.hold_force == "origin:1.25" and m.grip_force_n == pytest.approx(1.25 * origin_mingf)
            if m.variant == "origin":  # 1.25 x its own MinGF lifts the original
                assert m.held is True and m.protocol_status == "held"
    # a resumed run of a finished store runs nothing and changes nothing
    before = _rows(store)
    r = _run(suite, store)
    assert "finished: 14 jobs, 14 done" in r.stdout
    assert _rows(store) == before


def _finished(store: Path) -> int:
    if not store.is_file():
        return 0
    try:
        con = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT count(*) FROM results").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_kill_9_at_random_moments_then_resume_gives_the_same_rows(tiny, tmp_path):
    """Three kills, each at a random moment after a random number of further jobs has been committed (so each
    one interrupts work in progress), then a resume; the store must equal the uninterrupted run's."""
    suite, base = tiny
    store = tmp_path / "killed.sqlite"
    rng = random.Random(7)
    seen, partial = 0, []
    for _ in range(3):
        target = min(seen + rng.randint(1, 3), 8)
        p = subprocess.Popen(_cmd(suite, store), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env())
        t0 = time.monotonic()
        while _finished(store) < target and p.poll() is None and time.monotonic() - t0 < 300:
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 0.3))
        p.send_signal(signal.SIGKILL)
        p.wait()
        con = sqlite3.connect(store)
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        con.close()
        now = _finished(store)
        assert now >= seen  # nothing committed is ever lost
        seen = now
        partial.append(0 < now < 14)
    assert any(partial)  # the kills did interrupt work in progress
    _run(suite, store)
    con = sqlite3.connect(store)
    n_results, n_keys = con.execute("SELECT count(*), count(DISTINCT key) FROM results").fetchone()
    states = dict(con.execute("SELECT status, count(*) FROM jobs GROUP BY status").fetchall())
    con.close()
    assert n_results == n_keys == 14 and states == {"done": 14}
    assert _rows(store) == _rows(base)


def test_crashed_raising_and_hung_jobs_are_failed_with_their_reason_and_rerun_later(tiny, tmp_path):
    suite, base = tiny
    store = tmp_path / "faults.sqlite"
    faults = ";".join(["measure box dexnet#1 origin pybullet mingf:raise",
                       "measure box dexnet#1 origin pybullet hold:segv",
                       "measure can dexnet#1 origin pybullet mingf:exit",
                       "measure can dexnet#1 origin pybullet hold:hang"])
    # an absolute grip: every hold runs whatever its original's MinGF did
    _run(suite, store, "--methods", "origin", "--timeout", "12", "--hold-force", "50",
         env=_env(ADVGRASP_BENCH_FAULT=faults))
    d = load_benchmark_data(store)
    by = {(m.grasp.object, m.metric): m for m in d.measurements}
    assert by[("box", "mingf")].status == "failed" and "RuntimeError: injected fault" in by[("box", "mingf")].reason
    assert by[("box", "hold")].status == "failed" and "SIGSEGV" in by[("box", "hold")].reason
    assert by[("can", "mingf")].status == "failed" and "exited with code 3" in by[("can", "mingf")].reason
    assert by[("can", "hold")].status == "failed" and "timed out after 12 s" in by[("can", "hold")].reason
    assert len(d.classifications) == 2 and all(c.status == "done" for c in d.classifications)
    status = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", "status", "--store", str(store),
                             "--json"], capture_output=True, text=True, env=_env(), check=True)
    data = json.loads(status.stdout)
    assert data["groups"]["measure|pybullet|origin"] == {"failed": 4}
    assert {f["reason"] for f in data["failures"]} >= {by[("box", "hold")].reason}
    # without the faults, a resumed run re-runs exactly the failed jobs and matches the clean run
    _run(suite, store, "--methods", "origin", "--hold-force", "50")
    again = {k: v for k, v in _rows(store).items()}
    clean = {k: v for k, v in _rows(base).items() if k in again}
    assert len(again) == 6 and len(clean) == 4 and {k: v for k, v in again.items() if k in clean} == clean
    assert [m.held for m in load_benchmark_data(store).measurements if m.metric == "hold"] == [True, True]


def test_an_origin_rule_hold_waits_on_its_originals_mingf_and_records_why_it_has_none(tiny, tmp_path):
    suite, base = tiny
    store = tmp_path / "ref.sqlite"
    _run(suite, store, "--methods", "origin", "--metrics", "hold",
         env=_env(ADVGRASP_BENCH_FAULT="measure box dexnet#1 origin pybullet mingf:raise"))
    d = load_benchmark_data(store)
    by = {(m.grasp.object, m.metric): m for m in d.measurements}
    assert set(by) == {(o, k) for o in ("box", "can") for k in ("mingf", "hold")}  # the MinGF it needs was planned
    assert by[("box", "hold")].status == "failed" and by[("box", "hold")].held is None
    assert by[("box", "hold")].reason.startswith("its original's MinGF failed: RuntimeError: injected fault")
    can = by[("can", "hold")]
    assert can.status == "done" and can.grip_force_n == pytest.approx(1.25 * by[("can", "mingf")].value)
    # without the fault the resumed run measures the MinGF, then the hold that waited on it
    _run(suite, store, "--methods", "origin", "--metrics", "hold")
    box = {m.metric: m for m in load_benchmark_data(store).measurements if m.grasp.object == "box"}
    assert box["mingf"].status == "done" and box["hold"].status == "done"
    assert box["hold"].grip_force_n == pytest.approx(1.25 * box["mingf"].value)


def test_changing_one_setting_reruns_only_the_affected_jobs(tiny, tmp_path):
    suite, base = tiny
    store = tmp_path / "copy.sqlite"
    shutil.copy(base, store)
    shutil.copytree(base.with_name(base.name + ".meshes"), store.with_name(store.name + ".meshes"))
    con = sqlite3.connect(store)
    stamps = dict(con.execute("SELECT key, finished_at FROM results").fetchall())
    con.close()
    r = _run(suite, store, "--metrics", "mingf,hold,maxlm")  # adds one metric: 4 new jobs, nothing else runs
    assert "finished: 18 jobs, 18 done" in r.stdout
    con = sqlite3.connect(store)
    after = dict(con.execute("SELECT key, finished_at FROM results").fetchall())
    metrics = dict(con.execute("SELECT key, metric FROM jobs").fetchall())
    con.close()
    assert set(after) - set(stamps) == {k for k, m in metrics.items() if m == "maxlm"}
    assert len(set(after) - set(stamps)) == 4
    assert all(after[k] == t for k, t in stamps.items())  # no finished job was run again


def test_a_fresh_decomposition_reruns_only_the_adversarial_measurements(tiny, tmp_path):
    suite, base = tiny
    store = tmp_path / "coacd.sqlite"
    shutil.copy(base, store)
    shutil.copytree(base.with_name(base.name + ".meshes"), store.with_name(store.name + ".meshes"))
    before = {m.key for m in load_benchmark_data(store).measurements}
    r = _run(suite, store, "--collision", "coacd")
    assert "finished: 14 jobs, 14 done" in r.stdout  # the selection; of it only 4 measurements were new
    d = load_benchmark_data(store)
    new = [m for m in d.measurements if m.key not in before]
    assert len(new) == 4 and {m.variant for m in new} == {"alc"}
    assert all(m.collision in ("convex", "coacd") for m in new)


def test_export_round_trips(tiny, tmp_path):
    suite, store = tiny
    out = tmp_path / "rows.csv"
    subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", "export", "--store", str(store), "--csv",
                    str(out)], check=True, env=_env(), capture_output=True)
    with open(out, newline="") as f:
        rows = {r["key"]: r for r in csv.DictReader(f)}
    ms = load_benchmark_data(store).measurements
    assert len(rows) == len(ms) == 8
    for m in ms:
        r = rows[m.key]
        assert (r["object"], r["family"], int(r["rank"]), r["variant"], r["engine"], r["metric"], r["mode"],
                r["fingertip"], r["status"]) == (m.grasp.object, m.grasp.family, m.grasp.rank, m.variant, m.engine,
                                                 m.metric, m.mode, m.fingertip, m.status)
        assert float(r["mu"]) == m.contact_model["mu"] and json.loads(r["contact_model"]) == m.contact_model
        assert (float(r["value"]) if r["value"] else None) == m.value
        assert json.loads(r["result"]) == m.result and r["held"] == ("" if m.held is None else str(m.held))
        assert r["hold_force"] == ("origin:1.25" if m.metric == "hold" else "")
    try:
        import pyarrow.parquet as pq
    except ImportError:
        r = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", "export", "--store", str(store),
                            "--parquet", str(tmp_path / "rows.parquet")], env=_env(), capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.strip() == (
            'error: --parquet needs pyarrow: pip install pyarrow (or pip install -e ".[parquet]")')
    else:  # pragma: no cover - pyarrow not installed here
        subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", "export", "--store", str(store),
                        "--parquet", str(tmp_path / "rows.parquet")], env=_env(), check=True, capture_output=True)
        table = pq.read_table(tmp_path / "rows.parquet").to_pylist()
        assert {r["key"]: r["value"] for r in table} == {m.key: m.value for m in ms}


def test_ray_executor_gives_the_same_rows_as_local(tiny, tmp_path):
    ray = pytest.importorskip("ray")
    suite, base = tiny
    from advgrasp_xsim.runner.jobs import Selection, Settings
    from advgrasp_xsim.runner.run import RunConfig, run_bench

    os.environ["PYTHONPATH"] = f"{REPO}:{REPO / 'tests'}"  # Ray's workers inherit it
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        sel = Selection(objects=["box", "can"], families=["dexnet"], ranks=None, methods=["origin", "alc"],
                        engines=["pybullet"], metrics=["mingf", "hold"])
        st = Settings(fingertip="point", attack={"cycles": 1, "alpha": 0.8},
                      classifier="runner_fake_classifier:score")
        store = tmp_path / "ray.sqlite"
        summary = run_bench(RunConfig(suite_file=suite, store=store, objects_dir=suite.parent / "objects",
                                      executor="ray", progress="off"), sel, st)
    finally:
        ray.shutdown()
    assert summary["by_status"] == {"done": 14}
    assert _rows(store) == _rows(base)


def test_the_robotiq_hand_adds_only_its_own_measurements(tiny, tmp_path, grippers_dir):
    """`--gripper-model robotiq` on a store run with the parametric hand: the attacks, classifier jobs and
    parametric measurements are found done (their keys do not change), only the robotiq measurements run, and
    their records say which hand measured them."""
    suite, base = tiny
    store = tmp_path / "hands.sqlite"
    shutil.copy(base, store)
    shutil.copytree(base.with_name(base.name + ".meshes"), store.with_name(store.name + ".meshes"))
    before = {m.key for m in load_benchmark_data(store).measurements}
    con = sqlite3.connect(store)
    stamps = dict(con.execute("SELECT key, finished_at FROM results").fetchall())
    con.close()
    _run(suite, store, "--gripper-model", "robotiq", "--fingertip", "pad")
    data = load_benchmark_data(store)
    new = [m for m in data.measurements if m.key not in before]
    assert len(new) == len(before) and {m.gripper_model for m in new} == {"robotiq"}
    assert {m.gripper_model for m in data.measurements if m.key in before} == {"parametric"}
    con = sqlite3.connect(store)
    after = dict(con.execute("SELECT key, finished_at FROM results").fetchall())
    con.close()
    assert all(after[k] == t for k, t in stamps.items())  # nothing measured before ran again
    assert all(m.status in ("done", "invalid", "unreachable") and (m.status == "done" or m.reason) for m in new)


def test_pose_samples_give_records_the_report_takes_the_median_of(tiny, tmp_path):
    from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex

    suite, _ = tiny
    store = tmp_path / "poses.sqlite"
    _run(suite, store, "--methods", "origin", "--metrics", "mingf", "--pose-samples", "2")
    d = load_benchmark_data(store)
    assert sorted(m.pose_sample or 0 for m in d.measurements) == [0, 0, 1, 1, 2, 2]
    idx = BenchmarkIndex.build(d)
    for obj in ("box", "can"):
        vals = sorted(m.value for m in d.measurements if m.grasp.object == obj and m.status == "done")
        slot = ((obj, "dexnet", 1), "origin", "pybullet", "mingf")
        assert len(vals) == 3 and idx.measurements[slot].value == pytest.approx(vals[1])
        assert idx.pose_spread[slot][4] == 3
