"""`advgrasp-xsim attack`: deform an object so that one grasp loses LC / GS (ALC, AGS or AdvGrasp)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim.attack.objective import ATTACK_FINGERTIPS, METHODS, ROBUST_MODES
from advgrasp_xsim.attack.run import (OUTPUT_FILES, AttackParams, AttackResult, run_attack, save_outputs,
                                      schedule_order_error)
from advgrasp_xsim.backends.registry import available_engines, require_installed
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import parse_model
from advgrasp_xsim.outputs import check_out_dir

#: Upper limits of the cage options: weights are vertices x active points in float32, cages grow as size^-3.
MAX_ACTIVE_POINTS = 100_000
MAX_CAGE_POINTS_LIMIT = 5_000_000


def _opt(field: str, *flags: str, help: str, **kw: Any) -> Any:
    """An option generated from AttackParams' field: its bounds (narrowed by `kw`) and its default."""
    return options.field_option(AttackParams, field, *flags, help=help, **kw)


def _check_combinations(method: str, fingertip: str, pad_options: tuple[object, ...], sim_engine: str | None,
                        sim_options: tuple[object, ...]) -> None:
    """Options that only make sense together: the pad's with --fingertip pad, the sim loop's with --sim-engine."""
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; use alc, ags or advgrasp")
    if fingertip == "point" and any(v is not None for v in pad_options):
        raise UserError("--robust, --robust-samples, --pose-sigma and --pose-sigma-deg apply to --fingertip pad only")
    if sim_engine is None and any(v is not None for v in sim_options):
        raise UserError("--sim-candidates and --sim-cycles need --sim-engine")
    if sim_engine is not None:
        require_installed(sim_engine, "--sim-engine")


def command(
    object: str = common.ObjectOpt,
    grasp: Path | None = common.GraspOpt,
    method: str = options.choice_option("advgrasp", "--method", choices=METHODS, noun="method",
                                        help="alc, ags or advgrasp"),
    out: Path = options.out_dir_option(..., "--out", help="output directory for adversarial.obj/.stl and "
                                       "attack.json (written all at once, or not at all)"),
    seed: int = options.seed_option(),
    gripper: str = common.GripperOpt,
    mass: float | None = common.MassOpt,
    mu: float | None = common.MuOpt,
    gamma: float | None = common.GammaOpt,
    gravity: str | None = common.GravityOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    cycles: int | None = _opt("cycles", "--cycles", help="annealing cycles"),
    cage_size: float | None = _opt("cage_size", "--cage-size", help="initial cage cell size in m"),
    t0: float | None = _opt("t0", "--t0", help="initial temperature"),
    t_min: float | None = _opt("t_min", "--t-min", help="final temperature"),
    alpha: float | None = _opt("alpha", "--alpha", help="cooling rate"),
    epsilon: float | None = _opt("epsilon_factor", "--epsilon", help="perturbation sigma / cage size", le=10.0),
    lambda1: float | None = _opt("lambda1", "--lambda1", help="GS weight"),
    lambda2: float | None = _opt("lambda2", "--lambda2", help="Laplacian weight"),
    max_active_points: int | None = _opt("max_active_points", "--max-active-points",
                                         help="control points perturbed per cycle at most", le=MAX_ACTIVE_POINTS),
    max_cage_points: int | None = _opt("max_cage_points", "--max-cage-points", help="largest cage",
                                       le=MAX_CAGE_POINTS_LIMIT),
    max_displacement: float | None = _opt("max_displacement", "--max-displacement",
                                          help="budget: max vertex displacement / bounding-box diagonal",
                                          note="0 = off, the paper's method", le=1.0),
    fingertip: str = options.choice_option("point", "--fingertip", choices=ATTACK_FINGERTIPS,
                                           help="contact model of the objective: point (the paper's) or pad (flat "
                                                "pad contact set, robust to pose errors)"),
    robust: str | None = options.choice_option(None, "--robust", choices=ROBUST_MODES,
                                               help="pad: mean (default) or worst over the perturbed poses"),
    robust_samples: int | None = _opt("robust_samples", "--robust-samples",
                                      help="pad: perturbed hand poses besides the nominal one"),
    pose_sigma: float | None = _opt("pose_sigma_m", "--pose-sigma", help="pad: pose translation sigma, m"),
    pose_sigma_deg: float | None = _opt("pose_sigma_deg", "--pose-sigma-deg", help="pad: pose rotation sigma, degrees"),
    sim_engine: str | None = options.choice_option(None, "--sim-engine", choices=available_engines(), noun="engine",
                                                   help="re-rank each cycle's best shapes by MinGF (fast) in this "
                                                        "engine"),
    sim_candidates: int | None = _opt("sim_candidates", "--sim-candidates",
                                      help="sim: best shapes per cycle measured, plus the start"),
    sim_cycles: int | None = _opt("sim_cycles", "--sim-cycles", help="sim: re-rank in the last N cycles only",
                                  note="0 = every cycle"),
    json: bool = common.JsonOpt,
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress on stderr: a bar on a "
                                  "terminal, else a plain line every few seconds"),
) -> None:
    """Adversarial object: cage deformation (mean value coordinates) optimised by simulated annealing."""
    _check_combinations(method, fingertip, (robust, robust_samples, pose_sigma, pose_sigma_deg), sim_engine,
                        (sim_candidates, sim_cycles))
    overrides = {"cycles": cycles, "cage_size": cage_size, "t0": t0, "t_min": t_min, "alpha": alpha,
                 "epsilon_factor": epsilon, "lambda1": lambda1, "lambda2": lambda2,
                 "max_active_points": max_active_points, "max_cage_points": max_cage_points,
                 "max_displacement": max_displacement, "fingertip": fingertip, "robust": robust,
                 "robust_samples": robust_samples, "pose_sigma_m": pose_sigma, "pose_sigma_deg": pose_sigma_deg,
                 "sim_engine": sim_engine, "sim_candidates": sim_candidates, "sim_cycles": sim_cycles}
    defaults = AttackParams.model_fields
    order = schedule_order_error(defaults["t0"].default if t0 is None else t0,
                                 defaults["t_min"].default if t_min is None else t_min, "--t0", "--t-min")
    if order:
        raise UserError(order)
    params = parse_model(AttackParams, {"method": method, "seed": seed,
                                        **{k: v for k, v in overrides.items() if v is not None}}, "attack settings")
    check_out_dir(out, "--out", names=tuple(OUTPUT_FILES.values()))  # before the long work, every target
    cm = common.contact_model(mu, gamma)
    g = common.parse_gravity(gravity)
    obj = common.object_from_options(object, mass, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper, same_way=False)  # run_attack says "LC = 0" for those
    result, adv = run_attack(obj, gr, params, cm, g, progress=progress and not json)
    paths = save_outputs(result, adv, out)
    if json:
        common.print_json(result.model_dump(mode="python"))
        return
    _print_summary(result, params, obj.name, gr.gripper, paths)


