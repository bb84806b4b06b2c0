"""The attack driver: five annealing cycles on ever finer cages, the result model and the output files.

Per cycle c (cage size s_c = s_0 * shrink^c, 0.04 m halved by default):
1. build the box cage around the current shape (the best shape so far), cells of side s_c;
2. choose the active control points: all of them while the cage has at most `max_active_points`, else
   the `max_active_points` nearest to the current contact points (memory and time stay bounded: the
   weight matrix is vertices x active points in float32);
3. compute their mean value coordinates once (exact: the normalising total comes from the box's closed
   form, so only the triangles around the active points are evaluated);
4. anneal with epsilon = epsilon_factor * s_c;
5. a proposal that would become the best is checked for self-intersection (exact predicates) and
   rejected if it fails, so every cycle's result is free of self-intersection. A mesh that already
   self-intersects (some scans do) may keep its own intersecting face pairs, but no new pair is accepted;
6. with `sim_engine` (not in the paper, `attack.simloop`), the cycle's few best shapes and its starting shape
   are measured in that engine and the physically strongest becomes the cycle's result.

`fingertip="pad"` scores shapes by the contacts a flat pad makes (`attack.fingertip`); "point" is the paper's.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field, model_validator

from advgrasp_xsim.attack.annealing import anneal, n_steps, patches
from advgrasp_xsim.attack.cage import MAX_CAGE_POINTS, box_cage, cage_counts, mean_value_total, surface_point_count
from advgrasp_xsim.attack.mvc import mean_value_coordinates
from advgrasp_xsim.attack.objective import AttackFingertip, Evaluation, Method, PadModel, Robust, ShapeEvaluator
from advgrasp_xsim.attack.simloop import Reranker, Scorer, engine_scorer
from advgrasp_xsim.attack.validity import is_watertight, self_intersection_pairs, self_intersects
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.metrics.deformation import Deformation, deformation
from advgrasp_xsim.metrics.evaluate import GRAVITY
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject, mass_properties
from advgrasp_xsim.outputs import atomic_dir

#: The most annealing proposals (cycles x proposals per cycle) one attack may ask for; the method's schedule
#: is 5 x 912 = 4,560, and each proposal costs about a millisecond on a 10,000-face mesh.
MAX_PROPOSALS = 100_000
#: Seeds numpy's generator takes (non-negative; 32 bits keeps them portable).
SEED_MAX = 2**32 - 1


def schedule_order_error(t0: float, t_min: float, t0_name: str = "t0", t_min_name: str = "t_min") -> str | None:
    """Why the annealing schedule's temperatures are out of order (t_min must be below t0), or None."""
    return f"{t_min_name} ({t_min:g}) must be below {t0_name} ({t0:g})" if t_min >= t0 else None


