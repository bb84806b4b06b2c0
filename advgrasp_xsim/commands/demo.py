"""`advgrasp-xsim demo`: the first command to run. Analytic metrics of a grasp on a built-in object, an AdvGrasp
attack, MinGF / MaxLM / MaxED in every installed engine for the original and the adversarial object; a
side-by-side table on stdout and everything in `--out` (meshes, results.json, SUMMARY.md). Orchestration lives
in `advgrasp_xsim.reports.demo`; this module parses options and shows progress (stderr, when a terminal)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, SpinnerColumn, TextColumn, TaskID, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim.backends.grippers import FINGERTIPS
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.progress import make_progress
from advgrasp_xsim.reports.demo import DEFAULT_OBJECT, DemoCallbacks, DemoOptions, run_demo


def command(
    object: str = typer.Option(DEFAULT_OBJECT, "--object",
                               help="built-in name or mesh file (default: the 6 x 10 x 6 cm box)"),
    full: bool = typer.Option(False, "--full", help="the method's attack schedule (5 x 912 proposals) and MaxED over "
                                                    "50 directions (default: 2 x 175 proposals, 16 directions)"),
    out: Path = options.out_dir_option(Path("demo"), "--out", help="output directory (written all at once at the "
                                       "end, or not at all)"),
    engines: str | None = typer.Option(None, "--engines",
                                       help="comma-separated engines (default: every registered one)"),
    seed: int = options.seed_option("attack seed; the same seed gives the same demo"),
    fingertip: str | None = options.choice_option(None, "--fingertip", choices=FINGERTIPS,
                                                  help="point (5 mm sphere: one contact per finger, as the "
                                  "analytic model assumes, so simulation and analysis are comparable) or pad (the "
                                  "flat Robotiq-size pad that trial and xsim use by default); default: the profile's"),
    profile: str | None = options.profile_option("analytic"),
    collision: str = common.CollisionOpt,
    workers: int | None = options.int_option(None, "--workers", help="parallel processes (default: cores)",
                                             ge=1, le=256),
    json: bool = common.JsonOpt,
) -> None:
    """Run the whole pipeline once: analytic metrics, attack, simulation in every engine, table and files."""
    prof = common.profile_from_options(profile, "analytic", fingertip=fingertip)
    if prof.gripper_model != "parametric":
        raise UserError(f"--profile {prof.label}: the demo runs the parametric hand only")
    engine_list = None
    if engines is not None:
        engine_list = list(dict.fromkeys(x.strip() for x in engines.split(",") if x.strip()))
        if not engine_list:
            raise UserError("--engines needs at least one name")
    opts = DemoOptions(object=object, full=full, out=out, engines=engine_list, seed=seed, fingertip=prof.fingertip,
                       mu=prof.contact_mu, gamma_m=prof.gamma_m, profile=prof.key(), workers=workers,
                       collision=collision)
    console = common.console
    with make_progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                       TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=console, transient=False,
                       disable=json) as bar:
        stages: dict[str, TaskID] = {}
        jobs: dict[int, TaskID] = {}
        labels: list[str] = []

        def stage(text: str) -> None:
            stages[text] = bar.add_task(text, total=None, info="")

        def stage_done(text: str, seconds: float) -> None:
            bar.update(stages[text], total=1, completed=1, info="done")

        def start_jobs(names: list[str]) -> None:
            labels[:] = names
            for i, name in enumerate(names):
                jobs[i] = bar.add_task(f"{name}: waiting", total=None, info="")

        def job_progress(i: int, trials: int, label: str) -> None:
            bar.update(jobs[i], description=f"{labels[i]}: {label}", info=f"{trials} trials")

        def job_done(i: int) -> None:
            bar.update(jobs[i], total=1, completed=1, description=f"{labels[i]}: done")

        report = run_demo(opts, DemoCallbacks(stage, stage_done, start_jobs, job_progress, job_done))
    if json:
        common.print_json(report)
        return
    t = Table(title=f"{report['object']}, {report['mass_kg']:g} kg, default two-finger grasp, {report['fingertip']} "
                    f"fingertips, profile {report['profile']['name']}, mu {report['contact_model']['mu']:g}, "
                    f"gamma {report['contact_model']['gamma']:g} m, "
                    f"seed {report['seed']}")
    for col, just in (("quantity", "left"), ("original", "right"), ("adversarial", "right"), ("change", "right")):
        t.add_column(col, justify=just)  # type: ignore[arg-type]
    for r in report["table"]:
        t.add_row(r["quantity"], r["original"], r["adversarial"], r["change"])
    stdout = Console()
    stdout.print(t)
    for note in report["notes"]:
        stdout.print(f"note: {note}")
    for e, info in report["engines"].items():
        if info["error"]:
            stdout.print(f"{e}: {info['error']}")
    stdout.print(f"wrote {out}/ (original and adversarial meshes, attack.json, results.json, SUMMARY.md) in "
                 f"{report['timings_s']['total']:.0f} s")
