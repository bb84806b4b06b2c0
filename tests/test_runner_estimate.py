"""`bench run --estimate`: the sum of the per-job costs of what is left to run, the wall-time rule, nothing
written, the JSON keys and the one-line errors of options that do not go together."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from advgrasp_xsim import cli
from advgrasp_xsim.runner.estimate import COSTS_FILE, CostTable, load_costs
from advgrasp_xsim.runner.jobs import Selection, Settings, plan
from advgrasp_xsim.runner.store import Store
from advgrasp_xsim.suite.model import load_suite
from runner_suite import write_suite

pytest.importorskip("pybullet")  # --engines checks the engine is installed

SELECT = ["--engines", "pybullet", "--metrics", "mingf,hold", "--fingertip", "point", "--methods", "origin,alc"]
#: Per-job CPU seconds of the three groups the selection plans (2 attacks, 4 MinGF, 4 holds).
ATTACK_S, MINGF_S, HOLD_S = 7.0, 3.0, 0.5


def _costs(path: Path) -> Path:
    rows = [("attack", "alc", None, "point", ATTACK_S), ("measure", "mingf", "pybullet", "point", MINGF_S),
            ("measure", "hold", "pybullet", "point", HOLD_S)]
    table = {"measured": {"date": "2026-01-01", "source": "test"},
             "costs": [{"kind": k, "metric": m, "engine": e, "tip": t, "jobs": 1, "cpu_s": c, "cpu_s_max": c,
                        "wall_s": c} for k, m, e, t, c in rows]}
    path.write_text(json.dumps(table))
    return path


def _estimate(capsys, suite: Path, store: Path, *extra: str) -> tuple[int, str, str]:
    code = cli.run(["bench", "run", "--suite", str(suite), "--store", str(store), *SELECT, "--estimate", *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


def _tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


@pytest.fixture()
def tiny(tmp_path: Path) -> tuple[Path, Path]:
    suite = write_suite(tmp_path)
    return suite, _costs(tmp_path / "costs.json")


def test_the_estimate_is_the_sum_of_the_per_job_costs_and_writes_nothing(tiny, capsys):
    suite, costs = tiny
    store = suite.parent / "new.sqlite"
    before = _tree(suite.parent)
    code, out, err = _estimate(capsys, suite, store, "--costs", str(costs), "--workers", "1", "--json")
    assert code == 0, err
    est = json.loads(out)
    assert est["jobs"] == est["to_run"] == 10 and est["done"] == 0
    assert est["cpu_seconds"] == pytest.approx(2 * ATTACK_S + 4 * MINGF_S + 4 * HOLD_S)
    assert est["wall_seconds"] == pytest.approx(est["cpu_seconds"])  # one worker: one after the other
    assert est["by_kind"]["attack"]["cpu_hours"] == pytest.approx(2 * ATTACK_S / 3600)
    # the longest chain: an attack, then the MinGF of its mesh
    assert est["longest_chain_seconds"] == pytest.approx(ATTACK_S + MINGF_S)
    assert not store.exists() and _tree(suite.parent) == before


def test_wall_time_follows_the_workers_and_the_longest_chain(tiny, capsys):
    suite, costs = tiny
    code, out, err = _estimate(capsys, suite, suite.parent / "s.sqlite", "--costs", str(costs), "--workers", "64",
                               "--json")
    assert code == 0, err
    est = json.loads(out)
    p = est["parallel"]
    assert p == min(64, est["cores"]) and p >= 1
    assert est["wall_seconds"] == pytest.approx(est["cpu_seconds"] / p + (1 - 1 / p) * (ATTACK_S + MINGF_S))
    assert est["wall_seconds"] >= est["longest_chain_seconds"]


def test_jobs_the_store_finished_count_zero_and_the_store_is_not_written(tiny, capsys):
    suite, costs = tiny
    store = suite.parent / "part.sqlite"
    st = Settings(fingertip="point")
    sel = Selection(objects=["box", "can"], families=["dexnet"], ranks=None, methods=["origin", "alc"],
                    engines=["pybullet"], metrics=["mingf", "hold"])
    s = Store(store)
    s.add_jobs(plan(load_suite(suite), sel, st))
    s.con.execute("UPDATE jobs SET status = 'done' WHERE metric = 'hold'")
    s.con.execute("UPDATE jobs SET status = 'failed' WHERE metric = 'mingf' AND variant = 'origin'")
    s.con.commit()
    s.close()
    before = _tree(suite.parent)
    code, out, err = _estimate(capsys, suite, store, "--costs", str(costs), "--workers", "1", "--json")
    assert code == 0, err
    est = json.loads(out)
    assert est["done"] == 4 and est["to_run"] == 6  # failed jobs run again; done holds are free
    assert est["cpu_seconds"] == pytest.approx(2 * ATTACK_S + 4 * MINGF_S)
    assert _tree(suite.parent) == before


def test_the_text_output_names_hours_workers_and_kinds(tiny, capsys):
    suite, _ = tiny
    code, out, err = _estimate(capsys, suite, suite.parent / "s.sqlite", "--workers", "2")
    assert code == 0, err
    first = out.splitlines()[0]
    assert first.startswith("estimate: ") and " h wall on 2 workers, " in first and first.split(", ")[1].split(
        " ")[1:3] == ["CPU", "h"]
    assert "attack" in out and "measure" in out and "per-job costs: measured" in out


def test_groups_never_measured_are_priced_from_their_neighbours_and_said(tiny, capsys):
    suite, costs = tiny
    code, out, err = _estimate(capsys, suite, suite.parent / "s.sqlite", "--costs", str(costs), "--workers", "1",
                               "--json", "--fingertip", "pad")
    assert code == 0, err
    est = json.loads(out)
    # the attack's objective keeps point tips (exact); the pad measurements take the point ones' costs
    assert est["approximate"] == ["measure pybullet hold pad", "measure pybullet mingf pad"]
    assert not est["unmeasured"]
    assert est["cpu_seconds"] == pytest.approx(2 * ATTACK_S + 4 * MINGF_S + 4 * HOLD_S)


def test_the_shipped_costs_load_and_cover_the_default_run():
    table = load_costs()
    assert isinstance(table, CostTable) and COSTS_FILE.is_file()
    keys = {c.key() for c in table.costs}
    for engine in ("pybullet", "mujoco", "sapien"):
        for metric in ("mingf", "maxlm", "maxed", "hold"):
            assert ("measure", metric, engine, "pad") in keys
    for method in ("alc", "ags", "advgrasp"):
        assert ("attack", method, None, "point") in keys
    assert {"date", "source", "how"} <= set(table.measured)


@pytest.mark.parametrize("extra, fragment", [
    (["--costs", "{costs}"], "--costs is read by --estimate only"),
    (["--estimate", "--executor", "ray"], "needs --workers"),
    (["--estimate", "--progress", "plain"], "drop --progress"),
    (["--estimate", "--costs", "{garbage}"], "is not a job-cost file"),
])
def test_options_that_do_not_go_together_are_one_line_errors(tiny, capsys, extra, fragment):
    suite, costs = tiny
    garbage = suite.parent / "garbage.json"
    garbage.write_text('{"measured": {}, "costs": [{"kind": "attack"}]}')
    args = [a.format(costs=costs, garbage=garbage) for a in extra]
    code = cli.run(["bench", "run", "--suite", str(suite), "--store", str(suite.parent / "s.sqlite"), *SELECT, *args])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code != 0 and len(lines) == 1 and fragment in lines[0], err
    assert not (suite.parent / "s.sqlite").exists()


def test_costs_derived_from_a_store_are_its_per_group_means_and_price_the_same_selection(tiny, capsys):
    from advgrasp_xsim.jsonout import dumps
    from advgrasp_xsim.runner.estimate import costs_from_store

    suite, _ = tiny
    store = suite.parent / "measured.sqlite"
    sel = Selection(objects=["box", "can"], families=["dexnet"], ranks=None, methods=["origin", "alc"],
                    engines=["pybullet"], metrics=["mingf", "hold"])
    jobs = plan(load_suite(suite), sel, Settings(fingertip="point"))
    s = Store(store)
    s.add_jobs(jobs)
    cpu = {"attack": [4.0, 6.0], "mingf": [1.0, 2.0, 3.0, 6.0], "hold": [0.25, 0.25, 0.5, 1.0]}
    seen: dict[str, int] = {}
    for j in jobs:
        group = "attack" if j.kind == "attack" else j.spec["metric"]
        c = cpu[group][seen.setdefault(group, 0)]
        seen[group] += 1
        s.finish(j.key, j.kind, {"status": "done", "cpu_seconds": c, "job_seconds": 2 * c})
    s.close()
    rows = {c.key(): c for c in costs_from_store(store)}
    assert set(rows) == {("attack", "alc", None, "point"), ("measure", "mingf", "pybullet", "point"),
                         ("measure", "hold", "pybullet", "point")}
    mingf = rows[("measure", "mingf", "pybullet", "point")]
    assert (mingf.jobs, mingf.cpu_s, mingf.cpu_s_max, mingf.wall_s) == (4, 3.0, 6.0, 6.0)
    costs = suite.parent / "derived.json"
    costs.write_text(dumps(CostTable(measured={"date": "x", "source": "test"},
                                     costs=list(rows.values())).model_dump(mode="json")))
    code, out, err = _estimate(capsys, suite, suite.parent / "fresh.sqlite", "--costs", str(costs), "--workers", "1",
                               "--json")
    assert code == 0, err
    assert json.loads(out)["cpu_seconds"] == pytest.approx(sum(map(sum, cpu.values())))