class AttackParams(BaseModel):
    """Attack settings; defaults are the method's (paper) values where it gives one. Lengths in metres."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    method: Method = "advgrasp"
    seed: int = Field(0, ge=0, le=SEED_MAX, description="random seed (0 .. 2**32 - 1)")
    lambda1: float = Field(1e4, ge=0.0, description="weight of GS")
    lambda2: float = Field(50.0, ge=0.0, description="weight of the Laplacian term (1/m^2)")
    t0: float = Field(1000.0, gt=0.0, description="initial temperature")
    t_min: float = Field(1e-5, gt=0.0, description="final temperature")
    alpha: float = Field(0.98, gt=0.0, lt=1.0, description="cooling rate per proposal")
    epsilon_factor: float = Field(0.05, gt=0.0, description="perturbation sigma as a fraction of the cage size")
    cage_size: float = Field(0.04, gt=0.0, le=1.0, description="initial cage cell size, m")
    cage_shrink: float = Field(0.5, gt=0.0, lt=1.0, description="cage size factor from one cycle to the next")
    cycles: int = Field(5, ge=1, le=10)
    margin_factor: float = Field(0.1, gt=0.0, le=2.0, description="minimal cage gap as a fraction of the cage size")
    patch_rings: int = Field(1, ge=0, le=5, description="a proposal perturbs a control point and its neighbours "
                                                       "within this many cage edges")
    max_active_points: int = Field(1500, ge=8, description="control points perturbed at most per cycle")
    max_cage_points: int = Field(MAX_CAGE_POINTS, ge=8, description="largest cage allowed (control points)")
    min_area_ratio: float = Field(0.1, gt=0.0, lt=1.0, description="a face's area projected on its original "
                                                                   "normal must stay above this fraction")
    max_displacement: float = Field(0.02, ge=0.0, description="displacement budget: no vertex may move farther "
                                                               "than this fraction of the bounding-box diagonal "
                                                               "(not in the paper, see docs/ATTACK.md; 0 = off)")
    check_self_intersection: bool = True
    mvc_memory_mb: float = Field(64.0, gt=0.0, description="temporaries budget of the MVC computation")
    fingertip: AttackFingertip = Field("point", description="contact model of the objective: point (the paper's: "
                                                             "the closing line's face) or pad (attack.fingertip)")
    robust: Robust = Field("mean", description="pad: combine the poses by their mean or worst (largest) LC / GS")
    robust_samples: int = Field(4, ge=0, le=64, description="pad: perturbed hand poses besides the nominal one")
    pose_sigma_m: float = Field(0.002, ge=0.0, le=0.05, description="pad: translation sigma per axis, m")
    pose_sigma_deg: float = Field(3.0, ge=0.0, le=45.0, description="pad: rotation sigma, degrees")
    pad_tolerance_m: float = Field(0.001, gt=0.0, le=0.01, description="pad: touching points lie within this "
                                                                         "of the first touch, m")
    sim_engine: str | None = Field(None, description="re-rank each cycle's best shapes by MinGF (fast) in this "
                                                      "engine (attack.simloop); None = off")
    sim_candidates: int = Field(3, ge=1, le=20, description="sim: best shapes per cycle measured (plus the start)")
    sim_cycles: int = Field(0, ge=0, le=10, description="sim: re-rank only in the last this many cycles (0 = all)")

    @model_validator(mode="after")
    def _check_schedule(self) -> AttackParams:
        order = schedule_order_error(self.t0, self.t_min)
        if order:
            raise ValueError(order)
        total = self.cycles * self.steps_per_cycle()
        if total > MAX_PROPOSALS:
            raise ValueError(f"the schedule asks for {total:,} proposals ({self.cycles} cycles x "
                             f"{self.steps_per_cycle():,} from t0 {self.t0:g} to t_min {self.t_min:g} at alpha "
                             f"{self.alpha:g}), above the limit {MAX_PROPOSALS:,}; lower alpha or cycles")
        return self

    def steps_per_cycle(self) -> int:
        return n_steps(self.t0, self.t_min, self.alpha)


class CycleStats(BaseModel):
    """One annealing cycle. Sizes in metres, memory in MiB, times in seconds."""

    cycle: int
    cage_size_m: float
    epsilon_m: float
    cage_cells: list[int]
    control_points: int
    active_points: int
    steps: int
    accepted: int
    improved: int
    rejected_invalid: dict[str, int]
    best_objective: float
    lc: float | None
    gs: float | None
    weights_mib: float
    mvc_seconds: float
    anneal_seconds: float
    sim_scores: list[float | None] = Field(default_factory=list, description="sim: MinGF (N) of the candidates, "
                                                                             "newest best first, the start last")
    sim_choice: int | None = Field(None, description="sim: index of the chosen candidate in sim_scores")
    sim_seconds: float = 0.0
    best_trace: list[float] = Field(default_factory=list, exclude=True, repr=False)


class AttackResult(BaseModel):
    """Everything attack.json holds. LC and GS dimensionless; chamfer, hausdorff and l2 divided by the original's
    bounding-box diagonal (see `metrics.deformation`); the `deformation` block repeats them in metres."""

    method: Method
    seed: int
    object: str
    gripper: str
    lc_before: float
    lc_after: float
    gs_before: float
    gs_after: float
    objective_before: float
    objective_after: float
    lap_before: float
    lap_after: float
    chamfer: float
    hausdorff: float
    l2: float
    deformation: Deformation
    evaluations: int
    rejected_invalid: dict[str, int]
    seconds: float
    evaluations_per_second: float
    mvc_seconds: float
    watertight: bool
    self_intersecting: bool
    self_intersecting_before: bool
    new_self_intersections: int
    vertices: int
    faces: int
    volume_before_m3: float
    volume_after_m3: float
    com_before: list[float]
    com_after: list[float]
    contacts_before: list[list[float]]
    contacts_after: list[list[float]]
    mass: float
    gravity: list[float]
    contact_model: ContactModel
    params: AttackParams
    cycles: list[CycleStats]
    notes: list[str] = Field(default_factory=list, description="plain-language remarks on the outcome")


def _check_cage_sizes(points: np.ndarray, params: AttackParams) -> None:
    """Fail before any work if the finest cage would exceed the control-point limit."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    size = params.cage_size * params.cage_shrink ** (params.cycles - 1)
    _, _, counts = cage_counts(lo, hi, size, params.margin_factor * size)
    n = surface_point_count(counts)
    if n > params.max_cage_points:
        raise UserError(
            f"object too large for the cage settings: its {np.round((hi - lo) * 100, 1).tolist()} cm bounding box "
            f"needs {n} control points at the finest cage size {size * 1000:.2f} mm (cycle {params.cycles}), more "
            f"than the limit {params.max_cage_points}; use a larger --cage-size, fewer --cycles or a higher "
            "--max-cage-points"
        )


