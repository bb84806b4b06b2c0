"""`advgrasp-xsim bench`: run the whole benchmark into a resumable store, show its state, export its rows."""

from __future__ import annotations

import csv
import json
import sqlite3
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim.backends.grippers import FINGERTIPS
from advgrasp_xsim.backends.registry import available_engines, require_installed
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.profiles import DEFAULT_PROFILE
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import objects_dir as default_objects_dir
from advgrasp_xsim.outputs import atomic_file
from advgrasp_xsim.protocols.sweep import MODES
from advgrasp_xsim.runner.jobs import (HOLD_FORCE_DEFAULT, MAX_POSE_SAMPLES, METRIC_KINDS, Selection, Settings,
                                      parse_hold_force)
from advgrasp_xsim.runner.records import VARIANTS
from advgrasp_xsim.runner.run import QUICK_OBJECTS, QUICK_RANKS, RunConfig, run_bench
from advgrasp_xsim.runner.store import load_benchmark_data, open_readonly, run_history, store_writer
from advgrasp_xsim.suite.model import FAMILIES, load_suite

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="The whole benchmark: a resumable SQLite store of attacks and measurements.")


#: Upper bounds of the counts (a request's cost is checked before it runs).
MAX_WORKERS = 1024
MAX_DIRECTIONS = 10_000
MAX_TIMEOUT_S = 7 * 24 * 3600.0
MAX_RANK = 10_000
PROGRESS_MODES = ("auto", "rich", "plain", "off")
EXECUTORS = ("local", "ray")
DEFAULT_ENGINES = ("pybullet", "mujoco", "sapien")


