"""Benchmark: what the full AdvGrasp-20 run costs, extrapolated from a stratified subset's per-job costs.

Runs (or, with `--from-store`, reads) a stratified subset of the benchmark through the real runner: objects
spread over the suite, rank 1 of each grasp family, every attack method, every engine, every metric. From
the store it takes each job's cost (the worker's CPU seconds and wall seconds, set-up included), averaged per
(kind, engine, metric), multiplies by the job counts of the full run (20 objects x 15 grasps x 4 variants x
3 engines x 3 metrics = 10,800 measurements, 3,600 one-trial hold verdicts and 900 attacks), and divides by
the workers (2 here). CPU seconds are what the jobs cost on an idle core; wall seconds on this shared
machine are pessimistic. `--json` prints one JSON object. `--write-costs FILE` also writes the per-job costs
`bench run --estimate` reads (`advgrasp_xsim/runner/job_costs.json` is the shipped one; --note says where
they come from). Run from the repository root:

    python benchmarks/bench_run.py --suite SUITE.json --store bench_run.sqlite --json
    python benchmarks/bench_run.py --from-store RUN.sqlite --json   # the --quick run's store
    python benchmarks/bench_run.py --from-store RUN.sqlite --write-costs advgrasp_xsim/runner/job_costs.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.runner.store import load_benchmark_data

FULL = {"objects": 20, "grasps_per_object": 15, "variants": 4, "engines": 3, "metrics": 3, "attacks": 900}
DEFAULT_OBJECTS = "mustard_bottle,banana"


def costs(store: Path) -> dict:
    """Per (kind, engine, metric): job count, mean CPU s and mean wall s (done or invalid jobs only)."""
    d = load_benchmark_data(store)
    groups: dict[str, list[tuple[float, float]]] = defaultdict(list)
    failed = 0
    for a in d.attacks:
        if a.status == "done" and a.cpu_seconds is not None:
            groups["attack"].append((a.cpu_seconds, a.job_seconds or 0.0))
        failed += a.status == "failed"
    for m in d.measurements:
        if m.status in ("done", "invalid") and m.cpu_seconds is not None:
            groups[f"measure {m.engine} {m.metric}"].append((m.cpu_seconds, m.job_seconds or 0.0))
        failed += m.status == "failed"
    out = {}
    for g, xs in sorted(groups.items()):
        out[g] = {"jobs": len(xs), "cpu_s": round(statistics.fmean(x for x, _ in xs), 2),
                  "wall_s": round(statistics.fmean(w for _, w in xs), 2),
                  "cpu_s_max": round(max(x for x, _ in xs), 2)}
    trials = defaultdict(list)
    for m in d.measurements:
        if m.metric == "maxed" and m.trials is not None and m.status == "done":
            trials[m.engine].append(m.trials)
    return {"groups": out, "failed_jobs": failed,
            "maxed_trials": {e: {"n": len(t), "mean": round(statistics.fmean(t), 1), "max": max(t)}
                             for e, t in trials.items()}}


def extrapolate(groups: dict, workers: int) -> dict:
    """The full run's cost from the per-group means (each engine x metric group scaled to its full count)."""
    grasps = FULL["objects"] * FULL["grasps_per_object"]
    per_group_jobs = grasps * FULL["variants"]  # per (engine, metric)
    rows, cpu_total, wall_total, hold_cpu = [], 0.0, 0.0, 0.0
    for g, c in groups.items():
        n = FULL["attacks"] if g == "attack" else per_group_jobs
        cpu, wall = n * c["cpu_s"], n * c["wall_s"]
        cpu_total += cpu
        wall_total += wall
        hold_cpu += cpu if g.endswith(" hold") else 0.0
        rows.append({"group": g, "full_jobs": n, "cpu_hours": round(cpu / 3600, 2),
                     "wall_hours": round(wall / 3600, 2)})
    return {"rows": rows, "cpu_hours": round(cpu_total / 3600, 2), "job_wall_hours": round(wall_total / 3600, 2),
            "workers": workers, "estimate_hours_idle_cores": round(cpu_total / 3600 / workers, 2),
            "estimate_hours_as_loaded_here": round(wall_total / 3600 / workers, 2),
            "estimate_hours_idle_cores_without_hold": round((cpu_total - hold_cpu) / 3600 / workers, 2),
            "target_hours": 6.0}