def _active_points(cage_vertices: np.ndarray, contact_points: np.ndarray, limit: int) -> np.ndarray:
    """All control points if at most `limit`, else the `limit` nearest to a contact point (sorted indices)."""
    if len(cage_vertices) <= limit:
        return np.arange(len(cage_vertices))
    d = np.min(np.linalg.norm(cage_vertices[:, None, :] - contact_points[None, :, :], axis=2), axis=1)
    return np.sort(np.argsort(d, kind="stable")[:limit])


def run_attack(
    obj: RigidObject,
    grasp: Grasp,
    params: AttackParams | None = None,
    contact_model: ContactModel | None = None,
    gravity: tuple[float, float, float] | np.ndarray = GRAVITY,
    progress: bool = False,
    scorer: Scorer | None = None,
) -> tuple[AttackResult, trimesh.Trimesh]:
    """Attack one grasp on one object; returns the result and the adversarial mesh (same topology).

    `scorer` replaces the engine measurement of `params.sim_engine` (vertices (3, V) -> strength, higher =
    harder to grasp); it turns the re-ranking on by itself."""
    params = params or AttackParams()
    cm = contact_model or ContactModel()
    g = np.asarray(gravity, dtype=float)
    t_start = time.perf_counter()
    mesh = obj.mesh
    faces = np.asarray(mesh.faces, dtype=np.int64)
    x0 = np.asarray(mesh.vertices, dtype=float)
    _check_cage_sizes(x0, params)
    com_uniform, _ = mass_properties(mesh, obj.mass)
    diag = float(np.linalg.norm(x0.max(axis=0) - x0.min(axis=0)))
    budget = params.max_displacement * diag if params.max_displacement > 0 else None
    evaluator = ShapeEvaluator(mesh, grasp, obj.mass, cm, g, params.method, params.lambda1, params.lambda2,
                               com_offset=obj.com - com_uniform, min_area_ratio=params.min_area_ratio,
                               max_displacement_m=budget, pad=_pad_model(grasp, params))
    if scorer is None and params.sim_engine is not None:
        scorer = engine_scorer(obj, grasp, cm, params.sim_engine)
    reranker = None if scorer is None else Reranker(scorer)
    first_sim_cycle = 0 if params.sim_cycles == 0 else max(0, params.cycles - params.sim_cycles)
    xt0 = np.ascontiguousarray(x0.T)
    base_pairs = self_intersection_pairs(x0, faces)

    def no_new_intersection(xt_: np.ndarray) -> bool:
        if not base_pairs:
            return not self_intersects(xt_.T, faces)
        return not (self_intersection_pairs(xt_.T, faces) - base_pairs)

    first = evaluator.evaluate(xt0, full=True)
    if isinstance(first, str):
        raise UserError(f"{obj.name}: the grasp cannot be executed on the original object ({first})")
    if params.fingertip == "point" and (not first.lc or first.lc <= 0.0):
        raise UserError(f"{obj.name}: the grasp does not hold the object before the attack (LC = 0: no contact "
                        "forces balance gravity); attack a grasp that lifts it")
    rng = np.random.default_rng(params.seed)
    xt, cur = xt0, first
    cycles: list[CycleStats] = []
    bar = _progress(progress, params.cycles * params.steps_per_cycle())
    try:
        for c in range(params.cycles):
            on_step = None if bar is None else _advance(bar, c + 1, params.cycles)
            rerank = reranker if reranker is not None and c >= first_sim_cycle else None
            xt, cur, stats = _cycle(c, xt, cur, evaluator, params, rng, on_step, rerank,
                                    no_new_intersection if params.check_self_intersection else None)
            cycles.append(stats)
    finally:
        if bar is not None:
            bar.stop()

    result, adv = _result(obj, grasp, params, cm, g, evaluator, first, xt, faces, base_pairs, cycles, t_start)
    result.notes.extend(attack_notes(result))
    return result, adv