def _split(text: str, flag: str) -> list[str]:
    """A free comma-separated list (suite objects, ranks): at least one name."""
    items = list(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    if not items:
        raise UserError(f"{flag} needs at least one name")
    return items


def _engines(text: str) -> str:
    """--engines, checked at parse time: every name registered and installed; an explicit empty list is refused."""
    for e in options.check_names(str(text), "--engines", available_engines(), "engine"):
        require_installed(e, "--engines")
    return str(text)


_engines.__name__ = "ENGINES"
_engines.choices = tuple(available_engines())  # type: ignore[attr-defined]  # read by tests/robustness


def _ranks(text: str) -> str:
    """--ranks, checked at parse time: positive integers."""
    for x in _split(str(text), "--ranks"):
        try:
            options.check_range(int(x), "--ranks", ge=1, le=MAX_RANK)
        except ValueError:
            raise UserError(f"--ranks needs integers, got {text!r}") from None
    return str(text)


_ranks.__name__ = "RANKS"


def _hold_force(text: str) -> str:
    """--hold-force, checked at parse time: origin:FACTOR or a force in N."""
    try:
        return parse_hold_force(str(text)).text
    except ValueError as err:
        raise UserError(str(err)) from None


_hold_force.__name__ = "RULE"


def _run_store(text: str) -> Path:
    """bench run --store: a file that can be created, or an existing store to resume (not any other file)."""
    return options.check_store_file(str(text), "--store", must_exist=False)


_run_store.__name__ = "OUTFILE"  # an output: the robustness harness gives it the unwritable-file cases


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
    suite: Path = options.input_file_option(..., "--suite", help="suite file (suite build output)"),
    store: Path = typer.Option(..., "--store", parser=_run_store,
                               help="results store (SQLite); created if missing, resumed if not"),
    methods: str = options.names_option(",".join(VARIANTS), "--methods", choices=VARIANTS, noun="method",
                                        help="variants: origin, alc, ags, advgrasp"),
    engines: str | None = typer.Option(None, "--engines", parser=_engines,
                                       help="comma-separated engines (default: pybullet, mujoco, sapien)"),
    metrics: str = options.names_option(",".join(METRIC_KINDS), "--metrics", choices=METRIC_KINDS, noun="metric",
                                        help="mingf, maxlm, maxed and hold (hold: one trial with 1 kg at the "
                                             "--hold-force grip, bad beyond 0.03 m or 10 degrees)"),
    hold_force: str = typer.Option(HOLD_FORCE_DEFAULT, "--hold-force", parser=_hold_force,
                                   help="hold grip: origin:F (F x the original's MinGF in the same engine) or a "
                                        "force in N"),
    collision: str = common.CollisionOpt,
    pose_samples: int = options.int_option(0, "--pose-samples", ge=0, le=MAX_POSE_SAMPLES,
                                           help="also measure MinGF / MaxLM / MaxED under K perturbed grasp poses "
                                                "(3 mm, 3 degrees sigma); the report uses the per-grasp median"),
    mode: str = options.choice_option("fast", "--mode", choices=MODES, noun="mode", help="fast or paper"),
    fingertip: str | None = options.choice_option(None, "--fingertip", choices=FINGERTIPS, noun="fingertip",
                                                  help="pad or point (default: the profile's)"),
    gripper_model: str | None = common.GripperModelOpt,
    profile: str | None = options.profile_option(DEFAULT_PROFILE),
    objects: str | None = typer.Option(None, "--objects", help="comma-separated suite objects (default: all)"),
    families: str = options.names_option(",".join(FAMILIES), "--families", choices=FAMILIES, noun="family",
                                         help="dexnet, graspnet, gendex"),
    ranks: str | None = typer.Option(None, "--ranks", parser=_ranks,
                                     help="comma-separated grasp ranks (default: all)"),
    quick: bool = typer.Option(False, "--quick", help="first look: mustard_bottle, tomato_soup_can, banana, "
                                                      "potted_meat_can, rank 1 of each family, every method/engine"),
    workers: int | None = options.int_option(None, "--workers", ge=1, le=MAX_WORKERS,
                                             help="parallel workers (default: the cores, or Ray's CPUs)"),
    executor: str = options.choice_option("local", "--executor", choices=EXECUTORS, noun="executor",
                                          help="local or ray"),
    ray_address: str | None = typer.Option(None, "--ray-address", help="Ray cluster address (default: local Ray)"),
    mu: float | None = common.ProfileMuOpt,
    gamma: float | None = common.ProfileGammaOpt,
    seed: int = options.seed_option("seed of the attacks (and recorded with every job)"),
    timeout: float = options.float_option(3600.0, "--timeout", help="per-job time limit, s (0 = none)",
                                          ge=0.0, le=MAX_TIMEOUT_S),
    objects_dir: Path | None = common.ObjectsDirOpt,
    classifier: str | None = typer.Option(None, "--classifier", help="also score each grasp with a learned "
                                                                     "classifier (pointnetgpd, or module:function)"),
    directions: int = options.int_option(50, "--directions", help="MaxED directions", ge=1, le=MAX_DIRECTIONS),
    attack_cycles: int | None = options.int_option(None, "--attack-cycles", help="attack annealing cycles (default 5)",
                                                   ge=1, le=10),
    attack_alpha: float | None = options.float_option(None, "--attack-alpha", help="attack cooling rate "
                                                      "(default 0.98)", gt=0.0, lt=1.0),
    progress: str = options.choice_option("auto", "--progress", choices=PROGRESS_MODES, noun="progress mode",
                                          help="auto, rich, plain or off"),
    json_out: bool = typer.Option(False, "--json", help="print the summary as JSON"),
    estimate: bool = typer.Option(False, "--estimate", help="print the selection's expected CPU and wall time "
                                                            "(jobs the store finished count 0); run nothing"),
    costs: Path | None = options.input_file_option(None, "--costs", help="--estimate: per-job costs file "
                                                                         "(default: the shipped one)"),
) -> None:
    """Run (or resume) the benchmark: attack jobs, then every measurement, committed job by job."""
    if quick and (objects is not None or ranks is not None):
        raise UserError("--quick fixes the objects and ranks; drop --objects / --ranks or --quick")
    if costs is not None and not estimate:
        raise UserError("--costs is read by --estimate only; add --estimate or drop --costs")
    if estimate and executor == "ray" and workers is None:
        raise UserError("--estimate with --executor ray needs --workers (the cluster's CPUs are not asked)")
    if estimate and progress != "auto":
        raise UserError("--estimate runs nothing, so it shows no progress; drop --progress")
    engine_list = options.check_names(engines or ",".join(DEFAULT_ENGINES), "--engines", available_engines(),
                                      "engine")
    for e in engine_list:
        require_installed(e)
    the_suite = load_suite(suite)
    object_list = (list(QUICK_OBJECTS) if quick else
                   _split(objects, "--objects") if objects is not None else [o.name for o in the_suite.objects])
    rank_list = list(QUICK_RANKS) if quick else None
    if ranks is not None:
        rank_list = [int(x) for x in _split(ranks, "--ranks")]
    attack = {k: v for k, v in {"cycles": attack_cycles, "alpha": attack_alpha}.items() if v is not None}
    prof = common.profile_from_options(profile, DEFAULT_PROFILE, mu, gamma, fingertip, gripper_model)
    cm = prof.contact_model()
    try:
        from advgrasp_xsim.attack.run import AttackParams

        AttackParams(**attack)
    except ValueError as err:
        raise UserError(f"attack settings: {str(err).splitlines()[-1]}") from None
    sel = Selection(objects=object_list, families=options.check_names(families, "--families", FAMILIES),
                    ranks=rank_list, methods=options.check_names(methods, "--methods", VARIANTS), engines=engine_list,
                    metrics=options.check_names(metrics, "--metrics", METRIC_KINDS))
    st = Settings(mu=cm.mu, gamma=cm.gamma, seed=seed, mode=mode, fingertip=prof.fingertip,
                  gripper_model=prof.gripper_model, attack=attack,
                  profile=None if prof.name == "exact" else prof.key(),  # exact: the keys of before profiles
                  n_directions=directions, classifier=classifier, hold_force=hold_force, pose_samples=pose_samples,
                  collision=collision)
    if estimate:
        _print_estimate(the_suite, sel, st, store, costs, executor, workers, json_out)
        return
    cfg = RunConfig(suite_file=suite, store=store, objects_dir=_objects_root(objects_dir), executor=executor,
                    workers=workers, timeout_s=timeout or None, ray_address=ray_address, progress=progress)
    from advgrasp_xsim.backends.versions import say_once_now

    for engine in engine_list:
        say_once_now(engine)  # at the start of a long run, not at its end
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


