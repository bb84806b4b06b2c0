"""`advgrasp-xsim bench`: run the whole benchmark into a resumable store, show its state, export its rows."""

from __future__ import annotations

import csv
import json
import os
import sqlite3
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim.backends.grippers import FINGERTIPS
from advgrasp_xsim.backends.registry import ENGINES, available_engines, is_installed
from advgrasp_xsim.commands import common
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import objects_dir as default_objects_dir
from advgrasp_xsim.protocols.sweep import MODES
from advgrasp_xsim.runner.jobs import METRIC_KINDS, Selection, Settings
from advgrasp_xsim.runner.records import VARIANTS
from advgrasp_xsim.runner.run import QUICK_OBJECTS, QUICK_RANKS, RunConfig, run_bench
from advgrasp_xsim.runner.store import load_benchmark_data, open_readonly
from advgrasp_xsim.suite.model import FAMILIES, load_suite

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="The whole benchmark: a resumable SQLite store of attacks and measurements.")


def _split(text: str, allowed: tuple[str, ...] | list[str] | None, flag: str) -> list[str]:
    items = list(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    if not items:
        raise UserError(f"{flag} needs at least one name")
    if allowed is not None:
        for x in items:
            if x not in allowed:
                raise UserError(f"{flag}: unknown {x!r}; choose from {', '.join(allowed)}")
    return items


def _objects_root(explicit: Path | None) -> Path:
    root = default_objects_dir(explicit)
    if root is None:
        shared = Path(__file__).resolve().parents[2].parent / "shared" / "objects"
        root = shared if shared.is_dir() else None
    if root is None or not root.is_dir():
        raise UserError("the suite's meshes are needed: pass --objects-dir or set ADVGRASP_OBJECTS")
    return root


@app.command("run")
def run(
    suite: Path = typer.Option(..., "--suite", help="suite file (suite build output)"),
    store: Path = typer.Option(..., "--store", help="results store (SQLite); created if missing, resumed if not"),
    methods: str = typer.Option(",".join(VARIANTS), "--methods", help="variants: origin, alc, ags, advgrasp"),
    engines: str | None = typer.Option(None, "--engines", help="comma-separated engines (default: pybullet, "
                                                               "mujoco, sapien)"),
    metrics: str = typer.Option(",".join(METRIC_KINDS), "--metrics",
                                help="mingf, maxlm, maxed and hold (hold: one trial at 50 N with 1 kg, bad beyond "
                                     "0.03 m or 10 degrees)"),
    mode: str = typer.Option("fast", "--mode", help="fast or paper"),
    fingertip: str = typer.Option("pad", "--fingertip", help="pad or point"),
    objects: str | None = typer.Option(None, "--objects", help="comma-separated suite objects (default: all)"),
    families: str = typer.Option(",".join(FAMILIES), "--families", help="dexnet, graspnet, gendex"),
    ranks: str | None = typer.Option(None, "--ranks", help="comma-separated grasp ranks (default: all)"),
    quick: bool = typer.Option(False, "--quick", help="first look: mustard_bottle, tomato_soup_can, banana, "
                                                      "potted_meat_can, rank 1 of each family, every method/engine"),
    workers: int | None = typer.Option(None, "--workers", help="parallel workers (default: the cores, or Ray's CPUs)"),
    executor: str = typer.Option("local", "--executor", help="local or ray"),
    ray_address: str | None = typer.Option(None, "--ray-address", help="Ray cluster address (default: local Ray)"),
    mu: float = typer.Option(0.6, "--mu", help="friction coefficient"),
    gamma: float = typer.Option(0.3, "--gamma", help="torsional friction length, m"),
    seed: int = typer.Option(0, "--seed", help="seed of the attacks (and recorded with every job)"),
    timeout: float = typer.Option(3600.0, "--timeout", help="per-job time limit, s (0 = none)"),
    objects_dir: Path | None = common.ObjectsDirOpt,
    classifier: str | None = typer.Option(None, "--classifier", help="also score each grasp with a learned "
                                                                     "classifier (pointnetgpd, or module:function)"),
    directions: int = typer.Option(50, "--directions", help="MaxED directions"),
    attack_cycles: int | None = typer.Option(None, "--attack-cycles", help="attack annealing cycles (default 5)"),
    attack_alpha: float | None = typer.Option(None, "--attack-alpha", help="attack cooling rate (default 0.98)"),
    progress: str = typer.Option("auto", "--progress", help="auto, rich, plain or off"),
    json_out: bool = typer.Option(False, "--json", help="print the summary as JSON"),
) -> None:
    """Run (or resume) the benchmark: attack jobs, then every measurement, committed job by job."""
    if mode not in MODES:
        raise UserError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    if fingertip not in FINGERTIPS:
        raise UserError(f"--fingertip must be one of {', '.join(FINGERTIPS)}, got {fingertip!r}")
    if executor not in ("local", "ray"):
        raise UserError(f"--executor must be local or ray, got {executor!r}")
    if progress not in ("auto", "rich", "plain", "off"):
        raise UserError(f"--progress must be auto, rich, plain or off, got {progress!r}")
    if directions < 1:
        raise UserError("--directions must be at least 1")
    if timeout < 0:
        raise UserError("--timeout must be positive (0 = no limit)")
    if quick and (objects is not None or ranks is not None):
        raise UserError("--quick fixes the objects and ranks; drop --objects / --ranks or --quick")
    engine_list = _split(engines or "pybullet,mujoco,sapien", available_engines(), "--engines")
    for e in engine_list:
        if not is_installed(e):
            raise UserError(f"engine {e!r} is not installed: pip install {ENGINES[e].package}")
    the_suite = load_suite(suite)
    object_list = (list(QUICK_OBJECTS) if quick else
                   _split(objects, None, "--objects") if objects is not None else [o.name for o in the_suite.objects])
    rank_list = list(QUICK_RANKS) if quick else None
    if ranks is not None:
        try:
            rank_list = [int(x) for x in _split(ranks, None, "--ranks")]
        except ValueError:
            raise UserError(f"--ranks needs integers, got {ranks!r}") from None
    attack = {k: v for k, v in {"cycles": attack_cycles, "alpha": attack_alpha}.items() if v is not None}
    cm = common.contact_model(mu, gamma)
    try:
        from advgrasp_xsim.attack.run import AttackParams

        AttackParams(**attack)
    except ValueError as err:
        raise UserError(f"attack settings: {str(err).splitlines()[-1]}") from None
    sel = Selection(objects=object_list, families=_split(families, FAMILIES, "--families"), ranks=rank_list,
                    methods=_split(methods, VARIANTS, "--methods"), engines=engine_list,
                    metrics=_split(metrics, METRIC_KINDS, "--metrics"))
    st = Settings(mu=cm.mu, gamma=cm.gamma, seed=seed, mode=mode, fingertip=fingertip, attack=attack,
                  n_directions=directions, classifier=classifier)
    cfg = RunConfig(suite_file=suite, store=store, objects_dir=_objects_root(objects_dir), executor=executor,
                    workers=workers, timeout_s=timeout or None, ray_address=ray_address, progress=progress)
    summary = run_bench(cfg, sel, st)
    if json_out:
        common.print_json(summary)
    else:
        Console().print(f"{summary['outcome']}: {summary['jobs']} jobs, "
                        + ", ".join(f"{n} {s}" for s, n in sorted(summary["by_status"].items()))
                        + f"; {summary['wall_seconds']:.0f} s; store {summary['store']}")
    if summary["outcome"] == "interrupted":
        common.console.print("interrupted: run the same command again to resume")
        raise typer.Exit(130)


def status_data(store: Path, reasons: int = 20) -> dict[str, Any]:
    """Jobs by state per kind, engine and variant, and the failures' reasons (most frequent first)."""
    con = open_readonly(store)
    try:
        rows = con.execute("SELECT kind, coalesce(engine, '-'), coalesce(variant, '-'), status, count(*) FROM jobs "
                           "GROUP BY 1, 2, 3, 4 ORDER BY 1, 2, 3, 4").fetchall()
        fails = con.execute("SELECT kind, reason, count(*), min(label) FROM jobs WHERE status IN ('failed', "
                            "'invalid') GROUP BY kind, reason ORDER BY 3 DESC LIMIT ?", (reasons,)).fetchall()
    except sqlite3.DatabaseError as err:
        raise UserError(f"{store}: cannot read the store ({err})") from None
    finally:
        con.close()
    groups: dict[str, dict[str, int]] = {}
    for kind, engine, variant, status, n in rows:
        groups.setdefault(f"{kind}|{engine}|{variant}", {})[status] = n
    return {"store": str(store), "groups": groups,
            "failures": [{"kind": k, "reason": r, "count": n, "example": lbl} for k, r, n, lbl in fails]}


@app.command("status")
def status(store: Path = typer.Option(..., "--store", help="results store"),
           json_out: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Jobs by state (pending, running, done, failed, invalid) per kind, engine and method; failure reasons."""
    data = status_data(store)
    if json_out:
        common.print_json(data)
        return
    states = ("pending", "running", "done", "failed", "invalid")
    t = Table(title=f"bench store {store}")
    for c in ("kind", "engine", "variant", *states):
        t.add_column(c, justify="right" if c in states else "left")
    for g, counts in data["groups"].items():
        t.add_row(*g.split("|"), *[str(counts.get(s, 0)) for s in states])
    out = Console()
    out.print(t)
    for f in data["failures"]:
        out.print(f"{f['count']} x {f['kind']}: {f['reason']} (e.g. {f['example']})")


EXPORT_COLUMNS = ("key", "object", "family", "rank", "gripper", "variant", "attack_key", "mesh_sha256", "engine",
                  "engine_version", "metric", "mode", "fingertip", "mu", "gamma", "contact_model", "settings_hash",
                  "seed", "status", "reason", "value", "bound", "bound_value", "protocol_status", "unit",
                  "resolution", "analytic", "held", "trials", "wall_seconds", "package_version", "result")


def export_rows(store: Path) -> list[dict[str, Any]]:
    """One flat row per measurement: every input and the result (contact model and full result as JSON)."""
    rows = []
    for m in load_benchmark_data(store).measurements:
        d = m.model_dump(mode="json")
        g = d.pop("grasp")
        cmd = d["contact_model"]
        rows.append({**{k: g[k] for k in ("object", "family", "rank", "gripper")}, **d,
                     "mu": cmd.get("mu"), "gamma": cmd.get("gamma"),
                     "contact_model": json.dumps(cmd, sort_keys=True), "result": json.dumps(d["result"],
                                                                                              sort_keys=True)})
    return [{c: r.get(c) for c in EXPORT_COLUMNS} for r in rows]


@app.command("export")
def export(store: Path = typer.Option(..., "--store", help="results store"),
           csv_out: Path | None = typer.Option(None, "--csv", help="write a CSV file"),
           parquet_out: Path | None = typer.Option(None, "--parquet", help="write a Parquet file (needs pyarrow)")) -> None:
    """One row per measurement with every input and the result, as CSV or Parquet."""
    if (csv_out is None) == (parquet_out is None):
        raise UserError("give exactly one of --csv OUT or --parquet OUT")
    if parquet_out is not None:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise UserError('--parquet needs pyarrow: pip install pyarrow (or pip install -e ".[parquet]")') from None
    rows = export_rows(store)
    target = csv_out or parquet_out
    assert target is not None
    try:
        if csv_out is not None:
            tmp = csv_out.with_name(csv_out.name + f".{os.getpid()}.tmp")
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(EXPORT_COLUMNS))
                w.writeheader()
                w.writerows(rows)
            tmp.replace(csv_out)
        else:
            table = pa.Table.from_pylist(rows) if rows else pa.table({c: [] for c in EXPORT_COLUMNS})
            pq.write_table(table, parquet_out)
    except OSError as err:
        raise UserError(f"cannot write {target}: {err.strerror}") from None
    common.console.print(f"wrote {len(rows)} measurements to {target}")


__all__ = ["app", "export_rows", "status_data"]