def write_costs(store: Path, target: Path, note: str, workers: int) -> None:
    """The store's per-job costs (advgrasp_xsim.runner.estimate) as the data file `bench run --estimate` reads."""
    from advgrasp_xsim import __version__
    from advgrasp_xsim.jsonout import dumps
    from advgrasp_xsim.runner.estimate import CostTable, costs_from_store
    from advgrasp_xsim.runner.store import open_readonly

    con = open_readonly(store)
    try:
        first, last = con.execute("SELECT min(finished_at), max(finished_at) FROM results").fetchone()
    finally:
        con.close()
    day = time.strftime("%Y-%m-%d", time.gmtime(last)) if last else None
    measured = {"date": day, "source": f"the records of the store {store.name}" + (f": {note}" if note else ""),
                "how": "per group, the mean of each finished job's cpu_seconds (the worker process's CPU time: "
                       "set-up, mesh loading and the CoACD decomposition of a new mesh, charged to the first "
                       "job on it, included) and job_seconds (wall, at the machine's load then)",
                "jobs_finished_between_utc": [time.strftime("%Y-%m-%dT%H:%M", time.gmtime(t)) if t else None
                                              for t in (first, last)],
                "package_version": __version__, "python": platform.python_version(), "machine": platform.machine(),
                "cores": os.cpu_count(), "workers": workers, "written_by": "benchmarks/bench_run.py --write-costs"}
    table = CostTable(measured=measured, costs=costs_from_store(store))
    target.write_text(dumps(table.model_dump(mode="json")) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", help="suite file (to run a subset)")
    ap.add_argument("--store", default=os.path.join(tempfile.gettempdir(), "bench_run.sqlite"),
                    help="store for the subset run")
    ap.add_argument("--from-store", default=None, help="read the costs from an existing store instead")
    ap.add_argument("--objects", default=DEFAULT_OBJECTS, help="subset objects")
    shared = Path(__file__).resolve().parents[2] / "shared" / "objects"
    ap.add_argument("--objects-dir", default=os.environ.get("ADVGRASP_OBJECTS", str(shared)))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--write-costs", default=None, help="write the per-job costs file of bench run --estimate")
    ap.add_argument("--note", default="", help="--write-costs: how the store was made (command, load)")
    a = ap.parse_args()
    run_wall = None
    store = Path(a.from_store or a.store)
    if a.from_store is None:
        if not a.suite:
            ap.error("--suite is needed to run a subset (or give --from-store)")
        from advgrasp_xsim.runner.jobs import Selection, Settings
        from advgrasp_xsim.runner.run import RunConfig, run_bench
        from advgrasp_xsim.suite.model import FAMILIES

        sel = Selection(objects=a.objects.split(","), families=list(FAMILIES), ranks=[1],
                        methods=["origin", "alc", "ags", "advgrasp"], engines=["pybullet", "mujoco", "sapien"],
                        metrics=["mingf", "maxlm", "maxed", "hold"])
        t0 = time.perf_counter()
        run_bench(RunConfig(suite_file=Path(a.suite), store=store, objects_dir=Path(a.objects_dir),
                            workers=a.workers, progress="plain"), sel, Settings())
        run_wall = time.perf_counter() - t0
    c = costs(store)
    if a.write_costs:
        write_costs(store, Path(a.write_costs), a.note, a.workers)
    out = {"python": platform.python_version(), "load_average": os.getloadavg(), "store": str(store),
           "subset_wall_seconds": run_wall, **c, "full_run": extrapolate(c["groups"], a.workers)}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    for g, v in c["groups"].items():
        print(f"{g:<28} {v['jobs']:>4} jobs  {v['cpu_s']:>7.2f} CPU s  {v['wall_s']:>7.2f} wall s")
    f = out["full_run"]
    print(f"full run: {f['cpu_hours']} CPU h -> {f['estimate_hours_idle_cores']} h on {a.workers} idle cores "
          f"({f['estimate_hours_as_loaded_here']} h at this machine's load); target {f['target_hours']} h")


if __name__ == "__main__":
    main()