def _hours(h: float) -> str:
    """1.7, 16.0; small ones with two significant digits (0.013)."""
    return f"{h:.1f}" if h >= 1.0 else f"{h:.2g}"


def _print_estimate(the_suite: Any, sel: Selection, st: Settings, store: Path, costs: Path | None, executor: str,
                    workers: int | None, json_out: bool) -> None:
    """`bench run --estimate`: plan the jobs, count the store's finished ones as 0, print hours; write nothing."""
    from advgrasp_xsim.runner.estimate import estimate, finished_keys, load_costs, local_cores
    from advgrasp_xsim.runner.jobs import plan

    table = load_costs(costs)
    jobs = plan(the_suite, sel, st)
    if not jobs:
        raise UserError("the selection holds no grasp: check --objects, --families and --ranks against the suite")
    cores = local_cores() if executor == "local" else None
    n_workers = workers if workers is not None else (cores or 1)
    done = finished_keys(store) if store.exists() else set()
    est = estimate(jobs, done, table, n_workers, cores)
    if json_out:
        common.print_json(est)
        return
    out = Console()
    out.print(f"estimate: {_hours(est['wall_hours'])} h wall on {n_workers} workers, {_hours(est['cpu_hours'])} CPU h "
              f"({est['to_run']} of {est['jobs']} jobs to run; nothing was run)", soft_wrap=True)
    t = Table(title="per job kind")
    for c in ("kind", "jobs", "to run", "CPU h"):
        t.add_column(c, justify="left" if c == "kind" else "right")
    for kind, k in est["by_kind"].items():
        t.add_row(kind, str(k["jobs"]), str(k["to_run"]), _hours(k["cpu_hours"]))
    out.print(t)
    for what in ("approximate", "unmeasured"):
        if est[what]:
            note = ("priced from similar groups" if what == "approximate" else "no measured cost: counted as 0")
            out.print(f"{what} ({note}): {', '.join(est[what])}", soft_wrap=True)
    m = est["costs_measured"]
    out.print(f"per-job costs: measured {m.get('date', '?')} ({m.get('source', '?')})", soft_wrap=True)


