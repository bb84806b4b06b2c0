"""`advgrasp-xsim check`: the agreement properties over a user's own grasps, for CI.

Input: `--grasps FILE --object OBJ` (JSON lines, one grasp object per line, or `{"grasp": {...}, "id": ...}`;
blank lines and `#` comments skipped) or `--suite FILE` (a suite file; `--object NAME` keeps one of its objects).
Prints a table of pass / fail / explained / n/a per property and engine, the first counterexamples in words and,
with `--baseline`, the drift report. Exit codes: 0 nothing failed, 1 a property failed or a baseline drifted
beyond tolerance, 2 a user error. Progress lines go to stderr. docs/TESTING.md.
"""

from __future__ import annotations

import json as jsonlib
import os
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim import __version__
from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp, parse_model
from advgrasp_xsim.progress import make_progress
from advgrasp_xsim.testing import baseline as baselines
from advgrasp_xsim.testing.cases import MeshCase
from advgrasp_xsim.testing.checks import VERDICTS
from advgrasp_xsim.testing.engines import parse_engines
from advgrasp_xsim.testing.run import (Checked, failures, order_pairs, parse_properties, run_checks, select,
                                      summary)

#: How many failing records are printed in words.
SHOWN_COUNTEREXAMPLES = 3


def read_grasps(path: Path) -> list[tuple[str | None, Grasp]]:
    """(id or None, grasp) per non-empty line of a JSON-lines file; a bad line is a UserError naming it."""
    if not path.is_file():
        raise UserError(f"grasps file not found: {path}")
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError:
        raise UserError(f"{path} is not a text file") from None
    out: list[tuple[str | None, Grasp]] = []
    for n, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            data = jsonlib.loads(text)
        except jsonlib.JSONDecodeError as err:
            raise UserError(f"{path} line {n} is not valid JSON: {err.msg}") from None
        ident = None
        if isinstance(data, dict) and "grasp" in data:
            ident = None if data.get("id") is None else str(data["id"])
            data = data["grasp"]
        out.append((ident, parse_model(Grasp, data, f"grasp on {path} line {n}")))
    if not out:
        raise UserError(f"{path} holds no grasp (one JSON grasp object per line)")
    return out


def cases_from_grasps(path: Path, source: str, mass: float | None, mu: float, gamma: float,
                      objects_dir: str | None) -> list[tuple[str, MeshCase]]:
    from advgrasp_xsim.models import ContactModel, ObjectSpec
    from advgrasp_xsim.objects import load_object

    cm = ContactModel(mu=mu, gamma=gamma)
    spec = parse_model(ObjectSpec, {"source": source, **({"mass": mass} if mass is not None else {})}, "object")
    load_object(spec, objects_dir)  # a bad object is a user error before any engine starts
    out = []
    for i, (ident, g) in enumerate(read_grasps(path), 1):
        cid = ident or f"{source}#{i}"
        out.append((cid, MeshCase.make(source, g, cm, spec.mass, None, f"grasp {cid}", objects_dir)))
    return out


def cases_from_suite(path: Path, name: str | None, mass: float | None, mu: float, gamma: float,
                     objects_dir: str | None) -> list[tuple[str, MeshCase]]:
    from advgrasp_xsim.models import ContactModel
    from advgrasp_xsim.suite.model import load_suite, verify_meshes

    suite = load_suite(path)
    objs = suite.objects if name is None else [suite.object(name)]
    root = objects_dir or os.environ.get("ADVGRASP_OBJECTS")
    if root is None:
        raise UserError("a suite's objects need the scanned-objects directory: pass --objects-dir or set "
                        "ADVGRASP_OBJECTS")
    verify_meshes(suite, Path(root), [o.name for o in objs])
    cm = ContactModel(mu=mu, gamma=gamma)
    out = []
    for o in objs:
        for g in sorted(o.grasps, key=lambda g: (g.family, g.rank)):
            cid = f"{o.name}/{g.family}#{g.rank}"
            out.append((cid, MeshCase.make(o.source, g.grasp, cm, o.mass_kg if mass is None else mass, o.com_m,
                                           f"{g.family} #{g.rank}", str(root))))
    if not out:
        raise UserError(f"{path} holds no grasp" + (f" for {name}" if name else ""))
    return out


