"""`advgrasp-xsim suite build | show | grasp`: the AdvGrasp-20 grasp suite (docs/SUITE.md).

`build` samples the three grasp families per object, filters them (analytic force closure, coal collision,
the PyBullet lift) and writes one versioned suite file; `show` tabulates a suite file; `grasp` writes one
of its grasps as a grasp file every other command accepts. Reading a suite always checks the meshes'
sha256 against the objects directory, so a suite built on other meshes is refused.
"""

from __future__ import annotations


import re
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import objects_dir as default_objects_dir
from advgrasp_xsim.outputs import atomic_file
from advgrasp_xsim.progress import make_progress
from advgrasp_xsim.suite.model import FAMILIES, Suite, SuiteObject, load_suite, verify_meshes

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="The AdvGrasp-20 grasp suite: build, show, export one grasp.")

ENGINE_ORDER = ("pybullet", "mujoco", "sapien")
#: Request-cost limits: spawned build processes, PyBullet lift trials per family, a grasp's rank in a family.
MAX_WORKERS = 64
MAX_TRIALS_PER_FAMILY = 1000
MAX_RANK = 1000


def _split(text: str | None) -> list[str] | None:
    if text is None:
        return None
    # a comma followed by a letter starts a new name; builtin parameters keep theirs (size=0.3,0.3,0.3)
    items = [x.strip() for x in re.split(r",(?=\s*[A-Za-z_])", text) if x.strip()]
    if not items:
        raise UserError("--objects needs at least one name")
    return items


def _record_engines(text: str) -> tuple[str, ...]:
    from advgrasp_xsim.backends.registry import ENGINES

    if text.strip().lower() in ("", "none"):
        return ()
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    for n in names:
        if n not in ENGINES:
            raise UserError(f"--record-engines: unknown engine {n!r}; choose from {', '.join(sorted(ENGINES))}")
        if n == "pybullet":
            raise UserError("--record-engines: pybullet is the filter engine; its verdict is always recorded")
    return names


def _record_engines_text(text: str) -> str:
    """--record-engines, checked at parse time (before any object is resolved)."""
    _record_engines(str(text))
    return str(text)


_record_engines_text.__name__ = "ENGINES"


def _suite_file(text: str) -> Path:
    return options.check_input_file(str(text), "FILE")


_suite_file.__name__ = "FILE"


def _family(text: str) -> str:
    return options.check_choice(str(text), "FAMILY", FAMILIES, "family")


_family.__name__ = "|".join(FAMILIES)
_family.choices = FAMILIES  # type: ignore[attr-defined]


def _checked(path: Path, objects_dir: Path | None, no_verify: bool, names: list[str] | None = None) -> Suite:
    suite = load_suite(path)
    if no_verify:
        return suite
    scanned = [o for o in (suite.objects if names is None else [suite.object(n) for n in names])
               if not o.source.startswith("builtin:")]
    root = default_objects_dir(objects_dir)
    if scanned and root is None:
        raise UserError("the suite's meshes must be checked: pass --objects-dir (or set ADVGRASP_OBJECTS), "
                        "or --no-verify")
    verify_meshes(suite, root if root is not None else Path("."), names)
    return suite


