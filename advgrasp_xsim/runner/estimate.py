"""What a `bench run` selection will cost before it runs, from measured per-job costs (`bench run --estimate`).

The costs ship with the package (`job_costs.json` beside this module): the mean CPU seconds of one job per
cost group, a group being (kind, metric, engine, tip) -- `metric` is the measured metric, the attack's method
or the classifier, `tip` the fingertip (pad, point) or the articulated hand (robotiq), or the attack's
objective fingertip. `benchmarks/bench_run.py --write-costs` derives the file from a store's records (every
job records its worker's CPU and wall seconds, set-up included), and the file says how and when.

Jobs a store already finished (done, invalid, unreachable: what a resumed run skips) cost nothing. The
estimate is then:

- CPU = the sum of the remaining jobs' costs;
- wall = CPU / P + (1 - 1/P) x the longest chain, with P = min(workers, cores) parallel workers and a chain a
  job plus the jobs it waits on (an attack and a measurement of its mesh; an `origin:F` hold after its
  original's MinGF). This is the bound any greedy scheduler keeps (Graham's list-scheduling bound): exact for
  one job or one chain, never below the longest chain, and for a full run (thousands of short jobs) within a
  few per cent of CPU / P. It assumes idle cores; on a shared machine wall time grows with the load.

A job whose exact group was never measured takes the mean of the groups of the same kind, metric and engine
(any tip), else of the same kind; it is counted as `approximate`. A kind never measured at all is counted in
`unmeasured` with cost 0, and said.
"""

from __future__ import annotations

import json
import os
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner.jobs import JobSpec
from advgrasp_xsim.runner.store import FINISHED, mesh_path, open_readonly

COSTS_FILE = Path(__file__).with_name("job_costs.json")


class JobCost(BaseModel):
    """The measured cost of one job of a group: mean CPU and wall seconds over `jobs` jobs."""

    model_config = ConfigDict(extra="forbid")

    kind: str
    metric: str | None
    engine: str | None
    tip: str | None
    jobs: int = Field(ge=1)
    cpu_s: float = Field(ge=0.0, description="mean CPU seconds of one job (the worker process's)")
    cpu_s_max: float = Field(ge=0.0)
    wall_s: float = Field(ge=0.0, description="mean wall seconds of one job at the measuring machine's load")

    def key(self) -> tuple[str, str | None, str | None, str | None]:
        return self.kind, self.metric, self.engine, self.tip


class CostTable(BaseModel):
    """The shipped data file: how and when the costs were measured, and one row per group."""

    model_config = ConfigDict(extra="forbid")

    measured: dict[str, Any] = Field(description="date, source store, package version, machine, load, method")
    costs: list[JobCost]


def cost_key(kind: str, spec: dict[str, Any]) -> tuple[str, str | None, str | None, str | None]:
    """A job's cost group from its spec (the planned spec or the one a store keeps)."""
    if kind == "attack":
        return "attack", spec.get("method"), None, spec.get("params", {}).get("fingertip", "point")
    if kind == "measure":
        hand = spec.get("gripper_model", "parametric")
        tip = spec.get("fingertip") if hand == "parametric" else hand
        return "measure", spec.get("metric"), spec.get("engine"), tip
    return kind, spec.get("classifier"), None, None


def load_costs(path: Path | None = None) -> CostTable:
    """The cost table (the shipped one by default); a file that is not one is a one-line UserError."""
    p = COSTS_FILE if path is None else Path(path)
    try:
        return CostTable.model_validate_json(p.read_bytes())
    except OSError as err:
        raise UserError(f"cannot read the job costs {p}: {err.strerror}") from None
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise UserError(f"{p} is not a job-cost file ({where}: {first['msg']})") from None


def costs_from_store(store: Path) -> list[JobCost]:
    """Per cost group, the mean and largest CPU seconds and the mean wall seconds of the store's finished jobs
    (done, invalid or unreachable; failed ones are left out: they often stopped early)."""
    con = open_readonly(store)
    try:
        rows = con.execute("SELECT j.kind, j.spec, r.record FROM jobs j JOIN results r ON r.key = j.key "
                           "WHERE r.status IN ('done', 'invalid', 'unreachable')").fetchall()
    finally:
        con.close()
    groups: dict[tuple, list[tuple[float, float]]] = defaultdict(list)
    for kind, spec, record in rows:
        rec = json.loads(record)
        if rec.get("cpu_seconds") is None:
            continue
        groups[cost_key(kind, json.loads(spec))].append((float(rec["cpu_seconds"]), float(rec.get("job_seconds")
                                                                                          or 0.0)))
    out = []
    for (kind, metric, engine, tip), xs in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))):
        out.append(JobCost(kind=kind, metric=metric, engine=engine, tip=tip, jobs=len(xs),
                           cpu_s=round(statistics.fmean(c for c, _ in xs), 3),
                           cpu_s_max=round(max(c for c, _ in xs), 3),
                           wall_s=round(statistics.fmean(w for _, w in xs), 3)))
    return out


