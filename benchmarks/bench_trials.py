"""Benchmark: paper vs fast mode of MinGF, MaxLM and MaxED on the same grasps in one run.

Per case and metric: value, trials, simulated seconds, wall seconds in each mode, whether the values agree
and how much cheaper fast mode is. `--json` prints one JSON object. Run from the repository root:

    python benchmarks/bench_trials.py --json > out/bench_trials.json
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics import evaluate_grasp
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols import max_external_disturbance, max_liftable_mass, min_grasp_force

CASES = [
    # (object, gripper, fingertip)
    ("builtin:box", "two_finger", "point"),
    ("builtin:cylinder", "three_finger", "pad"),
]


def run_case(engine: str, source: str, gripper: str, fingertip: str, metrics: list[str]) -> list[dict]:
    obj = load_object(source)
    grasp = default_grasp(obj, gripper)
    cm = ContactModel()
    analytic = evaluate_grasp(obj, grasp, cm).min_grip_force_n
    rows = []
    with get_backend(engine) as b:
        b.setup(obj, grasp, cm, fingertip)
        for metric in metrics:
            out = {}
            for mode in ("paper", "fast"):
                if metric == "mingf":
                    r = min_grasp_force(b, mode, guess_n=analytic)
                elif metric == "maxlm":
                    r = max_liftable_mass(b, mode, guess_kg=50.0 / analytic if analytic else None)
                else:
                    r = max_external_disturbance(b, mode)
                out[mode] = {"value": r.value, "display": r.display, "status": r.status, "trials": r.trials,
                             "sim_seconds": round(r.sim_seconds, 2), "wall_seconds": round(r.wall_seconds, 2)}
                print(f"{source} {gripper} {fingertip} {metric} {mode}: {r.display}, {r.trials} trials, "
                      f"{r.sim_seconds:.1f} sim s, {r.wall_seconds:.1f} wall s", file=sys.stderr)
            p, f = out["paper"], out["fast"]
            rows.append({
                "object": source, "gripper": gripper, "fingertip": fingertip, "metric": metric, "engine": b.version,
                "paper": p, "fast": f, "values_agree": p["value"] == f["value"] and p["status"] == f["status"],
                "sim_speedup": round(p["sim_seconds"] / f["sim_seconds"], 1) if f["sim_seconds"] else None,
                "wall_speedup": round(p["wall_seconds"] / f["wall_seconds"], 1) if f["wall_seconds"] else None,
                "analytic_min_grip_force_n": analytic,
            })
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="pybullet")
    ap.add_argument("--metrics", default="mingf,maxlm,maxed")
    ap.add_argument("--cases", default="all", help="'all' or comma-separated indices into CASES")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    metrics = a.metrics.split(",")
    cases = CASES if a.cases == "all" else [CASES[int(i)] for i in a.cases.split(",")]
    t0 = time.perf_counter()
    rows = [row for c in cases for row in run_case(a.engine, *c, metrics)]
    result = {"benchmark": "bench_trials", "engine": a.engine, "python": platform.python_version(),
              "machine": platform.machine(), "rows": rows, "total_wall_seconds": round(time.perf_counter() - t0, 1)}
    if a.json:
        print(json.dumps(result, indent=2))
    else:
        for r in rows:
            print(f"{r['object']:18s} {r['gripper']:12s} {r['fingertip']:5s} {r['metric']:5s} "
                  f"paper {r['paper']['display']:>18s} ({r['paper']['trials']} trials, "
                  f"{r['paper']['wall_seconds']} s)  "
                  f"fast {r['fast']['display']:>18s} ({r['fast']['trials']} trials, {r['fast']['wall_seconds']} s)  "
                  f"agree {r['values_agree']}  x{r['wall_speedup']}")


if __name__ == "__main__":
    main()