def expected_records(cases: list, engines: list[str], properties: list[str]) -> int:
    """How many records run_checks makes (the progress total): per case and engine for lift and closure, one
    cross-engine record per case, per comparable pair and engine for order."""
    per_case = len(engines) * (("lift" in properties) + ("closure" in properties)) + ("engines" in properties)
    pairs = len(order_pairs(cases)) * len(engines) if "order" in properties else 0
    return len(cases) * per_case + pairs


def _table(results: list[Checked]) -> Table:
    t = Table(title="agreement properties")
    t.add_column("property")
    t.add_column("engine")
    for v in VERDICTS:
        t.add_column(v, justify="right")
    for prop, by_engine in summary(results).items():
        for engine, counts in by_engine.items():
            t.add_row(prop, engine, *(str(counts[v]) for v in VERDICTS))
    return t


def _drift_lines(report: dict) -> list[str]:
    lines = [f"setting changed: {k}: {v['baseline']} -> {v['now']}" for k, v in report["settings_changed"].items()]
    for d in report["drifted"]:
        parts = []
        for c in d["changes"]:
            if "tolerance" in c:
                parts.append(f"{c['what']} {c['baseline']:.4g} -> {c['now']:.4g} (change {c['change']:+.4g}, "
                             f"allowed {c['tolerance']:.3g})")
            else:
                parts.append(f"{c['what']} {c['baseline']} -> {c['now']}")
        lines.append(f"DRIFT {d['property']} in {d['engine']} on {d['case']}: " + "; ".join(parts))
    if report["only_in_baseline"]:
        lines.append(f"{len(report['only_in_baseline'])} baseline record(s) not in this run")
    if report["only_in_this_run"]:
        lines.append(f"{len(report['only_in_this_run'])} record(s) not in the baseline")
    return lines


def _engines(text: str) -> str:
    """--engines, checked at parse time: every name registered and installed; an explicit empty list is refused
    (omit the option for every installed engine)."""
    if str(text).strip() == "":
        raise UserError("--engines needs at least one engine name (omit it for every installed engine)")
    parse_engines(str(text))
    return str(text)


def _properties(text: str) -> str:
    """--properties, checked at parse time."""
    if str(text).strip() == "":
        raise UserError("--properties needs at least one of lift, order, closure, engines (omit it for all)")
    parse_properties(str(text))
    return str(text)


_engines.__name__ = "ENGINES"
_properties.__name__ = "PROPERTIES"

#: At most this many grasps are checked in one run (each is several engine trials).
MAX_EXAMPLES = 100_000


