"""The end-to-end demo: analytic metrics of a grasp, an AdvGrasp attack, and MinGF / MaxLM / MaxED in every
installed engine for the original and the adversarial object, written to one folder.

Default: the built-in 6 x 10 x 6 cm box (1 kg, no download), its default top-down two-finger grasp, mu 0.6 and
gamma 0.3 m (the toolkit's defaults), point fingertips (one contact each, the analytic model's), a shortened
attack (2 annealing cycles of 175 proposals instead of 5 of 912) and MaxED over 16 directions instead of 50;
`full=True` runs the method's schedule and 50 directions. Everything follows from the seed.

Output folder: original.obj/.stl, adversarial.obj/.stl, attack.json (the attack's own record), results.json
(every number: analytic metrics of both objects, every protocol result, versions, settings, timings) and
SUMMARY.md (the side-by-side table). SI units: N, kg, m.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Callable

from advgrasp_xsim import jsonout
from advgrasp_xsim.attack.run import OUTPUT_FILES, AttackParams, run_attack, write_outputs
from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.backends.collision import DEFAULT_COLLISION
from advgrasp_xsim.backends.registry import ENGINES, available_engines, is_installed, not_installed_message
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.models import ContactModel, ObjectSpec, parse_model
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.outputs import atomic_dir, check_out_dir
from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction
from advgrasp_xsim.protocols.result import METRICS, NAMES
from advgrasp_xsim.protocols.tolerances import GRID_STEPS, lift_gravity
from advgrasp_xsim.protocols.jobs import Job, run_jobs
from advgrasp_xsim.reports.crossengine import short

DEFAULT_OBJECT = "builtin:box"
#: The shortened schedule: geometric cooling 1000 -> 1e-5 at 0.9 per proposal (175 proposals) for 2 cycles.
SHORT_SCHEDULE = {"cycles": 2, "alpha": 0.9}
SHORT_DIRECTIONS = 16
OBJECTS = ("original", "adversarial")
#: every file the demo writes into its folder
DEMO_FILES = (*OUTPUT_FILES.values(), "original.obj", "original.stl", "results.json", "SUMMARY.md")


@dataclass
class DemoOptions:
    """What the demo runs; lengths m, masses kg."""

    object: str = DEFAULT_OBJECT
    full: bool = False
    out: Path = Path("demo")
    engines: list[str] | None = None  # None: every registered engine (uninstalled ones are reported)
    seed: int = 0
    fingertip: str = "point"
    mass_kg: float = 1.0
    mu: float = 0.6
    gamma_m: float = 0.3
    workers: int | None = None
    profile: dict[str, str] | None = None  # the physics profile's name and hash, recorded in the report
    collision: str = DEFAULT_COLLISION  # the adversarial box's collision geometry (backends/collision.py)


@dataclass
class DemoCallbacks:
    """Progress hooks (all optional): a stage starts or ends; protocol jobs start, progress and end."""

    stage: Callable[[str], None] = lambda text: None
    stage_done: Callable[[str, float], None] = lambda text, seconds: None
    jobs: Callable[[list[str]], None] = lambda labels: None
    job_progress: Callable[[int, int, str], None] = lambda job, trials, label: None
    job_done: Callable[[int], None] = lambda job: None
    timings: dict[str, float] = field(default_factory=dict)


#: Why the demo uses point fingertips while trial and xsim default to pads; printed with every demo.
FINGERTIP_NOTE = ("fingertips: the demo uses point fingertips by default (a 5 mm sphere, one contact per finger, "
                  "which is what the analytic LC / GS / grip-force model assumes, so its numbers and the engines' "
                  "are comparable); trial and xsim default to pad fingertips (the flat Robotiq 2F-85-size pad of a "
                  "real gripper, which also resists twisting); run the demo with --fingertip pad to see the pads")


def simulation_notes(report: dict[str, Any]) -> list[str]:
    """Say in words where simulation and the analytic model disagree about holding at all."""
    notes = []
    for k in OBJECTS:
        a = report["analytic"][k]
        for e in report["engines"]:
            r = report["simulated"][k][e].get("mingf", {}).get("result")
            if r is None:
                continue
            held = r["status"] in ("ok", "capped")
            if held and not a["force_closure"]:
                notes.append(f"{e}: the {k} object held in simulation (MinGF {short(r, None)} N) although the "
                             f"analytic model finds no force closure (GS {a['gs']:.5f}): friction at the pads or "
                             "the gripper's geometry holds what the point-contact model cannot resist in every "
                             "direction; force closure is a sufficient, not a necessary, condition for a lift")
            elif not held and r["status"] == "not_held_at_start" and a["min_grip_force_n"] is not None:
                notes.append(f"{e}: the {k} object was not held in simulation at the search's start although the "
                             f"analytic model balances gravity with {a['min_grip_force_n']:.3f} N per finger")
    return notes


def run_demo(opts: DemoOptions, cb: DemoCallbacks | None = None) -> dict[str, Any]:
    """Run the demo and write its folder; returns everything results.json holds."""
    cb = cb or DemoCallbacks()
    t_start = time.perf_counter()
    engines = opts.engines if opts.engines is not None else available_engines()
    for e in engines:
        if e not in ENGINES:
            raise UserError(f"--engines: unknown {e!r}; choose from {', '.join(available_engines())}")
    check_out_dir(opts.out, names=DEMO_FILES)  # every target, before the attack and the trials run

    def timed(label: str, fn: Callable[[], Any]) -> Any:
        cb.stage(label)
        t = time.perf_counter()
        value = fn()
        cb.timings[label] = time.perf_counter() - t
        cb.stage_done(label, cb.timings[label])
        return value

    cm = ContactModel(mu=opts.mu, gamma=opts.gamma_m)
    spec = parse_model(ObjectSpec, {"source": opts.object, "mass": opts.mass_kg}, "--object")
    obj = timed("load object", lambda: load_object(spec))
    grasp = default_grasp(obj, "two_finger")
    before = timed("analytic metrics", lambda: evaluate_grasp(obj, grasp, cm))
    params = AttackParams(method="advgrasp", seed=opts.seed, **({} if opts.full else SHORT_SCHEDULE))
    attack, mesh = timed(f"AdvGrasp attack ({params.cycles} cycles x {params.steps_per_cycle()} proposals)",
                         lambda: run_attack(obj, grasp, params, cm))
    adv = obj.with_mesh(mesh, name=f"{obj.name} (adversarial)", deformed=opts.collision == "contact-exact")
    after = evaluate_grasp(adv, grasp, cm)
    files = {k: str(opts.out / name) for k, name in OUTPUT_FILES.items()}
    for suffix in ("obj", "stl"):
        files[f"original_{suffix}"] = str(opts.out / f"original.{suffix}")

    metric_opts = MetricOptions(mass_kg=opts.mass_kg, n_directions=maxed_directions(opts.full))
    errors = {e: not_installed_message(e) for e in engines if not is_installed(e)}
    run_engines = [e for e in engines if e not in errors]
    bodies = {"original": obj, "adversarial": adv}
    predictions = {k: {m: analytic_prediction(o, grasp, cm, m, metric_opts) for m in METRICS}  # type: ignore[arg-type]
                   for k, o in bodies.items()}
    # longest first (MaxED), so two workers finish together
    keys = [(k, e, m) for m in ("maxed", "maxlm", "mingf") for k in OBJECTS for e in run_engines]
    jobs = [Job(e, m, "fast", bodies[k], grasp, cm, opts.fingertip, metric_opts, predictions[k][m])
            for k, e, m in keys]
    cb.jobs([f"{e} {NAMES[m]} {k}" for k, e, m in keys])
    workers = opts.workers if opts.workers is not None else max(1, min(len(jobs), os.cpu_count() or 1))
    t = time.perf_counter()
    outs = run_jobs(jobs, workers, cb.job_progress, lambda i, _: cb.job_done(i)) if jobs else []
    cb.timings["simulation"] = time.perf_counter() - t

    simulated: dict[str, dict[str, dict[str, Any]]] = {k: {e: {} for e in engines} for k in OBJECTS}
    versions: dict[str, str | None] = {e: None for e in engines}
    for (k, e, m), r in zip(keys, outs):
        simulated[k][e][m] = r
        if "result" in r:
            versions[e] = r["result"]["engine_version"]
    for e, msg in errors.items():
        for k in OBJECTS:
            simulated[k][e] = {m: {"error": msg} for m in METRICS}

    report = {
        "object": obj.name, "mass_kg": obj.mass, "seed": opts.seed, "full": opts.full, "fingertip": opts.fingertip,
        "profile": opts.profile or {"name": "analytic"},
        "grasp": grasp.model_dump(), "contact_model": cm.model_dump(),
        "maxed_directions": metric_opts.n_directions,
        "lift_gravity_m_s2": lift_gravity(TrialConfig()),
        "analytic": {"original": before.model_dump(mode="json"), "adversarial": after.model_dump(mode="json")},
        "analytic_predictions": predictions,
        "attack": attack.model_dump(mode="json"),
        "engines": {e: {"version": versions[e], "error": errors.get(e)} for e in engines},
        # what the engines collided with, as the jobs built it
        "collision": {k: next((r["collision"] for (kk, _, _), r in zip(keys, outs) if kk == k and "collision" in r),
                              None) for k in OBJECTS},
        "simulated": simulated,
        "files": files,
    }
    files["results"] = str(opts.out / "results.json")
    files["summary"] = str(opts.out / "SUMMARY.md")
    report["table"] = table_rows(report)
    report["notes"] = [FINGERTIP_NOTE, *attack.notes, *simulation_notes(report)]
    cb.timings["total"] = time.perf_counter() - t_start
    report["timings_s"] = dict(cb.timings)
    with atomic_dir(opts.out) as stage:  # every file, or none (a full disk leaves no half-written folder)
        write_outputs(attack, mesh, stage)
        for suffix in ("obj", "stl"):
            obj.mesh.export(stage / f"original.{suffix}", file_type=suffix)
        (stage / "results.json").write_text(jsonout.dumps(report) + "\n")
        (stage / "SUMMARY.md").write_text(summary_markdown(report))
    return jsonout.strict(report)


def maxed_directions(full: bool) -> int:
    from advgrasp_xsim.protocols import maxed

    return maxed.N_DIRECTIONS if full else SHORT_DIRECTIONS


def _num(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _change(a: float | None, b: float | None) -> str:
    if a is None or b is None:
        return "-"
    if a == 0:
        return f"{b - a:+.3g}"
    return f"{b - a:+.3g} ({100 * (b - a) / abs(a):+.0f}%)"


def _sim(res: dict[str, Any]) -> tuple[str, float | None]:
    r, err = res.get("result"), res.get("error")
    cell = short(r, err)
    return cell, (r["value"] if r is not None and r["status"] == "ok" else None)


def table_rows(report: dict[str, Any]) -> list[dict[str, str]]:
    """Rows of the side-by-side table: quantity, original, adversarial, change (strings, units in the name)."""
    a0, a1 = report["analytic"]["original"], report["analytic"]["adversarial"]
    m = report["mass_kg"]
    rows = [
        {"quantity": "LC (lift capability)", "original": _num(a0["lc"], ".4f"), "adversarial": _num(a1["lc"], ".4f"),
         "change": _change(a0["lc"], a1["lc"])},
        {"quantity": "GS (epsilon quality)", "original": _num(a0["gs"], ".5f"), "adversarial": _num(a1["gs"], ".5f"),
         "change": _change(a0["gs"], a1["gs"])},
        {"quantity": "force closure", "original": str(a0["force_closure"]), "adversarial": str(a1["force_closure"]),
         "change": ""},
        {"quantity": f"analytic min grip force (N per finger, {m:g} kg)",
         "original": _num(a0["min_grip_force_n"], ".3f") if a0["min_grip_force_n"] is not None else "none holds",
         "adversarial": _num(a1["min_grip_force_n"], ".3f") if a1["min_grip_force_n"] is not None else "none holds",
         "change": _change(a0["min_grip_force_n"], a1["min_grip_force_n"])},
    ]
    labels = {"mingf": f"MinGF (N, {m:g} kg)", "maxlm": "MaxLM (kg, 50 N)",
              "maxed": f"MaxED (N, {m:g} kg, 50 N, {report['maxed_directions']} dirs)"}
    for e, info in report["engines"].items():
        name = info["version"] or e
        for metric in METRICS:
            c0, v0 = _sim(report["simulated"]["original"][e][metric])
            c1, v1 = _sim(report["simulated"]["adversarial"][e][metric])
            rows.append({"quantity": f"{name}: {labels[metric]}", "original": c0, "adversarial": c1,
                         "change": _change(v0, v1)})
    return rows


def summary_markdown(report: dict[str, Any]) -> str:
    """The short Markdown summary of SUMMARY.md."""
    at = report["attack"]
    cm = report["contact_model"]
    schedule = "the method's schedule" if report["full"] else "shortened; --full for the method's"
    lines = [
        f"# advgrasp-xsim demo: {report['object']}",
        "",
        f"Object {report['object']}, {report['mass_kg']:g} kg; default two-finger grasp (top-down, through the CoM); "
        f"{report['fingertip']} fingertips; mu {cm['mu']:g}, gamma {cm['gamma']:g} m. "
        f"AdvGrasp attack, seed {report['seed']}, {at['params']['cycles']} cycles x "
        f"{_steps(at['params'])} proposals ({schedule}), "
        f"{at['seconds']:.1f} s; largest vertex displacement {at['deformation']['max_displacement_m'] * 1000:.2f} mm, "
        f"Chamfer {at['chamfer']:.4f} and Hausdorff {at['hausdorff']:.4f} (fractions of the bounding-box diagonal).",
        "",
        "| quantity | original | adversarial | change |",
        "|---|---|---|---|",
    ]
    lines += [f"| {r['quantity']} | {r['original']} | {r['adversarial']} | {r['change']} |" for r in report["table"]]
    lines += [
        "",
        f"MinGF: the smallest grip force per finger that lifts and holds the object ({GRID_STEPS['mingf']:g} N grid, "
        f"fast search from the analytic guess); MaxLM: the largest mass held at 50 N per finger "
        f"({GRID_STEPS['maxlm']:g} kg grid); MaxED: the largest 8 ms pulse at the CoM held in every direction "
        f"({GRID_STEPS['maxed']:g} N grid). Slip: more than 2 cm or 10 degrees in the hand. "
        "'> 50' means not held at the search's start.",
        "",
    ]
    lines += [f"Note: {n}" for n in report.get("notes", [])]
    lines += [""] if report.get("notes") else []
    errs = [f"- {e}: {i['error']}" for e, i in report["engines"].items() if i["error"]]
    if errs:
        lines += ["Engines not run:", *errs, ""]
    lines += ["Files: " + ", ".join(sorted(Path(p).name for p in report["files"].values())) + ".", ""]
    return "\n".join(lines)


def _steps(params: dict[str, Any]) -> int:
    return AttackParams(**params).steps_per_cycle()


__all__ = ["DEFAULT_OBJECT", "DemoCallbacks", "DemoOptions", "run_demo", "summary_markdown", "table_rows"]
