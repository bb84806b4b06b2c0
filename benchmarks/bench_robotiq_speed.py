"""Benchmark: the articulated Robotiq hand against the parametric fingertips in one engine, same box trials.

Per box and gripper model: simulation steps per second (CPU and wall) over `--repeats` undisturbed trials at
20 N with 1 kg, and MinGF / MaxLM (fast mode). Boxes: the conformance box (1 kg, 0.06 x 0.10 x 0.06 m) and
the same box 5 cm tall. `--json` prints one JSON object. Run from the repository root:

    nice -n 10 python benchmarks/bench_robotiq_speed.py --engine sapien --json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.backends.registry import get_backend  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import max_liftable_mass, min_grasp_force, run_trial  # noqa: E402

BOXES = ("builtin:box", "builtin:box?size=0.06,0.1,0.05")
MODELS = ("parametric", "robotiq")


def run_case(engine: str, source: str, gripper_model: str, repeats: int) -> dict:
    obj = load_object(ObjectSpec(source=source, mass=1.0))
    with get_backend(engine, gripper_model=gripper_model) as b:
        b.setup(obj, default_grasp(obj), ContactModel(), "pad")
        run_trial(b, 20.0, 1.0)  # warm-up (first build, caches)
        steps, c0, w0 = 0, time.process_time(), time.perf_counter()
        outcome = None
        for _ in range(repeats):
            r = run_trial(b, 20.0, 1.0)
            steps += round(r.sim_seconds / b.dt)
            outcome = r.outcome
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        mingf = min_grasp_force(b, "fast")
        maxlm = max_liftable_mass(b, "fast")
        row = {"object": source, "gripper_model": gripper_model, "engine": b.version, "trial_20n": outcome,
               "steps": steps, "steps_per_cpu_s": round(steps / cpu), "steps_per_wall_s": round(steps / wall),
               "mingf_n": mingf.value, "mingf_status": mingf.status, "maxlm_kg": maxlm.value,
               "maxlm_status": maxlm.status}
    print(f"{source} {gripper_model}: {row['steps_per_cpu_s']} steps/s CPU, MinGF {mingf.display}, "
          f"MaxLM {maxlm.display}", file=sys.stderr)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="sapien")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    t0 = time.perf_counter()
    rows = [run_case(a.engine, box, model, a.repeats) for box in BOXES for model in MODELS]
    result = {"benchmark": "bench_robotiq_speed", "engine": a.engine, "python": platform.python_version(),
              "machine": platform.machine(), "load_average_1min": round(os.getloadavg()[0], 2), "rows": rows,
              "total_wall_seconds": round(time.perf_counter() - t0, 1)}
    if a.json:
        print(json.dumps(result, indent=2))
    else:
        for r in rows:
            print(f"{r['object']:32s} {r['gripper_model']:10s} {r['steps_per_cpu_s']:>7d} steps/s CPU "
                  f"{r['steps_per_wall_s']:>7d} wall  MinGF {r['mingf_n']} N  MaxLM {r['maxlm_kg']} kg")


if __name__ == "__main__":
    main()