def status_data(store: Path, reasons: int = 20) -> dict[str, Any]:
    """Jobs by state per kind, engine and variant, and the failures' reasons (most frequent first)."""
    con = open_readonly(store)
    try:
        rows = con.execute("SELECT kind, coalesce(engine, '-'), coalesce(variant, '-'), status, count(*) FROM jobs "
                           "GROUP BY 1, 2, 3, 4 ORDER BY 1, 2, 3, 4").fetchall()
        fails = con.execute("SELECT kind, reason, count(*), min(label) FROM jobs WHERE status IN ('failed', "
                            "'invalid', 'unreachable') GROUP BY kind, reason ORDER BY 3 DESC LIMIT ?",
                            (reasons,)).fetchall()
        runs = run_history(con)
    except sqlite3.DatabaseError as err:
        raise UserError(f"{store}: cannot read the store ({err})") from None
    finally:
        con.close()
    groups: dict[str, dict[str, int]] = {}
    for kind, engine, variant, status, n in rows:
        groups.setdefault(f"{kind}|{engine}|{variant}", {})[status] = n
    return {"store": str(store), "groups": groups, "writer": store_writer(store), "runs": runs,
            "failures": [{"kind": k, "reason": r, "count": n, "example": lbl} for k, r, n, lbl in fails]}


@app.command("status")
def status(store: Path = typer.Option(..., "--store", help="results store (an existing SQLite file)"),
           json_out: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Jobs by state (pending, running, done, failed, invalid, unreachable) per kind, engine and method; reasons."""
    data = status_data(options.check_store_file(store, "--store", must_exist=True))
    if json_out:
        common.print_json(data)
        return
    states = ("pending", "running", "done", "failed", "invalid", "unreachable")
    t = Table(title=f"bench store {store}")
    for c in ("kind", "engine", "variant", *states):
        t.add_column(c, justify="right" if c in states else "left")
    for g, counts in data["groups"].items():
        t.add_row(*g.split("|"), *[str(counts.get(s, 0)) for s in states])
    out = Console()
    out.print(t)
    for f in data["failures"]:
        out.print(f"{f['count']} x {f['kind']}: {f['reason']} (e.g. {f['example']})")
    for r in data["runs"]:
        out.print(f"run {r['id']}: {r['end']}", soft_wrap=True)
    if data["writer"] is not None:
        out.print(f"being written now by {data['writer']}", soft_wrap=True)


EXPORT_COLUMNS = ("key", "object", "family", "rank", "gripper", "variant", "attack_key", "mesh_sha256", "engine",
                  "engine_version", "metric", "mode", "fingertip", "gripper_model", "mu", "gamma", "contact_model",
                  "settings_hash", "seed", "status", "reason", "value", "bound", "bound_value", "protocol_status",
                  "unit", "resolution", "analytic", "held", "hold_force", "grip_force_n", "pose_sample", "trials",
                  "wall_seconds", "package_version", "result")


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
def export(store: Path = typer.Option(..., "--store", help="results store (an existing SQLite file)"),
           csv_out: Path | None = options.out_file_option(None, "--csv", help="write a CSV file"),
           parquet_out: Path | None = options.out_file_option(None, "--parquet",
                                                              help="write a Parquet file (needs pyarrow)")) -> None:
    """One row per measurement with every input and the result, as CSV or Parquet."""
    # The store is checked in the body, first, so that a bad --csv / --parquet (checked at parse time) is the
    # error named when both are wrong; nothing is read before every check passed.
    store = options.check_store_file(store, "--store", must_exist=True)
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
    flag = "--csv" if csv_out is not None else "--parquet"
    try:
        with atomic_file(target, flag) as tmp:
            if csv_out is not None:
                with open(tmp, "w", newline="") as f:
                    w = csv.DictWriter(f, fieldnames=list(EXPORT_COLUMNS))
                    w.writeheader()
                    w.writerows(rows)
            else:
                table = pa.Table.from_pylist(rows) if rows else pa.table({c: [] for c in EXPORT_COLUMNS})
                pq.write_table(table, tmp)
    except OSError as err:
        raise UserError(f"cannot write {target}: {err.strerror}") from None
    common.console.print(f"wrote {len(rows)} measurements to {target}")


__all__ = ["app", "export_rows", "status_data"]