def _result(obj: RigidObject, grasp: Grasp, params: AttackParams, cm: ContactModel, g: np.ndarray,
            evaluator: ShapeEvaluator, first: Evaluation, xt: np.ndarray, faces: np.ndarray,
            base_pairs: set[tuple[int, int]], cycles: list[CycleStats], t_start: float
            ) -> tuple[AttackResult, trimesh.Trimesh]:
    """The attack's record and the adversarial mesh, from the final shape `xt` and the cycles' records."""
    x0 = np.asarray(obj.mesh.vertices, dtype=float)
    final = evaluator.evaluate(xt, full=True)
    assert not isinstance(final, str)
    assert first.lc is not None and final.lc is not None and first.gs is not None and final.gs is not None
    x_adv = np.ascontiguousarray(xt.T)
    adv = trimesh.Trimesh(x_adv, faces, process=False)
    final_pairs = self_intersection_pairs(x_adv, faces)
    dfm = deformation(x0, x_adv)
    seconds = time.perf_counter() - t_start
    evaluations = sum(s.steps for s in cycles)
    rejected = {"miss": 0, "flip": 0, "volume": 0, "budget": 0, "solver": 0, "intersect": 0}
    for s in cycles:
        for k, v in s.rejected_invalid.items():
            rejected[k] += v
    result = AttackResult(
        method=params.method, seed=params.seed, object=obj.name, gripper=grasp.gripper,
        lc_before=float(first.lc), lc_after=float(final.lc), gs_before=float(first.gs), gs_after=float(final.gs),
        objective_before=first.objective, objective_after=final.objective, lap_before=first.lap,
        lap_after=final.lap, chamfer=dfm.chamfer, hausdorff=dfm.hausdorff, l2=dfm.l2, deformation=dfm,
        evaluations=evaluations, rejected_invalid=rejected, seconds=seconds,
        evaluations_per_second=evaluations / seconds, mvc_seconds=sum(s.mvc_seconds for s in cycles),
        watertight=is_watertight(x_adv, faces), self_intersecting=bool(final_pairs),
        self_intersecting_before=bool(base_pairs), new_self_intersections=len(final_pairs - base_pairs),
        vertices=len(x_adv), faces=len(faces), volume_before_m3=first.volume, volume_after_m3=final.volume,
        com_before=first.com.tolist(), com_after=final.com.tolist(),
        contacts_before=first.contacts.points.tolist(), contacts_after=final.contacts.points.tolist(),
        mass=obj.mass, gravity=g.tolist(), contact_model=cm, params=params, cycles=cycles)
    return result, adv


def _cycle(c: int, xt: np.ndarray, cur: Evaluation, evaluator: ShapeEvaluator, params: AttackParams,
           rng: np.random.Generator, on_step: Callable[[int, float], None] | None, reranker: Reranker | None,
           best_check: Callable[[np.ndarray], bool] | None) -> tuple[np.ndarray, Evaluation, CycleStats]:
    """Annealing cycle `c` from shape `xt` (evaluated as `cur`): the cage, its MVC weights, the annealing and,
    with a reranker, the physical re-ranking of the cycle's best shapes; the cycle's result and its record."""
    size = params.cage_size * params.cage_shrink ** c
    t_c = time.perf_counter()
    cage = box_cage(xt.T, size, params.margin_factor * size, params.max_cage_points)
    active = _active_points(cage.vertices, cur.contacts.points, params.max_active_points)
    pts = np.ascontiguousarray(xt.T)
    totals = mean_value_total(pts, cage.lo, cage.hi)
    weights_t = mean_value_coordinates(pts, cage.vertices, cage.faces, columns=active, totals=totals,
                                       dtype=np.float32, memory_mb=params.mvc_memory_mb, transposed=True)
    patch_list = patches(cage.adjacency(), active, params.patch_rings)
    t_mvc = time.perf_counter() - t_c
    t_a = time.perf_counter()
    out = anneal(evaluator, xt, cur, weights_t, patch_list, params.epsilon_factor * size, params.t0,
                 params.t_min, params.alpha, rng, on_step, best_check=best_check,
                 keep_bests=params.sim_candidates if reranker is not None else 0,
                 keep_gap_m=5 * params.epsilon_factor * size)
    sim_scores: list[float | None] = []
    sim_choice = None
    t_sim = 0.0  # seconds spent measuring candidates (0 without re-ranking)
    if reranker is not None:
        t0_sim = time.perf_counter()
        cands = list(out.recent_bests) + [(xt, cur)]  # newest best first, the cycle's start last
        sim_choice, sim_scores = reranker.choose([(x_, e_.objective) for x_, e_ in cands])
        xt, cur = cands[sim_choice]
        t_sim = time.perf_counter() - t0_sim
    else:
        xt, cur = out.best_xt, out.best
    stats = CycleStats(
        cycle=c + 1, cage_size_m=size, epsilon_m=params.epsilon_factor * size, cage_cells=list(cage.counts),
        control_points=cage.n_points, active_points=len(active), steps=out.steps, accepted=out.accepted,
        improved=out.improved, rejected_invalid=out.rejected_invalid, best_objective=cur.objective,
        lc=cur.lc, gs=cur.gs,
        weights_mib=weights_t.nbytes / 2**20, mvc_seconds=t_mvc,
        anneal_seconds=time.perf_counter() - t_a - t_sim, sim_scores=sim_scores, sim_choice=sim_choice,
        sim_seconds=t_sim, best_trace=out.trace)
    return xt, cur, stats