class _Lookup:
    """Cost of a group: exact, else the mean over the same kind, metric and engine, else over the kind."""

    def __init__(self, table: CostTable):
        self.exact = {c.key(): c.cpu_s for c in table.costs}
        near: dict[tuple, list[float]] = defaultdict(list)
        kind: dict[str, list[float]] = defaultdict(list)
        for c in table.costs:
            near[c.key()[:3]].append(c.cpu_s)
            kind[c.kind].append(c.cpu_s)
        self.near = {k: statistics.fmean(v) for k, v in near.items()}
        self.kind = {k: statistics.fmean(v) for k, v in kind.items()}

    def __call__(self, key: tuple) -> tuple[float, str]:
        """(CPU s, how: exact / approximate / unmeasured)."""
        if key in self.exact:
            return self.exact[key], "exact"
        if key[:3] in self.near:
            return self.near[key[:3]], "approximate"
        if key[0] in self.kind:
            return self.kind[key[0]], "approximate"
        return 0.0, "unmeasured"


def finished_keys(store: Path) -> set[str]:
    """Jobs of an existing store a resumed run would skip (read-only: nothing is written, no lock is taken);
    a done attack whose mesh file is gone runs again, as in a resumed run."""
    con = open_readonly(store, untouched=True)
    try:
        rows = con.execute("SELECT j.key, j.kind, j.status, r.mesh_sha256 FROM jobs j LEFT JOIN results r "
                           "ON r.key = j.key").fetchall()
    finally:
        con.close()
    return {k for k, kind, status, sha in rows if status in FINISHED
            and not (kind == "attack" and status == "done" and not (sha and mesh_path(store, sha).is_file()))}


def label(key: tuple) -> str:
    """A cost group as text: `measure sapien maxed pad`, `attack advgrasp point`."""
    kind, metric, engine, tip = key
    return " ".join(str(x) for x in (kind, engine, metric, tip) if x is not None)


def estimate(jobs: list[JobSpec], done: set[str], table: CostTable, workers: int,
             cores: int | None) -> dict[str, Any]:
    """The selection's expected cost (see the module docstring); `cores` None: as many as the workers."""
    lookup = _Lookup(table)
    parallel = max(1, min(workers, cores) if cores is not None else workers)
    cost: dict[str, float] = {}
    rows: dict[tuple, dict[str, Any]] = {}
    for j in jobs:
        key = cost_key(j.kind, j.spec)
        per_job, how = lookup(key)
        r = rows.setdefault(key, {"group": label(key), "kind": j.kind, "how": how, "cpu_s_per_job": per_job,
                                  "jobs": 0, "done": 0, "to_run": 0, "cpu_s": 0.0})
        r["jobs"] += 1
        if j.key in done:
            r["done"] += 1
            cost[j.key] = 0.0
        else:
            r["to_run"] += 1
            r["cpu_s"] += per_job
            cost[j.key] = per_job
    chain: dict[str, float] = {}
    for j in jobs:  # planned order: a job after the jobs it waits on
        before = [chain.get(d, 0.0) for d in (j.depends_on, j.reference) if d is not None]
        chain[j.key] = cost[j.key] + max(before, default=0.0)
    cpu = sum(cost.values())
    longest = max(chain.values(), default=0.0)
    wall = cpu / parallel + (1.0 - 1.0 / parallel) * longest
    kinds: dict[str, dict[str, float]] = {}
    for r in rows.values():
        k = kinds.setdefault(r["kind"], {"jobs": 0, "to_run": 0, "cpu_hours": 0.0})
        k["jobs"] += r["jobs"]
        k["to_run"] += r["to_run"]
        k["cpu_hours"] += r["cpu_s"] / 3600.0
    return {"cpu_hours": cpu / 3600.0, "wall_hours": wall / 3600.0, "cpu_seconds": cpu, "wall_seconds": wall,
            "workers": workers, "cores": cores, "parallel": parallel, "longest_chain_seconds": longest,
            "jobs": len(jobs), "done": sum(r["done"] for r in rows.values()),
            "to_run": sum(r["to_run"] for r in rows.values()),
            "approximate": sorted(r["group"] for r in rows.values() if r["how"] == "approximate"),
            "unmeasured": sorted(r["group"] for r in rows.values() if r["how"] == "unmeasured"),
            "by_kind": kinds, "groups": sorted(rows.values(), key=lambda r: r["group"]),
            "costs_measured": table.measured}


def local_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


__all__ = ["COSTS_FILE", "CostTable", "JobCost", "cost_key", "costs_from_store", "estimate", "finished_keys",
           "load_costs", "local_cores"]