def command(
    grasps: Path | None = options.input_file_option(None, "--grasps", help="JSON-lines file: one grasp object per "
                                                                          "line"),
    object: str | None = typer.Option(None, "--object",
                                      help="the grasps' object (mesh file, builtin:..., objects:NAME); with --suite: "
                                           "keep this suite object only"),
    suite: Path | None = options.input_file_option(None, "--suite", help="a suite file instead of --grasps"),
    engines: str | None = typer.Option(None, "--engines", parser=_engines,
                                       help="comma-separated engines (default: every installed)"),
    properties: str | None = typer.Option(None, "--properties", parser=_properties,
                                          help="comma-separated: lift,order,closure,engines (default: all)"),
    mu: float | None = common.ProfileMuOpt,
    gamma: float | None = common.ProfileGammaOpt,
    profile: str | None = options.profile_option("analytic", help="named physics profile for mu and gamma (default "
                                                 "analytic; a profile with point fingertips: the checks' contact)"),
    mass: float | None = options.float_option(None, "--mass", help="object mass in kg (default 1; a suite's own "
                                              "mass)", gt=common.MASS_GT_KG, le=common.MASS_MAX_KG),
    examples: int | None = options.int_option(None, "--examples", help="check this many grasps, drawn from --seed "
                                              "(default: all)", ge=1, le=MAX_EXAMPLES),
    seed: int = options.seed_option("seed of the --examples draw"),
    objects_dir: Path | None = common.ObjectsDirOpt,
    save_baseline: Path | None = options.out_file_option(None, "--save-baseline",
                                                         help="write every record's numbers here (JSON)"),
    baseline: Path | None = options.input_file_option(None, "--baseline",
                                                      help="compare with this baseline; drift fails"),
    json: bool = common.JsonOpt,
) -> None:
    """Check the agreement properties on your grasps in every engine; exit 1 if one fails or drifts."""
    # What was given is checked before what is missing: a bad baseline or mesh is named first.
    base = baselines.load(baseline) if baseline is not None else None
    if suite is None and object is not None:
        common.object_from_options(object, mass, objects_dir)
    if (grasps is None) == (suite is None):
        raise UserError("give exactly one of --grasps FILE (with --object) or --suite FILE")
    if grasps is not None and object is None:
        raise UserError("--grasps needs --object: the object the grasps are on")
    props = parse_properties(properties)
    engs = parse_engines(engines)
    prof = common.profile_from_options(profile, "analytic", mu, gamma)
    if (prof.fingertip, prof.gripper_model) != ("point", "parametric"):
        raise UserError(f"--profile {prof.label}: check's properties use point fingertips; pick a profile with them "
                        "(analytic, paper)")
    cm = prof.contact_model()
    odir = None if objects_dir is None else str(objects_dir)
    if grasps is not None:
        assert object is not None
        cases = cases_from_grasps(grasps, object, mass, cm.mu, cm.gamma, odir)
    else:
        assert suite is not None
        cases = cases_from_suite(suite, object, mass, cm.mu, cm.gamma, odir)
    chosen = select(cases, examples, seed)
    settings = {"mu": cm.mu, "gamma_m": cm.gamma, "profile": prof.key(), "engines": engs, "properties": props,
                "examples": examples,
                "seed": seed, "grasps": str(grasps or suite), "object": object, "mass_kg": mass,
                "engine_versions": {e: get_backend(e).version for e in engs}, "package_version": __version__,
                "command": "advgrasp-xsim check " + " ".join(sys.argv[2:])}
    with make_progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       console=common.console) as bar:
        task = bar.add_task(f"checking {', '.join(props)} on {len(chosen)} of {len(cases)} grasps in "
                            f"{', '.join(engs)}", total=expected_records(chosen, engs, props))

        def log(msg: str) -> None:
            bar.update(task, advance=1, description=msg)

        results = run_checks(chosen, engs, props, log)
    report = baselines.compare(base, results, settings) if base is not None else None
    if save_baseline is not None:
        baselines.save(save_baseline, results, settings)
    failed = failures(results)
    code = 1 if failed or (report is not None and report["beyond_tolerance"]) else 0
    if json:
        common.print_json({
            "settings": settings, "cases": len(chosen), "summary": summary(results),
            "records": [{"case_id": c.case_id, "property": c.record.prop, "engine": c.record.engine,
                         "verdict": c.record.verdict, "explained_by": list(c.record.explained_by),
                         "why": c.record.why, "case": c.record.case, "numbers": c.record.numbers}
                        for c in results],
            "drift": report, "exit_code": code})
        raise typer.Exit(code)
    out = Console(soft_wrap=True)
    out.print(_table(results))
    for c in failed[:SHOWN_COUNTEREXAMPLES]:
        out.print(f"counterexample ({c.case_id}):\n{c.record.text()}", markup=False, highlight=False)
    if len(failed) > SHOWN_COUNTEREXAMPLES:
        out.print(f"... and {len(failed) - SHOWN_COUNTEREXAMPLES} more failing record(s) (--json lists all)")
    explained = [c for c in results if c.record.verdict == "explained"]
    for c in explained[:SHOWN_COUNTEREXAMPLES]:
        out.print(f"explained ({c.case_id}): {c.record.why} [{', '.join(c.record.explained_by)}]",
                  markup=False, highlight=False)
    if report is not None:
        for line in _drift_lines(report) or ["no drift from the baseline"]:
            out.print(line, markup=False, highlight=False)
    if save_baseline is not None:
        out.print(f"baseline written to {save_baseline}", markup=False, highlight=False)
    out.print("FAILED" if code else "ok", markup=False, highlight=False)
    raise typer.Exit(code)