def _print_summary(result: AttackResult, params: AttackParams, name: str, gripper: str, paths: dict[str, Path]) -> None:
    """The before / after table, the notes and the files written (stdout)."""
    t = Table(title=f"{params.method} attack on {name} ({gripper}), seed {params.seed}")
    t.add_column("")
    t.add_column("before", justify="right")
    t.add_column("after", justify="right")
    t.add_row("lift capability LC", f"{result.lc_before:.4f}", f"{result.lc_after:.4f}")
    t.add_row("grasp stability GS", f"{result.gs_before:.5f}", f"{result.gs_after:.5f}")
    t.add_row("objective", f"{result.objective_before:.5g}", f"{result.objective_after:.5g}")
    d = result.deformation
    t.add_row("chamfer / hausdorff / l2 (x diagonal)", "",
              f"{d.chamfer:.4f} / {d.hausdorff:.4f} / {d.l2:.4f}")
    t.add_row("max vertex displacement", "", f"{d.max_displacement_m * 1000:.2f} mm")
    t.add_row("watertight, self-intersecting", "", f"{result.watertight}, {result.self_intersecting}")
    t.add_row("evaluations, seconds", "", f"{result.evaluations}, {result.seconds:.1f} s")
    if params.sim_engine is not None:
        chosen = [c.sim_scores[c.sim_choice] for c in result.cycles if c.sim_choice is not None]
        t.add_row(f"MinGF in {params.sim_engine} (N), sim in the loop",
                  "-" if not chosen or result.cycles[0].sim_scores[-1] is None
                  else f"{result.cycles[0].sim_scores[-1]:g}",
                  "-" if not chosen or chosen[-1] is None else f"{chosen[-1]:g}")
    stdout = Console()
    stdout.print(t)
    for note in result.notes:
        stdout.print(f"note: {note}")
    stdout.print(f"wrote {paths['obj']}, {paths['stl']}, {paths['json']}")