def attack_notes(r: AttackResult) -> list[str]:
    """What a reader might misread in the numbers, said in words (LC and GS moving apart, nothing gained)."""
    notes = []
    d_lc, d_gs = r.lc_after - r.lc_before, r.gs_after - r.gs_before
    if d_lc > 1e-9 and d_gs < -1e-12:
        notes.append(f"LC rose ({r.lc_before:.4f} -> {r.lc_after:.4f}) while GS fell ({r.gs_before:.5f} -> "
                     f"{r.gs_after:.5f}): the objective weights GS by lambda1 = {r.params.lambda1:g}, so lowering GS "
                     "outweighed raising LC (the attack made the grasp easier to lift, harder to keep stable)")
    elif d_gs > 1e-12 and d_lc < -1e-9:
        notes.append(f"GS rose ({r.gs_before:.5f} -> {r.gs_after:.5f}) while LC fell ({r.lc_before:.4f} -> "
                     f"{r.lc_after:.4f}): the objective traded stability for lift capability")
    if r.objective_after >= r.objective_before:
        notes.append("no proposal improved the objective: the adversarial object equals the original")
    return notes
def _pad_model(grasp: Grasp, params: AttackParams) -> PadModel | None:
    """The pad objective's fingertip model (the simulated gripper's pad size), or None for point fingertips."""
    if params.fingertip != "pad":
        return None
    from advgrasp_xsim.backends.grippers import PAD_2F85_M, PAD_3F_M  # engine-free geometry constants

    w, ln, _ = PAD_2F85_M if grasp.gripper == "two_finger" else PAD_3F_M
    return PadModel(half_w=w / 2, half_l=ln / 2, tol_m=params.pad_tolerance_m, n_perturb=params.robust_samples,
                    sigma_m=params.pose_sigma_m, sigma_rot_deg=params.pose_sigma_deg, robust=params.robust,
                    seed=params.seed)


def _progress(enabled: bool, total: int):
    """Progress on stderr (a bar on a terminal, else a plain line every few seconds), or None."""
    if not enabled:
        return None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from advgrasp_xsim.progress import make_progress

    bar = make_progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        TextColumn("best {task.fields[best]}"), console=Console(stderr=True))
    bar.add_task("attack", total=total, best="-")
    bar.start()
    return bar


def _advance(bar, cycle: int, cycles: int):
    task = bar.task_ids[0]

    def on_step(step: int, best: float) -> None:
        bar.update(task, advance=1, description=f"cycle {cycle}/{cycles}", best=f"{best:.5g}")

    return on_step


OUTPUT_FILES = {"obj": "adversarial.obj", "stl": "adversarial.stl", "json": "attack.json"}


def write_outputs(result: AttackResult, mesh: trimesh.Trimesh, folder: Path) -> None:
    """Write adversarial.obj, adversarial.stl (binary) and attack.json (strict JSON) into an existing folder."""
    from advgrasp_xsim.jsonout import dumps

    mesh.export(folder / OUTPUT_FILES["obj"], file_type="obj", include_normals=False)
    mesh.export(folder / OUTPUT_FILES["stl"], file_type="stl")
    (folder / OUTPUT_FILES["json"]).write_text(dumps(result.model_dump(mode="python")) + "\n")


def save_outputs(result: AttackResult, mesh: trimesh.Trimesh, out_dir: str | Path) -> dict[str, Path]:
    """Write the attack's files into `out_dir` atomically: all three, or none (see advgrasp_xsim.outputs)."""
    out = Path(out_dir)
    with atomic_dir(out) as staging:
        write_outputs(result, mesh, staging)
    return {k: out / name for k, name in OUTPUT_FILES.items()}


__all__ = ["AttackParams", "AttackResult", "CycleStats", "Evaluation", "run_attack", "save_outputs"]
