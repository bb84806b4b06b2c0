"""`advgrasp-xsim attack`: deform an object so that one grasp loses LC / GS (ALC, AGS or AdvGrasp)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim.attack.objective import ATTACK_FINGERTIPS, METHODS, ROBUST_MODES
from advgrasp_xsim.attack.run import AttackParams, run_attack, save_outputs
from advgrasp_xsim.commands import common
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import parse_model


def command(
    object: str = common.ObjectOpt,  # noqa: A002 - the CLI flag is --object
    grasp: Path | None = common.GraspOpt,
    method: str = typer.Option("advgrasp", "--method", help="alc, ags or advgrasp"),
    out: Path = typer.Option(..., "--out", help="output directory for adversarial.obj/.stl and attack.json"),
    seed: int = typer.Option(0, "--seed", help="random seed; the same seed gives the same result"),
    gripper: str = common.GripperOpt,
    mass: float | None = common.MassOpt,
    mu: float | None = common.MuOpt,
    gamma: float | None = common.GammaOpt,
    gravity: str | None = common.GravityOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    cycles: int | None = typer.Option(None, "--cycles", help="annealing cycles (default 5)"),
    cage_size: float | None = typer.Option(None, "--cage-size", help="initial cage cell size in m (default 0.04)"),
    t0: float | None = typer.Option(None, "--t0", help="initial temperature (default 1000)"),
    t_min: float | None = typer.Option(None, "--t-min", help="final temperature (default 1e-5)"),
    alpha: float | None = typer.Option(None, "--alpha", help="cooling rate (default 0.98)"),
    epsilon: float | None = typer.Option(None, "--epsilon", help="perturbation sigma / cage size (default 0.05)"),
    lambda1: float | None = typer.Option(None, "--lambda1", help="GS weight (default 10000)"),
    lambda2: float | None = typer.Option(None, "--lambda2", help="Laplacian weight (default 50)"),
    max_active_points: int | None = typer.Option(None, "--max-active-points",
                                                 help="control points perturbed per cycle at most (default 1500)"),
    max_cage_points: int | None = typer.Option(None, "--max-cage-points", help="largest cage (default 250000)"),
    max_displacement: float | None = typer.Option(
        None, "--max-displacement", help="budget: max vertex displacement / bounding-box diagonal (default 0.02; 0 = off, the paper's method)"),
    fingertip: str = typer.Option("point", "--fingertip",
                                  help="contact model of the objective: point (the paper's) or pad (flat pad contact "
                                       "set, robust to pose errors)"),
    robust: str | None = typer.Option(None, "--robust", help="pad: mean (default) or worst over the perturbed poses"),
    robust_samples: int | None = typer.Option(None, "--robust-samples",
                                              help="pad: perturbed hand poses besides the nominal one (default 4)"),
    pose_sigma: float | None = typer.Option(None, "--pose-sigma",
                                            help="pad: pose translation sigma, m (default 0.002)"),
    pose_sigma_deg: float | None = typer.Option(None, "--pose-sigma-deg",
                                                help="pad: pose rotation sigma, degrees (default 3)"),
    sim_engine: str | None = typer.Option(None, "--sim-engine",
                                          help="re-rank each cycle's best shapes by MinGF (fast) in this engine"),
    sim_candidates: int | None = typer.Option(None, "--sim-candidates",
                                              help="sim: best shapes per cycle measured, plus the start (default 3)"),
    sim_cycles: int | None = typer.Option(None, "--sim-cycles",
                                          help="sim: re-rank in the last N cycles only (default 0 = every cycle)"),
    json: bool = common.JsonOpt,
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bar on the terminal"),
) -> None:
    """Adversarial object: cage deformation (mean value coordinates) optimised by simulated annealing."""
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; use alc, ags or advgrasp")
    if fingertip not in ATTACK_FINGERTIPS:
        raise UserError(f"--fingertip must be point or pad, got {fingertip!r}")
    if robust is not None and robust not in ROBUST_MODES:
        raise UserError(f"--robust must be mean or worst, got {robust!r}")
    if fingertip == "point" and any(v is not None for v in (robust, robust_samples, pose_sigma, pose_sigma_deg)):
        raise UserError("--robust, --robust-samples, --pose-sigma and --pose-sigma-deg apply to --fingertip pad only")
    if sim_engine is None and (sim_candidates is not None or sim_cycles is not None):
        raise UserError("--sim-candidates and --sim-cycles need --sim-engine")
    if sim_engine is not None:
        from advgrasp_xsim.backends.registry import ENGINES, is_installed

        if sim_engine not in ENGINES:
            raise UserError(f"--sim-engine: unknown engine {sim_engine!r}; choose from {', '.join(ENGINES)}")
        if not is_installed(sim_engine):
            raise UserError(f"--sim-engine: engine {sim_engine!r} is not installed: pip install "
                            f"{ENGINES[sim_engine].package}")
    overrides = {"cycles": cycles, "cage_size": cage_size, "t0": t0, "t_min": t_min, "alpha": alpha,
                 "epsilon_factor": epsilon, "lambda1": lambda1, "lambda2": lambda2,
                 "max_active_points": max_active_points, "max_cage_points": max_cage_points,
                 "max_displacement": max_displacement, "fingertip": fingertip, "robust": robust,
                 "robust_samples": robust_samples, "pose_sigma_m": pose_sigma, "pose_sigma_deg": pose_sigma_deg,
                 "sim_engine": sim_engine, "sim_candidates": sim_candidates, "sim_cycles": sim_cycles}
    params = parse_model(AttackParams, {"method": method, "seed": seed,
                                        **{k: v for k, v in overrides.items() if v is not None}}, "attack settings")
    if params.t_min >= params.t0:
        raise UserError(f"--t-min ({params.t_min}) must be below --t0 ({params.t0})")
    cm = common.contact_model(mu, gamma)
    g = common.parse_gravity(gravity)
    obj = common.object_from_options(object, mass, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper)
    show = progress and common.console.is_terminal
    result, adv = run_attack(obj, gr, params, cm, g, progress=show)
    paths = save_outputs(result, adv, out)
    if json:
        common.print_json(result.model_dump(mode="json"))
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
    stdout.print(f"wrote {paths['obj']}, {paths['stl']}, {paths['json']}")

