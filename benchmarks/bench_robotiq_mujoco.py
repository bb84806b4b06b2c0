"""Benchmark: the articulated Robotiq 2F-85 (MJCF) against the parametric pads in MuJoCo, same box trial.

Per hand: the wall and CPU time of `run_trial` at 50 N (close, lift, hold: 1.9 simulated s) over `--repeats`
trials after one warm-up, as steps per second, plus the build time of the scene. `--json` prints one JSON
object. Run from the repository root (the gripper models from ../shared/grippers or $ADVGRASP_GRIPPERS):

    nice -n 10 python benchmarks/bench_robotiq_mujoco.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.backends.registry import get_backend  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import run_trial  # noqa: E402


def measure(gripper_model: str, source: str, repeats: int, force_n: float) -> dict:
    obj = load_object(ObjectSpec(source=source, mass=1.0))
    grasp = default_grasp(obj, "two_finger")
    with get_backend("mujoco", gripper_model=gripper_model) as b:
        t0 = time.perf_counter()
        b.setup(obj, grasp, ContactModel(), "pad")
        build_s = time.perf_counter() - t0
        run_trial(b, force_n, 1.0)  # warm-up
        walls, cpus, steps, outcomes = [], [], 0, []
        for _ in range(repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            r = run_trial(b, force_n, 1.0)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
            steps = round(r.sim_seconds / b.dt)
            outcomes.append(r.outcome)
        m = b._m  # noqa: SLF001 - the scene's size is part of what is measured
        return {"gripper_model": gripper_model, "object": source, "engine": b.version, "grip_force_n": force_n,
                "steps_per_trial": steps, "repeats": repeats, "build_wall_s": round(build_s, 3),
                "median_wall_s": round(statistics.median(walls), 4), "median_cpu_s": round(statistics.median(cpus), 4),
                "steps_per_s_wall": round(steps / statistics.median(walls)),
                "steps_per_s_cpu": round(steps / statistics.median(cpus)), "outcomes": sorted(set(outcomes)),
                "nbody": int(m.nbody), "nv": int(m.nv), "npair": int(m.npair), "neq": int(m.neq)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="builtin:box?size=0.06,0.10,0.03")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--force", type=float, default=50.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [measure(g, a.object, a.repeats, a.force) for g in ("parametric", "robotiq")]
    out = {"benchmark": "robotiq_mujoco", "machine": platform.machine(), "python": platform.python_version(),
           "load_average_1min": round(os.getloadavg()[0], 2), "rows": rows,
           "robotiq_over_parametric_wall": round(rows[1]["median_wall_s"] / rows[0]["median_wall_s"], 2)}
    if a.json:
        print(json.dumps(out))
    else:
        for r in rows:
            print(f"{r['gripper_model']:10s} {r['steps_per_s_wall']:7d} steps/s wall, {r['steps_per_s_cpu']:7d} "
                  f"steps/s CPU, median trial {r['median_wall_s']:.3f} s ({r['steps_per_trial']} steps), "
                  f"build {r['build_wall_s']:.2f} s, {r['outcomes']}")
        print(f"load average {out['load_average_1min']}; robotiq / parametric wall time "
              f"{out['robotiq_over_parametric_wall']}")


if __name__ == "__main__":
    main()
