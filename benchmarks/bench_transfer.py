"""Transfer of adversarial objects to physics: each attack variant on a fixed set of (object, grasp) pairs,
MinGF and MaxLM measured in PyBullet, MuJoCo and SAPIEN on the original and every adversarial object.

Pairs (deterministic, documented in docs/ATTACK.md): the scanned objects in MANIFEST order with their default
two-finger grasp, kept when the grasp fits the 2F-85 stroke with pads and lifts the object analytically
(LC > 0, point contacts); then, in the same order, the grasp across the other horizontal axis (through the
CoM, top-down) where it qualifies, until `--pairs` pairs are taken.

Variants (all ALC, seed 0, the same annealing schedule):
- `paper-off`: the paper's objective (point contacts), displacement budget off (the method's settings);
- `paper-2%`: the paper's objective, the default 2 % budget;
- `pad-2%`: `--fingertip pad` (pad contact set, mean over the nominal and 4 perturbed poses), 2 % budget;
- `pad-sim-2%`: `pad-2%` plus `--sim-engine` (default pybullet) re-ranking the 2 best shapes of each of the
  last 2 cycles; that engine is excluded from this variant's score (held out: the other two);
- `point-sim-2%`: the paper's objective with the same simulation in the loop.

Per variant and engine: the fraction of pairs made harder beyond two resolution steps (MinGF up by more than
0.4 N or MaxLM down by more than 0.2 kg), the fraction made easier (not harder, and MinGF down by more than
0.4 N or MaxLM up by more than 0.2 kg), the median changes, and the deformation (Hausdorff / bbox diagonal).
Bounds are turned into numbers: MinGF "> 50 N" = 50.2, "<= 0.2 N" = 0.2; MaxLM "< 1 kg" = 0.9, ">= 50 kg" = 50.
A cell whose simulation went bad is left out of that engine's fractions (and counted).

    nice -n 10 python benchmarks/bench_transfer.py --workers 2 --out advgrasp_transfer --json

Results per pair are written to `--out` as they finish, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from advgrasp_xsim.models import ContactModel, Grasp  # noqa: E402
from advgrasp_xsim.protocols.tolerances import GRID_STEPS  # noqa: E402

ENGINES = ("pybullet", "mujoco", "sapien")
METRICS = ("mingf", "maxlm")
STEPS = {m: GRID_STEPS[m] for m in METRICS}
HARDER_SIGN = {"mingf": 1.0, "maxlm": -1.0}  # a harder grasp needs more force / lifts less mass
VARIANTS = ("paper-off", "paper-2%", "pad-2%", "pad-sim-2%", "point-sim-2%")
DEFAULT_VARIANTS = ("paper-off", "paper-2%", "pad-2%", "pad-sim-2%")


def _objects_dir(arg: str | None) -> Path:
    d = arg or os.environ.get("ADVGRASP_OBJECTS")
    candidates = (REPO.parent / "shared" / "objects", REPO.parent.parent / "shared" / "objects")
    p = Path(d) if d else next((q for q in candidates if (q / "MANIFEST.json").is_file()), candidates[0])
    if not (p / "MANIFEST.json").is_file():
        raise SystemExit(f"error: no MANIFEST.json in {p}; pass --objects-dir")
    return p


def _across_other_axis(obj) -> Grasp:
    """Top-down two-finger grasp through the CoM across the horizontal axis the default grasp does not use."""
    lo, hi = obj.mesh.bounds
    ext = hi - lo
    axis = 1 if ext[0] <= ext[1] else 0
    e = np.zeros(3)
    e[axis] = 1.0
    half = ext[axis] / 2
    c = obj.com
    return Grasp(gripper="two_finger", contacts=[tuple(c + half * e), tuple(c - half * e)],
                 closing=[tuple(-e), tuple(e)], approach=(0.0, 0.0, -1.0))


def _qualifies(obj, grasp: Grasp) -> bool:
    from advgrasp_xsim.backends.grippers import build_gripper
    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.metrics.evaluate import evaluate_grasp

    try:
        build_gripper(obj, grasp, "pad")
        return evaluate_grasp(obj, grasp, ContactModel()).lc > 0.0
    except UserError:
        return False


def select_pairs(root: Path, n: int) -> list[dict[str, Any]]:
    """The first `n` qualifying (object, grasp) pairs: default grasps first, then the other axis."""
    from advgrasp_xsim.catalog import scanned_manifest
    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.grasps import default_grasp
    from advgrasp_xsim.objects import load_object

    names = [m["name"] for m in scanned_manifest(root)]
    pairs: list[dict[str, Any]] = []
    for kind in ("default", "other-axis"):
        for name in names:
            if len(pairs) >= n:
                return pairs
            obj = load_object(f"objects:{name}", root)
            try:
                g = default_grasp(obj) if kind == "default" else _across_other_axis(obj)
            except UserError:
                continue
            if _qualifies(obj, g):
                pairs.append({"object": name, "grasp_kind": kind, "grasp": g.model_dump(mode="json")})
    return pairs


def variant_params(name: str, alpha: float, cycles: int, seed: int, sim_engine: str):
    from advgrasp_xsim.attack.run import AttackParams

    base = {"method": "alc", "seed": seed, "alpha": alpha, "cycles": cycles}
    sim = {"sim_engine": sim_engine, "sim_candidates": 2, "sim_cycles": 2}
    table = {
        "paper-off": {"fingertip": "point", "max_displacement": 0.0},
        "paper-2%": {"fingertip": "point", "max_displacement": 0.02},
        "pad-2%": {"fingertip": "pad", "max_displacement": 0.02},
        "pad-sim-2%": {"fingertip": "pad", "max_displacement": 0.02, **sim},
        "point-sim-2%": {"fingertip": "point", "max_displacement": 0.02, **sim},
    }
    return AttackParams(**base, **table[name])


def _number(res: dict[str, Any], metric: str) -> float | None:
    """A protocol result as a number (bounds as documented above), None when invalid."""
    st = res["status"]
    if st == "ok":
        return float(res["value"])
    if st == "capped":
        return float(res["bound_value"])
    if st == "not_held_at_start":
        return float(res["start"]) + (STEPS[metric] if metric == "mingf" else -STEPS[metric])
    return None


def measure_object(obj, grasp: Grasp) -> dict[str, Any]:
    """MinGF and MaxLM (fast, pad fingertips) in every engine: numbers, statuses and CPU seconds."""
    from advgrasp_xsim.backends.collision import collision_pieces
    from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction
    from advgrasp_xsim.protocols.jobs import run_job

    cm, opts = ContactModel(), MetricOptions()
    t = time.process_time()
    pieces = collision_pieces(obj, grasp, "pad")
    out: dict[str, Any] = {"pieces": len(pieces.hulls), "collision": pieces.method,
                           "decompose_cpu_s": time.process_time() - t}
    for e in ENGINES:
        for m in METRICS:
            t = time.process_time()
            r = run_job(e, m, "fast", obj, grasp, cm, "pad", opts, analytic_prediction(obj, grasp, cm, m, opts), 0)
            cell: dict[str, Any] = {"cpu_s": time.process_time() - t}
            if "error" in r:
                cell.update(value=None, status="error", error=r["error"])
            else:
                cell.update(value=_number(r["result"], m), status=r["result"]["status"],
                            trials=r["result"].get("trials"))
            out[f"{e}/{m}"] = cell
    return out


def run_pair(job: dict[str, Any]) -> dict[str, Any]:
    """Attack one pair with every variant and measure everything; cached in `job['path']`."""
    from advgrasp_xsim.attack.run import run_attack
    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.objects import load_object

    path = Path(job["path"])
    rec: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
    rec.update(object=job["object"], grasp_kind=job["grasp_kind"], grasp=job["grasp"])
    obj = load_object(f"objects:{job['object']}", job["root"])
    grasp = Grasp.model_validate(job["grasp"])

    def save() -> None:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(rec, indent=1))
        os.replace(tmp, path)

    if "original" not in rec:
        rec["original"] = measure_object(obj, grasp)
        save()
    rec.setdefault("variants", {})
    for v in job["variants"]:
        if v in rec["variants"]:
            continue
        params = variant_params(v, job["alpha"], job["cycles"], job["seed"], job["sim_engine"])
        t = time.process_time()
        try:
            res, adv = run_attack(obj, grasp, params)
        except UserError as err:
            rec["variants"][v] = {"error": str(err)}
            save()
            continue
        attack_cpu = time.process_time() - t
        sim_s = sum(c.sim_seconds for c in res.cycles)
        np.save(path.with_name(f"{path.stem}_{v}.npy"), np.asarray(adv.vertices))  # for later analysis
        adv_obj = obj.with_mesh(adv, name=f"{obj.name}-{v}", deformed=job.get("collision") == "contact-exact")
        rec["variants"][v] = {
            "attack_cpu_s": attack_cpu, "sim_wall_s": sim_s, "lc": [res.lc_before, res.lc_after],
            "hausdorff": res.hausdorff, "chamfer": res.chamfer,
            "sim_scores": [c.sim_scores for c in res.cycles], "sim_choice": [c.sim_choice for c in res.cycles],
            "measured": measure_object(adv_obj, grasp),
        }
        save()
    return rec


def summarise(records: list[dict[str, Any]], variants: list[str], sim_engine: str) -> dict[str, Any]:
    """Per variant and engine: fractions harder / easier, median changes, invalid cells, deformation."""
    out: dict[str, Any] = {}
    for v in variants:
        recs = [r for r in records if v in r.get("variants", {}) and "measured" in r["variants"][v]]
        haus = [r["variants"][v]["hausdorff"] for r in recs]
        row: dict[str, Any] = {"pairs": len(recs), "attack_errors": sum(
            1 for r in records if "error" in r.get("variants", {}).get(v, {})),
            "hausdorff_median": statistics.median(haus) if haus else None,
            "hausdorff_max": max(haus) if haus else None,
            "within_2pct": sum(h <= 0.02 + 1e-9 for h in haus),
            "engines": {}}
        for e in ENGINES:
            harder = easier = valid = invalid = 0
            deltas: dict[str, list[float]] = {m: [] for m in METRICS}
            for r in recs:
                d = {}
                for m in METRICS:
                    a = r["original"][f"{e}/{m}"]["value"]
                    b = r["variants"][v]["measured"][f"{e}/{m}"]["value"]
                    d[m] = None if a is None or b is None else b - a
                if any(x is None for x in d.values()):
                    invalid += 1
                    continue
                valid += 1
                for m in METRICS:
                    deltas[m].append(d[m])  # type: ignore[arg-type]
                h = any(HARDER_SIGN[m] * d[m] > 2 * STEPS[m] + 1e-9 for m in METRICS)  # type: ignore[operator]
                s = any(-HARDER_SIGN[m] * d[m] > 2 * STEPS[m] + 1e-9 for m in METRICS)  # type: ignore[operator]
                harder += h
                easier += (s and not h)
            row["engines"][e] = {
                "valid": valid, "invalid": invalid,
                "harder": harder / valid if valid else None, "easier": easier / valid if valid else None,
                "median_d_mingf_n": statistics.median(deltas["mingf"]) if valid else None,
                "median_d_maxlm_kg": statistics.median(deltas["maxlm"]) if valid else None,
                "in_loop": v.endswith("sim-2%") and e == sim_engine,
            }
        scored = [x["harder"] for e, x in row["engines"].items() if not x["in_loop"] and x["harder"] is not None]
        row["min_harder_held_out"] = min(scored) if scored else None
        row["meets_target"] = bool(scored and min(scored) >= 0.8 and row["within_2pct"] == row["pairs"])
        out[v] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects-dir")
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--variants", default=",".join(DEFAULT_VARIANTS))
    ap.add_argument("--alpha", type=float, default=0.85, help="cooling rate (0.85: 114 proposals per cycle)")
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sim-engine", default="pybullet")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "advgrasp_transfer"))
    ap.add_argument("--collision", default="coacd", choices=("coacd", "contact-exact"),
                    help="adversarial meshes' collision geometry (coacd: the table of 2026-12-15)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--summary-only", action="store_true", help="summarise the pairs already in --out, run nothing")
    a = ap.parse_args()
    variants = [v for v in a.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            raise SystemExit(f"error: unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
    root = _objects_dir(a.objects_dir)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    pairs = select_pairs(root, a.pairs)
    jobs = [{**p, "root": str(root), "variants": variants, "alpha": a.alpha, "cycles": a.cycles, "seed": a.seed,
             "sim_engine": a.sim_engine, "collision": a.collision,
             "path": str(out / f"{i:02d}_{p['object']}_{p['grasp_kind']}.json")}
            for i, p in enumerate(pairs)]
    records: list[dict[str, Any]] = []
    if a.summary_only:
        records = [json.loads(Path(j["path"]).read_text()) for j in jobs if Path(j["path"]).is_file()]
        records = [r for r in records if any(v in r.get("variants", {}) for v in variants)]
    else:
        from advgrasp_xsim.executor import run_tasks

        records = run_tasks(run_pair, [(j,) for j in jobs], a.workers, on_done=lambda i, r: print(
            f"done {r['object']} ({r['grasp_kind']})", file=sys.stderr, flush=True))
    cpu_children = sum(
        r["original"]["decompose_cpu_s"] + sum(c["cpu_s"] for k, c in r["original"].items() if "/" in k)
        + sum(x.get("attack_cpu_s", 0.0) + x.get("measured", {}).get("decompose_cpu_s", 0.0)
              + sum(c["cpu_s"] for k, c in x.get("measured", {}).items() if "/" in k)
              for x in r["variants"].values())
        for r in records)
    summary = summarise(records, variants, a.sim_engine)
    data = {"pairs": [{"object": p["object"], "grasp_kind": p["grasp_kind"]} for p in pairs],
            "pairs_done": len(records),
            "settings": {"method": "alc", "alpha": a.alpha, "cycles": a.cycles, "seed": a.seed,
                         "sim_engine": a.sim_engine, "fingertip_in_engines": "pad", "mode": "fast",
                         "collision": a.collision,
                         "contact_model": ContactModel().model_dump()},
            "summary": summary, "wall_s": time.perf_counter() - t_wall,
            "cpu_s_main": time.process_time() - t_cpu, "cpu_s_recorded": cpu_children}
    if a.json:
        print(json.dumps(data, indent=1))
        return
    for v, row in summary.items():
        cells = "  ".join(
            f"{e}{'*' if x['in_loop'] else ''}: harder {x['harder'] if x['harder'] is None else round(x['harder'], 2)} "
            f"easier {x['easier'] if x['easier'] is None else round(x['easier'], 2)} "
            f"dMinGF {x['median_d_mingf_n']} dMaxLM {x['median_d_maxlm_kg']} (n {x['valid']})"
            for e, x in row["engines"].items())
        print(f"{v:13s} pairs {row['pairs']} haus med {row['hausdorff_median']} max {row['hausdorff_max']} | {cells}")


if __name__ == "__main__":
    main()
