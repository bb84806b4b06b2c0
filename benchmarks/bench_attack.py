"""Benchmark of the attack: the full paper schedule (five cycles of 912 proposals) on one core.

Cases: a 4,000-face mesh (the scanned mustard bottle when the objects directory is there, else a
procedural superquadric of 5,120 faces) and a primitive (builtin:box, 2,048 faces), AdvGrasp (LC + GS + Lap,
the costliest objective), default settings; and the 4,000-face mesh again without the displacement
budget (the paper's method exactly). Prints one JSON object with `--json`. `--suite-objects` runs instead the
suite's own objects (their suite mass and rank-1 Dex-Net grasp, as `bench run` attacks them) and prints each
attack's CPU seconds, where they went (MVC, self-intersection checks) and the sha256 of the adversarial
vertices (the same code path before and after a speed-up must give the same hash).

    python benchmarks/bench_attack.py --json
    python benchmarks/bench_attack.py --suite-objects mustard_bottle,banana,tomato_soup_can,potted_meat_can --json
"""

from __future__ import annotations

import os

# One core: single-threaded BLAS, and pinned to one CPU where the OS allows it.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from advgrasp_xsim.attack.run import AttackParams, run_attack  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402

TARGET_S = 30.0


def _objects_dir() -> Path | None:
    d = os.environ.get("ADVGRASP_OBJECTS")
    p = Path(d) if d else REPO.parent / "shared" / "objects"
    return p if (p / "MANIFEST.json").is_file() else None


def _case(source: str, root: Path | None, params: AttackParams) -> dict:
    obj = load_object(source, root)
    grasp = default_grasp(obj)
    t, cpu = time.perf_counter(), time.process_time()
    result, _ = run_attack(obj, grasp, params)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    return {
        "object": source, "faces": len(obj.mesh.faces), "vertices": len(obj.mesh.vertices),
        "method": params.method, "max_displacement": params.max_displacement, "seconds": round(wall, 3),
        "cpu_seconds": round(cpu, 3), "cpu_evaluations_per_second": round(result.evaluations / cpu, 1),
        "evaluations": result.evaluations, "evaluations_per_second": round(result.evaluations / wall, 1),
        "mvc_seconds": round(result.mvc_seconds, 3),
        "anneal_seconds": round(sum(c.anneal_seconds for c in result.cycles), 3),
        "lc": [round(result.lc_before, 4), round(result.lc_after, 4)],
        "gs": [round(result.gs_before, 6), round(result.gs_after, 6)],
        "objective": [round(result.objective_before, 5), round(result.objective_after, 5)],
        "chamfer": round(result.chamfer, 5), "hausdorff": round(result.hausdorff, 5), "l2": round(result.l2, 5),
        "max_displacement_mm": round(result.deformation.max_displacement_m * 1000, 3),
        "watertight": result.watertight, "self_intersecting": result.self_intersecting,
        "cycles": [{"cage_size_mm": round(c.cage_size_m * 1000, 3), "control_points": c.control_points,
                    "active_points": c.active_points, "weights_mib": round(c.weights_mib, 2),
                    "mvc_s": round(c.mvc_seconds, 3), "anneal_s": round(c.anneal_seconds, 3),
                    "accepted": c.accepted, "best_objective": round(c.best_objective, 5)} for c in result.cycles],
        "under_target": wall < TARGET_S, "under_target_cpu": cpu < TARGET_S,
    }


