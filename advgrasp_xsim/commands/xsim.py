"""`advgrasp-xsim xsim`: one grasp, every metric, every engine, side by side with the analytic prediction.

Each (engine, metric) pair is one job on its own backend; jobs run in parallel processes when more than one
core is available. An engine that is not installed (or fails) is reported in its column and the others still
run. The table has one row per metric, one column per engine, the analytic prediction and the spread across
engines (max - min of the engines' values, and that relative to their mean).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim.backends.grippers import FINGERTIPS
from advgrasp_xsim.backends.registry import available_engines, is_installed, not_installed_message
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.commands.trial import MAX_DIRECTIONS
from advgrasp_xsim.progress import make_progress
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.protocols.measure import UNITS, MetricOptions, analytic_prediction
from advgrasp_xsim.protocols.result import METRICS
from advgrasp_xsim.protocols.sweep import MODES
from advgrasp_xsim.protocols.jobs import Job, run_job, run_jobs
from advgrasp_xsim.reports.crossengine import spread
from advgrasp_xsim.reports.notes import analytic_disagreement
from advgrasp_xsim.reports.crossengine import short as _short

__all__ = ["command", "run_job", "spread"]

MAX_WORKERS = 256


def _split(text: str, allowed: tuple[str, ...] | list[str], flag: str) -> list[str]:
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise UserError(f"{flag} needs at least one name")
    for x in items:
        if x not in allowed:
            raise UserError(f"{flag}: unknown {x!r}; choose from {', '.join(allowed)}")
    return list(dict.fromkeys(items))  # keep order, drop repeats


class _BarSink:
    """Routes (job, trials, label) progress messages to the job's progress bar."""

    def __init__(self, bar: Any, tasks: dict[int, Any], jobs: list[tuple[str, str]]):
        self.bar, self.tasks, self.jobs = bar, tasks, jobs

    def __call__(self, job: int, n: int, label: str) -> None:
        self.bar.update(self.tasks[job], trials=n, description=f"{self.jobs[job][0]} {label}")


def command(
    object: str = common.ObjectOpt,
    grasp: Path | None = common.GraspOpt,
    gripper: str = common.GripperOpt,
    engines: str = typer.Option(",".join(available_engines()), "--engines", help="comma-separated engines"),
    metrics: str = typer.Option(",".join(METRICS), "--metrics", help="comma-separated: mingf, maxlm, maxed"),
    mode: str = options.choice_option("fast", "--mode", choices=MODES, help="paper or fast"),
    fingertip: str | None = options.choice_option(None, "--fingertip", choices=FINGERTIPS, help="pad (the flat "
                                                  "Robotiq-size pad of the real gripper) or point (5 mm sphere, the "
                                                  "analytic contact); default: the profile's"),
    gripper_model: str | None = common.GripperModelOpt,
    profile: str | None = options.profile_option("exact"),
    directions: int = options.int_option(MetricOptions.n_directions, "--directions", help="maxed: disturbance "
                                         "directions", ge=1, le=MAX_DIRECTIONS),
    workers: int | None = options.int_option(None, "--workers", help="parallel processes (default: cores, at most "
                                             "jobs)", ge=1, le=MAX_WORKERS),
    mu: float | None = common.ProfileMuOpt,
    gamma: float | None = common.ProfileGammaOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """Run MinGF / MaxLM / MaxED in several engines and show where they agree."""
    engine_list = _split(engines, available_engines(), "--engines")
    metric_list = _split(metrics, METRICS, "--metrics")
    if mode not in MODES:
        raise UserError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    prof = common.profile_from_options(profile, "exact", mu, gamma, fingertip, gripper_model)
    cm, fingertip = prof.contact_model(), prof.fingertip
    obj = common.object_from_options(object, None, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper)
    opts = MetricOptions(n_directions=directions)
    analytic = {m: analytic_prediction(obj, gr, cm, m, opts) for m in metric_list}  # type: ignore[arg-type]

    errors: dict[str, str] = {}
    for e in engine_list:
        if not is_installed(e):
            errors[e] = not_installed_message(e)
    jobs = [(e, m) for e in engine_list if e not in errors for m in metric_list]
    n_workers = workers if workers is not None else min(len(jobs), os.cpu_count() or 1)
    n_workers = max(1, n_workers)
    results: dict[tuple[str, str], dict[str, Any]] = {}
    console: Console = common.console
    with make_progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[trials]} trials"),
                       TimeElapsedColumn(), console=console, transient=True, disable=json) as bar:
        tasks = {i: bar.add_task(f"{e} {m}: waiting", total=None, trials=0) for i, (e, m) in enumerate(jobs)}

        def done(i: int, _: dict[str, Any]) -> None:
            e, m = jobs[i]
            bar.update(tasks[i], total=1, completed=1, description=f"{e} {m}: done")

        specs = [Job(e, m, mode, obj, gr, cm, fingertip, opts, analytic[m], prof.gripper_model) for e, m in jobs]
        for (e, m), r in zip(jobs, run_jobs(specs, n_workers, _BarSink(bar, tasks, jobs), done)):
            results[(e, m)] = r

    data = _report(obj, gr, cm, fingertip, mode, engine_list, metric_list, analytic, results, errors)
    data["gripper_model"] = prof.gripper_model
    data["profile"] = {**prof.key(), **prof.model_dump(mode="json")}
    if json:
        common.print_json(data)
        return
    _print_table(data)


