"""`advgrasp-xsim attack`: deform an object so that one grasp loses LC / GS (ALC, AGS or AdvGrasp)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim.attack.objective import ATTACK_FINGERTIPS, METHODS, ROBUST_MODES
from advgrasp_xsim.attack.run import OUTPUT_FILES, AttackParams, run_attack, save_outputs
from advgrasp_xsim.backends.registry import ENGINES, available_engines, is_installed
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import parse_model
from advgrasp_xsim.outputs import check_out_dir

#: Upper limits of the cage options: weights are vertices x active points in float32, cages grow as size^-3.
MAX_ACTIVE_POINTS = 100_000
MAX_CAGE_POINTS_LIMIT = 5_000_000


def command(
    object: str = common.ObjectOpt,  # noqa: A002 - the CLI flag is --object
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
    cycles: int | None = options.int_option(None, "--cycles", help="annealing cycles (default 5)", ge=1, le=10),
    cage_size: float | None = options.float_option(None, "--cage-size", help="initial cage cell size in m "
                                                   "(default 0.04)", gt=0.0, le=1.0),
    t0: float | None = options.float_option(None, "--t0", help="initial temperature (default 1000)", gt=0.0),
    t_min: float | None = options.float_option(None, "--t-min", help="final temperature (default 1e-5)", gt=0.0),
    alpha: float | None = options.float_option(None, "--alpha", help="cooling rate (default 0.98)", gt=0.0, lt=1.0),
    epsilon: float | None = options.float_option(None, "--epsilon", help="perturbation sigma / cage size "
                                                 "(default 0.05)", gt=0.0, le=10.0),
    lambda1: float | None = options.float_option(None, "--lambda1", help="GS weight (default 10000)", ge=0.0),
    lambda2: float | None = options.float_option(None, "--lambda2", help="Laplacian weight (default 50)", ge=0.0),
    max_active_points: int | None = options.int_option(
        None, "--max-active-points", help="control points perturbed per cycle at most (default 1500)",
        ge=8, le=MAX_ACTIVE_POINTS),
    max_cage_points: int | None = options.int_option(None, "--max-cage-points", help="largest cage (default 250000)",
                                                     ge=8, le=MAX_CAGE_POINTS_LIMIT),
    max_displacement: float | None = options.float_option(
        None, "--max-displacement", help="budget: max vertex displacement / bounding-box diagonal (default 0.02; "
        "0 = off, the paper's method)", ge=0.0, le=1.0),
    fingertip: str = options.choice_option("point", "--fingertip", choices=ATTACK_FINGERTIPS,
                                           help="contact model of the objective: point (the paper's) or pad (flat "
                                                "pad contact set, robust to pose errors)"),
    robust: str | None = options.choice_option(None, "--robust", choices=ROBUST_MODES,
                                               help="pad: mean (default) or worst over the perturbed poses"),
    robust_samples: int | None = options.int_option(None, "--robust-samples", ge=0, le=64,
                                                    help="pad: perturbed hand poses besides the nominal one "
                                                         "(default 4)"),
    pose_sigma: float | None = options.float_option(None, "--pose-sigma", ge=0.0, le=0.05,
                                                    help="pad: pose translation sigma, m (default 0.002)"),
    pose_sigma_deg: float | None = options.float_option(None, "--pose-sigma-deg", ge=0.0, le=45.0,
                                                        help="pad: pose rotation sigma, degrees (default 3)"),
    sim_engine: str | None = options.choice_option(None, "--sim-engine", choices=available_engines(), noun="engine",
                                                   help="re-rank each cycle's best shapes by MinGF (fast) in this "
                                                        "engine"),
    sim_candidates: int | None = options.int_option(None, "--sim-candidates", ge=1, le=20,
                                                    help="sim: best shapes per cycle measured, plus the start "
                                                         "(default 3)"),
    sim_cycles: int | None = options.int_option(None, "--sim-cycles", ge=0, le=10,
                                                help="sim: re-rank in the last N cycles only (default 0 = every "
                                                     "cycle)"),
    json: bool = common.JsonOpt,
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress on stderr: a bar on a "
                                  "terminal, else a plain line every few seconds"),
) -> None:
    """Adversarial object: cage deformation (mean value coordinates) optimised by simulated annealing."""
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; use alc, ags or advgrasp")
    if fingertip == "point" and any(v is not None for v in (robust, robust_samples, pose_sigma, pose_sigma_deg)):
        raise UserError("--robust, --robust-samples, --pose-sigma and --pose-sigma-deg apply to --fingertip pad only")
    if sim_engine is None and (sim_candidates is not None or sim_cycles is not None):
        raise UserError("--sim-candidates and --sim-cycles need --sim-engine")
    if sim_engine is not None and not is_installed(sim_engine):
        raise UserError(f"--sim-engine: engine {sim_engine!r} is not installed: pip install "
                        f"{ENGINES[sim_engine].package}")
    overrides = {"cycles": cycles, "cage_size": cage_size, "t0": t0, "t_min": t_min, "alpha": alpha,
                 "epsilon_factor": epsilon, "lambda1": lambda1, "lambda2": lambda2,
                 "max_active_points": max_active_points, "max_cage_points": max_cage_points,
                 "max_displacement": max_displacement, "fingertip": fingertip, "robust": robust,
                 "robust_samples": robust_samples, "pose_sigma_m": pose_sigma, "pose_sigma_deg": pose_sigma_deg,
                 "sim_engine": sim_engine, "sim_candidates": sim_candidates, "sim_cycles": sim_cycles}
    eff_t0 = AttackParams.model_fields["t0"].default if t0 is None else t0
    eff_t_min = AttackParams.model_fields["t_min"].default if t_min is None else t_min
    if eff_t_min >= eff_t0:
        raise UserError(f"--t-min ({eff_t_min:g}) must be below --t0 ({eff_t0:g})")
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
    t = Table(title=f"{params.method} attack on {obj.name} ({gr.gripper}), seed {params.seed}")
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