@app.command("build")
def build(
    out: Path = options.out_file_option(..., "--out", help="suite file to write (JSON)"),
    objects_dir: Path | None = common.ObjectsDirOpt,
    objects: str | None = typer.Option(None, "--objects", help="comma-separated manifest names or builtin: "
                                                               "sources (default: every manifest object)"),
    seed: int = options.seed_option("seed; each object's RNG derives from it and the object name"),
    workers: int = options.int_option(2, "--workers", help="parallel object builds (spawned processes)",
                                      ge=1, le=MAX_WORKERS),
    record_engines: str = typer.Option("mujoco,sapien", "--record-engines", parser=_record_engines_text,
                                       help="engines whose verdicts are recorded next to PyBullet's (or none)"),
    max_trials: int | None = options.int_option(None, "--max-trials", help="PyBullet lift trials per family at "
                                                "most (default 30)", ge=1, le=MAX_TRIALS_PER_FAMILY),
    gripper_model: str | None = common.GripperModelOpt,
    profile: str | None = options.profile_option("exact", help="physics profile of the lift filter (default: "
                                                 "exact, the suite's own setting); --gripper-model overrides it"),
) -> None:
    """Build the grasp suite: three families per object, collision and lift filtered, one versioned file."""
    from advgrasp_xsim.suite.build import build_suite, command_line, resolve_objects, write_suite
    from advgrasp_xsim.suite.settings import LiftSettings, SuiteSettings

    root = default_objects_dir(objects_dir)
    refs = resolve_objects(_split(objects), root)
    prof = common.profile_from_options(profile, "exact", gripper_model=gripper_model)
    physics = ({} if profile is None else
               {"fingertip": prof.fingertip, "mu": prof.contact_mu, "gamma_m": prof.gamma_m, "profile": prof.key()})
    lift = LiftSettings(record_engines=_record_engines(record_engines), gripper_model=prof.gripper_model, **physics,
                        **({"max_trials_per_family": max_trials} if max_trials is not None else {}))
    settings = SuiteSettings(lift=lift)
    console = common.console

    def line(name: str, o: SuiteObject, wall: float) -> None:
        kept = " ".join(f"{f} {len(o.family_grasps(f))}" for f in FAMILIES)
        msg = f"{name}: {kept} ({wall:.0f} s)"
        if console.is_terminal:
            console.print(msg)
        else:  # one line per finished object: a log shows what each build kept
            typer.echo(msg, err=True)
        progress.advance(task)

    if not console.is_terminal:
        typer.echo(f"suite build: {len(refs)} objects, {workers} workers, seed {seed}", err=True)
    with make_progress(TextColumn("suite build"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       console=console) as progress:
        task = progress.add_task("suite build: objects", total=len(refs))
        suite, stats = build_suite(refs, root, seed, settings, command_line(), workers, on_done=line)
    with atomic_file(out) as tmp:
        write_suite(suite, tmp)
    n = sum(len(o.grasps) for o in suite.objects)
    short = sum(len(o.shortfalls) for o in suite.objects)
    typer.echo(f"wrote {out}: {len(suite.objects)} objects, {n} grasps, {short} shortfalls; "
               f"{stats.wall_s:.0f} s wall, {stats.cpu_s:.0f} s CPU in the object builds")


def _rate(o: SuiteObject, family: str, engine: str) -> str:
    gs = o.family_grasps(family)
    vs = [g.holds.get(engine) for g in gs]
    valid = [v for v in vs if v is not None and v.held is not None]
    if not valid:
        return "-"
    return f"{sum(bool(v.held) for v in valid)}/{len(valid)}"


def summary_rows(suite: Suite) -> list[dict]:
    """One row per object and family: kept, widths, scores, hold counts per engine."""
    rows = []
    for o in suite.objects:
        for f in FAMILIES:
            gs = o.family_grasps(f)
            rows.append({
                "object": o.name, "family": f, "kept": len(gs),
                "wanted": suite.settings.get("grasps_per_family", 5),
                "width_mm": [round(g.width_m * 1000, 1) for g in gs],
                "score_name": gs[0].score_name if gs else None,
                "scores": [g.score for g in gs],
                "holds": {e: _rate(o, f, e) for e in ENGINE_ORDER},
            })
    return rows


def hold_rates(suite: Suite) -> dict[str, dict[str, tuple[int, int]]]:
    """family -> engine -> (held, valid verdicts) over all kept grasps."""
    out: dict[str, dict[str, tuple[int, int]]] = {}
    for f in FAMILIES:
        for e in ENGINE_ORDER:
            vs = [g.holds[e] for o in suite.objects for g in o.family_grasps(f) if e in g.holds]
            valid = [v for v in vs if v.held is not None]
            out.setdefault(f, {})[e] = (sum(bool(v.held) for v in valid), len(valid))
    return out


def markdown_summary(suite: Suite) -> str:
    """The per-object table (kept per family, PyBullet/MuJoCo/SAPIEN holds) and the per-family hold rates."""
    head = "| object | " + " | ".join(f"{f} kept | {f} holds pb/mj/sp" for f in FAMILIES) + " |"
    lines = [head, "|---|" + "---|---|" * len(FAMILIES)]
    for o in suite.objects:
        cells = []
        for f in FAMILIES:
            cells.append(str(len(o.family_grasps(f))))
            cells.append(" / ".join(_rate(o, f, e) for e in ENGINE_ORDER))
        lines.append(f"| {o.name} | " + " | ".join(cells) + " |")
    lines += ["", "| family | grasps kept | " + " | ".join(f"{e} hold rate" for e in ENGINE_ORDER) + " |",
              "|---|---|" + "---|" * len(ENGINE_ORDER)]
    rates = hold_rates(suite)
    for f in FAMILIES:
        kept = sum(len(o.family_grasps(f)) for o in suite.objects)
        cells = []
        for e in ENGINE_ORDER:
            h, n = rates[f][e]
            cells.append(f"{h}/{n} ({100 * h / n:.0f}%)" if n else "-")
        lines.append(f"| {f} | {kept} of {len(suite.objects) * suite.settings.get('grasps_per_family', 5)} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


@app.command("show")
def show(
    file: Path = typer.Argument(..., parser=_suite_file, help="suite file"),
    objects_dir: Path | None = common.ObjectsDirOpt,
    no_verify: bool = typer.Option(False, "--no-verify", help="do not check the meshes' sha256"),
    json: bool = common.JsonOpt,
    markdown: bool = typer.Option(False, "--markdown", help="print the table and hold rates as Markdown"),
) -> None:
    """Tabulate a suite: per object and family the grasps kept, widths, scores and hold verdicts."""
    suite = _checked(file, objects_dir, no_verify)
    rows = summary_rows(suite)
    if json:
        common.print_json({"name": suite.name, "version": suite.version, "seed": suite.seed,
                           "command": suite.command, "rows": rows})
        return
    if markdown:
        typer.echo(markdown_summary(suite))
        return
    t = Table(title=f"{suite.name} (seed {suite.seed}, {len(suite.objects)} objects)")
    for col in ("object", "family", "kept", "width mm", "score", *ENGINE_ORDER):
        t.add_column(col)
    for r in rows:
        sc = r["scores"]
        score = f"{r['score_name']} {min(sc):.3g}..{max(sc):.3g}" if sc else "-"
        w = r["width_mm"]
        t.add_row(r["object"], r["family"], f"{r['kept']}/{r['wanted']}",
                  f"{min(w):.0f}..{max(w):.0f}" if w else "-", score, *(r["holds"][e] for e in ENGINE_ORDER))
    from rich.console import Console

    Console(width=140).print(t)


@app.command("grasp")
def grasp(
    file: Path = typer.Argument(..., parser=_suite_file, help="suite file"),
    object: str = typer.Argument(..., help="object name in the suite"),
    family: str = typer.Argument(..., parser=_family, help="dexnet, graspnet or gendex"),
    rank: int = typer.Argument(..., parser=options.bounded_int("RANK", 1, MAX_RANK),
                               help=f"1-based rank within the family [>= 1, <= {MAX_RANK}]"),
    out: Path = options.out_file_option(..., "--out", help="grasp file to write (JSON)"),
    objects_dir: Path | None = common.ObjectsDirOpt,
    no_verify: bool = typer.Option(False, "--no-verify", help="do not check the mesh's sha256"),
) -> None:
    """Write one grasp of the suite as a grasp file (for metrics, trial, attack, xsim)."""
    suite = _checked(file, objects_dir, no_verify, [object])
    g = suite.grasp(object, family, rank)
    with atomic_file(out) as tmp:
        tmp.write_text(g.grasp.model_dump_json(indent=2) + "\n")
    src = suite.object(object).source
    typer.echo(f"wrote {out}: {object} {family} rank {rank} ({g.score_name} {g.score:.4g}); "
               f"use it with --object {src} --grasp {out}")