def _report(obj, gr, cm, fingertip, mode, engine_list, metric_list, analytic, results, errors) -> dict[str, Any]:
    engines_out: dict[str, Any] = {}
    for e in engine_list:
        versions = {r["result"]["engine_version"] for (ee, _), r in results.items() if ee == e and "result" in r}
        settings = next((r["result"]["settings"] for (ee, _), r in results.items() if ee == e and "result" in r), None)
        job_errors = [r["error"] for (ee, _), r in results.items() if ee == e and "error" in r]
        engines_out[e] = {"version": next(iter(versions), None), "settings": settings,
                          "error": errors.get(e) or (job_errors[0] if job_errors else None)}
    rows: dict[str, Any] = {}
    for m in metric_list:
        per_engine: dict[str, Any] = {}
        values: list[float] = []
        for e in engine_list:
            r = results.get((e, m))
            err = errors.get(e) or (r or {}).get("error")
            res = None if r is None else r.get("result")
            per_engine[e] = {"short": _short(res, err), "value": None if res is None else res["value"],
                             "result": res, "error": err}
            if res is not None and res["status"] == "ok" and res["value"] is not None:
                values.append(float(res["value"]))
        s_abs, s_rel = spread(values)
        rows[m] = {"unit": UNITS[m], "analytic": analytic[m], "engines": per_engine, "spread": s_abs,
                   "relative_spread": s_rel, "engines_with_value": len(values)}
    notes = [n for m in metric_list for e in engine_list
             if (n := analytic_disagreement(e, m, analytic[m], rows[m]["engines"][e]["result"])) is not None]
    return {"object": obj.name, "gripper": gr.gripper, "fingertip": fingertip, "mode": mode,
            "contact_model": cm.model_dump(), "engines": engines_out, "metrics": rows, "notes": notes}


def _print_table(data: dict[str, Any]) -> None:
    cm = data["contact_model"]
    hand = "Robotiq hand" if data.get("gripper_model") == "robotiq" else f"{data['fingertip']} fingertips"
    t = Table(title=f"{data['object']}, {data['gripper']}, {hand}, {data['mode']} mode, "
                    f"profile {data['profile']['name']} ({data['profile']['sha256_16']}), mu {cm['mu']}, "
                    f"gamma {cm['gamma']} m")
    t.add_column("metric")
    engines = list(data["engines"])
    for e in engines:
        v = data["engines"][e]["version"]
        t.add_column(e if v is None else v, justify="right")
    t.add_column("analytic", justify="right")
    t.add_column("spread", justify="right")
    labels = {"mingf": "MinGF (N, 1 kg)", "maxlm": "MaxLM (kg, 50 N)", "maxed": "MaxED (N, 1 kg, 50 N)"}
    for m, row in data["metrics"].items():
        a = row["analytic"]
        s = row["spread"]
        rel = row["relative_spread"]
        spread_txt = "-" if s is None else f"{s:.3g}" + ("" if rel is None else f" ({100 * rel:.0f}%)")
        analytic_txt = "none holds" if a is None or (isinstance(a, float) and math.isnan(a)) else f"{a:.3g}"
        if m == "maxed" and a is not None:
            analytic_txt += " (static)"
        t.add_row(labels[m], *[row["engines"][e]["short"] for e in engines], analytic_txt, spread_txt)
    Console().print(t)
    for note in data.get("notes", []):
        Console().print(f"note: {note}")
    for e, info in data["engines"].items():
        if info["error"]:
            common.console.print(f"{e}: {info['error']}")
