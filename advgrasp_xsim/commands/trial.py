"""`advgrasp-xsim trial`: execute a grasp in a physics engine and measure MinGF, MaxLM or MaxED.

Human output is a short table; `--json` prints the full ProtocolResult (engine and version, metric, value
or bound, unit, mode, held_at_start, trials, sim_seconds, wall_seconds, settings, per-level records).
A progress bar runs on stderr when it is a terminal.
"""

from __future__ import annotations

from pathlib import Path

from rich.progress import BarColumn, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim.backends.grippers import FINGERTIPS
from advgrasp_xsim.backends.registry import available_engines, get_backend
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.protocols import METRICS, MODES, maxed, maxlm, mingf
from advgrasp_xsim.progress import make_progress
from advgrasp_xsim.reports.notes import analytic_disagreement
from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction, measure

#: Request-cost and meaning limits of the trial options (each trial is seconds of simulated time).
MAX_DIRECTIONS = 1000
MAX_GRIP_N = 10_000.0
MAX_CAP_KG = 1000.0
MAX_CAP_N = 100_000.0


def check_cap(metric: str, cap: float | None) -> None:
    """A search limit must lie above the search's start (else "MaxLM >= cap" says nothing) and below a bound."""
    if cap is None:
        return
    if metric == "maxlm":
        options.check_range(cap, f"--cap for maxlm (kg; the search starts at {maxlm.START_KG:g} kg)",
                            gt=maxlm.START_KG, le=MAX_CAP_KG)
    elif metric == "maxed":
        options.check_range(cap, f"--cap for maxed (N; the search starts at {maxed.START_N:g} N)",
                            gt=maxed.START_N, le=MAX_CAP_N)


def _choice(value: str, allowed: tuple[str, ...] | list[str], flag: str) -> str:
    if value not in allowed:
        raise UserError(f"{flag} must be one of {', '.join(allowed)}, got {value!r}")
    return value


def command(
    object: str = common.ObjectOpt,
    grasp: Path | None = common.GraspOpt,
    gripper: str = common.GripperOpt,
    engine: str = options.choice_option("pybullet", "--engine", choices=available_engines(), noun="engine",
                                        help="physics engine: " + ", ".join(available_engines())),
    metric: str = options.choice_option(..., "--metric", choices=METRICS, help="mingf, maxlm or maxed"),
    mode: str = options.choice_option("fast", "--mode", choices=MODES, help="paper (the method's exact sweeps) or "
                                      "fast (bracket and bisect to the same resolution)"),
    fingertip: str | None = options.choice_option(None, "--fingertip", choices=FINGERTIPS, help="pad (the flat "
                                                  "Robotiq 2F-85-size pad of the real gripper) or point (a 5 mm "
                                                  "sphere, one contact per finger, the analytic model's); default: "
                                                  "the profile's"),
    gripper_model: str | None = common.GripperModelOpt,
    profile: str | None = options.profile_option("exact"),
    mass: float | None = options.float_option(None, "--mass", help="held mass in kg for mingf and maxed (default 1)",
                                              gt=common.MASS_GT_KG, le=common.MASS_MAX_KG),
    grip_force: float | None = options.float_option(None, "--grip-force", help="grip force per finger in N for "
                                                    "maxlm and maxed (default 50)", gt=0.0, le=MAX_GRIP_N),
    cap: float | None = options.float_option(None, "--cap", help="search limit: maxlm in kg (default 50, above "
                                             "the 1 kg start, at most 1000), maxed in N (default 1000, above the 1 N "
                                             "start, at most 100000); a held limit is reported as a bound", gt=0.0),
    directions: int | None = options.int_option(None, "--directions", help="maxed: disturbance directions "
                                                "(default 50)", ge=1, le=MAX_DIRECTIONS),
    mu: float | None = common.ProfileMuOpt,
    gamma: float | None = common.ProfileGammaOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """Execute the grasp in a physics engine and measure MinGF, MaxLM or MaxED."""
    _choice(metric, METRICS, "--metric")
    _choice(mode, MODES, "--mode")
    if metric == "maxlm" and mass is not None:
        raise UserError("--mass does not apply to maxlm: it searches the mass (from 1 kg up)")
    if metric == "mingf" and grip_force is not None:
        raise UserError("--grip-force does not apply to mingf: it searches the grip force (from 50 N down)")
    if metric == "mingf" and cap is not None:
        raise UserError(f"--cap does not apply to mingf: its search ends at {mingf.FLOOR_N:g} N")
    if metric != "maxed" and directions is not None:
        raise UserError("--directions applies to maxed only")
    check_cap(metric, cap)
    prof = common.profile_from_options(profile, "exact", mu, gamma, fingertip, gripper_model)
    cm = prof.contact_model()
    obj = common.object_from_options(object, None, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper)
    held_mass = mingf.MASS_KG if mass is None else mass
    force = maxlm.GRIP_N if grip_force is None else grip_force
    opts = MetricOptions(
        mass_kg=held_mass, grip_force_n=force,
        cap_kg=maxlm.CAP_KG if cap is None or metric != "maxlm" else cap,
        cap_n=maxed.CAP_N if cap is None or metric != "maxed" else cap,
        n_directions=maxed.N_DIRECTIONS if directions is None else directions,
    )
    analytic = analytic_prediction(obj, gr, cm, metric, opts)  # type: ignore[arg-type]

    backend = get_backend(engine, gripper_model=prof.gripper_model)
    console = common.console
    with backend, make_progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                TextColumn("{task.completed} trials"), TimeElapsedColumn(), console=console,
                                transient=True, disable=json) as bar:
        task = bar.add_task("setting up", total=None)

        def progress(n: int, label: str) -> None:
            bar.update(task, completed=n, description=label)

        backend.setup(obj, gr, cm, prof.fingertip)
        res = measure(backend, metric, mode, opts, analytic, progress)  # type: ignore[arg-type]
    res = res.model_copy(update={"extra": {**res.extra, "profile": prof.key()}})
    note = analytic_disagreement(engine, metric, analytic, res.model_dump(mode="python"))
    if json:
        common.print_json({**res.model_dump(mode="python"), **({"notes": [note]} if note else {})})
        return
    hand = (f"{res.hand.get('model', 'robotiq')} hand" if res.gripper_model == "robotiq"
            else f"{res.fingertip} fingertips")
    t = Table(title=f"{res.object}, {res.gripper}, {hand}, {res.engine_version}, {mode} mode, "
                    f"profile {prof.label} ({prof.sha}), mu {cm.mu}, gamma {cm.gamma} m")
    t.add_column("")
    t.add_column("value", justify="right")
    t.add_row("result", res.display)
    t.add_row("status", res.status)
    t.add_row("held at start", str(res.held_at_start))
    t.add_row("trials", str(res.trials))
    t.add_row("simulated / wall seconds", f"{res.sim_seconds:.1f} / {res.wall_seconds:.2f}")
    t.add_row("analytic prediction" + (" (static bound)" if metric == "maxed" else ""),
              "none: the analytic model finds no holding forces" if analytic is None else f"{analytic:.3f} {res.unit}")
    for r in res.invalid_reasons[:3]:
        t.add_row("invalid", r)
    from rich.console import Console

    out = Console()
    out.print(t)
    if note:
        out.print(f"note: {note}")
    for hand_note in res.hand.get("notes", []):
        out.print(f"note: {hand_note}")