def _suite_case(name: str, root: Path, suite_file: Path, params: AttackParams) -> dict:
    """One attack as `bench run` makes it: the suite object's mesh and mass, its rank-1 Dex-Net grasp."""
    import hashlib

    import numpy as np

    from advgrasp_xsim.attack import run as attack_run
    from advgrasp_xsim.objects import from_mesh, read_mesh_file
    from advgrasp_xsim.suite.model import load_suite

    o = load_suite(suite_file).object(name)
    obj = from_mesh(read_mesh_file(root / o.mesh_file), mass=o.mass_kg, name=name, source=o.source)
    grasp = o.family_grasps("dexnet")[0].grasp
    checks = {"calls": 0, "cpu_s": 0.0}
    plain = {f: getattr(attack_run, f) for f in ("self_intersects", "self_intersection_pairs")}

    def timed(fn):  # the self-intersection checks' share (the same functions, counted)
        def call(*args):
            c = time.process_time()
            try:
                return fn(*args)
            finally:
                checks["calls"] += 1
                checks["cpu_s"] += time.process_time() - c
        return call

    for f, fn in plain.items():
        setattr(attack_run, f, timed(fn))
    try:
        cpu = time.process_time()
        result, adv = attack_run.run_attack(obj, grasp, params)
        cpu = time.process_time() - cpu
    finally:
        for f, fn in plain.items():
            setattr(attack_run, f, fn)
    sha = hashlib.sha256(np.ascontiguousarray(adv.vertices, dtype=np.float64).tobytes()).hexdigest()
    return {"object": name, "faces": len(obj.mesh.faces), "vertices": len(obj.mesh.vertices),
            "method": params.method, "evaluations": result.evaluations, "cpu_seconds": round(cpu, 2),
            "wall_seconds": round(result.seconds, 2), "mvc_wall_seconds": round(result.mvc_seconds, 2),
            "self_intersection_checks": checks["calls"], "self_intersection_cpu_s": round(checks["cpu_s"], 2),
            "lc": [result.lc_before, result.lc_after], "gs": [result.gs_before, result.gs_after],
            "adversarial_vertices_sha256": sha}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--suite-objects", default=None, help="comma-separated suite objects to attack instead")
    ap.add_argument("--suite", default=str(REPO / "suites" / "advgrasp20.json"), help="suite file")
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        pinned = True
    except (AttributeError, OSError):
        pinned = False
    root = _objects_dir()
    if args.suite_objects:
        if root is None:
            ap.error("--suite-objects needs the scanned objects ($ADVGRASP_OBJECTS or ../shared/objects)")
        params = AttackParams(method="advgrasp", seed=args.seed)
        rows = [_suite_case(n, root, Path(args.suite), params) for n in args.suite_objects.split(",")]
        out = {"benchmark": "attack on suite objects", "one_core": pinned, "python": platform.python_version(),
               "load_average": os.getloadavg(), "cases": rows}
        lines = [f"{r['object']:18s} {r['cpu_seconds']:6.2f} CPU s  (self-intersection {r['self_intersection_cpu_s']}"
                 f" s in {r['self_intersection_checks']} checks)  sha256 {r['adversarial_vertices_sha256'][:16]}"
                 for r in rows]
    else:
        mesh4k = "objects:mustard_bottle" if root is not None else "builtin:superquadric"
        default = AttackParams(method="advgrasp", seed=args.seed)
        cases = [_case(mesh4k, root, default), _case("builtin:box", root, default),
                 _case(mesh4k, root, default.model_copy(update={"max_displacement": 0.0}))]
        out = {
            "benchmark": "attack", "schedule": {"t0": default.t0, "t_min": default.t_min, "alpha": default.alpha,
                                                "cycles": default.cycles,
                                                "steps_per_cycle": default.steps_per_cycle()},
            "one_core": pinned, "python": platform.python_version(), "load_average": os.getloadavg()[0],
            "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "target_seconds": TARGET_S, "cases": cases,
        }
        lines = [f"{c['object']:28s} {c['faces']:5d} faces  budget {c['max_displacement']}  {c['seconds']:6.1f} s "
                 f"({c['cpu_seconds']:.1f} s CPU)  {c['evaluations_per_second']:6.1f} eval/s  LC {c['lc']}  "
                 f"GS {c['gs']}" for c in cases]
    print(json.dumps(out, indent=2) if args.json else "\n".join(lines))

if __name__ == "__main__":
    main()
