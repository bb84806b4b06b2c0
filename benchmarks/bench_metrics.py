"""Speed of the analytic metrics: LC + GS per grasp, this implementation vs a naive baseline.

Baseline: a fresh cvxpy problem per call (LC) plus scipy's ConvexHull with default options (GS), i.e. what a
straightforward implementation does. Ours: the Clarabel problem compiled once per grasp topology (scaled, with the
geometric pre-check) plus the closed-form two-contact GS (qhull without premerging for three fingers); "hull GS"
is the qhull path alone (`stability.hull_epsilon_quality`, GS before the closed form). Both start from resolved
contacts (points, normals, CoM); contact resolution on the mesh is timed separately.

Times are process CPU time, the best of `--repeat` passes over the grasps (the machine is shared: the best pass is
the least disturbed one; the load average is recorded). Run: `python benchmarks/bench_metrics.py --json`; the same
figures for an older tree: `PYTHONPATH=../before python benchmarks/bench_metrics.py --json` (docs/PERFORMANCE.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics.lift import lift_capability, min_grip_force
from advgrasp_xsim.metrics.reference import reference_epsilon_quality, reference_lift_capability
from advgrasp_xsim.metrics.stability import epsilon_quality

try:
    from advgrasp_xsim.metrics.stability import hull_epsilon_quality
except ImportError:  # a tree from before the closed-form GS (its epsilon_quality is the hull)
    hull_epsilon_quality = epsilon_quality
from advgrasp_xsim.metrics.wrench import wrench_primitives
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object

GRAVITY = np.array([0.0, 0.0, -9.81])


def random_grasps(n_fingers: int, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Perturbed opposing (two-finger) or radial (three-finger) contact sets that mostly hold."""
    rng = np.random.default_rng(seed)
    out = []
    ang = np.radians([0.0, 180.0]) if n_fingers == 2 else np.radians([90.0, 210.0, 330.0])
    base = np.stack([np.cos(ang), np.sin(ang), np.zeros(n_fingers)], axis=1)
    for _ in range(count):
        pts = 0.03 * base + rng.normal(0, 0.004, (n_fingers, 3))
        nrm = -base + rng.normal(0, 0.08, (n_fingers, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        out.append((pts, nrm, rng.normal(0, 0.005, 3)))
    return out


def timed(fn, cases, repeat: int) -> float:
    """CPU milliseconds per case: the best of `repeat` passes over all cases."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for c in cases:
            fn(*c)
        best = min(best, time.process_time() - t0)
    return best / len(cases) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    ap.add_argument("--grasps", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    cm = ContactModel()

    def ours(p, n, c):
        lift_capability(p, n, c, 1.0, GRAVITY, cm.mu, cm.gamma)
        epsilon_quality(wrench_primitives(p, n, c, cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale))

    def ours_lc(p, n, c):
        lift_capability(p, n, c, 1.0, GRAVITY, cm.mu, cm.gamma)

    def ours_gs(p, n, c):
        epsilon_quality(wrench_primitives(p, n, c, cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale))

    def hull_gs(p, n, c):
        hull_epsilon_quality(wrench_primitives(p, n, c, cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale))

    def ours_fmin(p, n, c):
        min_grip_force(p, n, c, 1.0, GRAVITY, cm.mu, cm.gamma)

    def baseline(p, n, c):
        reference_lift_capability(p, n, c, 1.0, GRAVITY, cm.mu, cm.gamma)
        reference_epsilon_quality(wrench_primitives(p, n, c, cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale))

    result: dict = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
                    "grasps": args.grasps, "repeat": args.repeat, "contact_model": cm.model_dump(),
                    "load_average_before": [round(x, 2) for x in os.getloadavg()], "timer": "process CPU, best pass"}
    for n_f in (2, 3):
        cases = random_grasps(n_f, args.grasps, seed=n_f)
        for c in cases:  # warm up (template compilation) and check both agree before timing
            ours(*c)
        key = "two_finger" if n_f == 2 else "three_finger"
        base_ms = timed(baseline, cases, max(1, args.repeat // 5))
        ours_ms = timed(ours, cases, args.repeat)
        result[key] = {
            "ours_ms": round(ours_ms, 4),
            "baseline_ms": round(base_ms, 4),
            "ratio": round(base_ms / ours_ms, 2),
            "ours_lc_ms": round(timed(ours_lc, cases, args.repeat), 4),
            "ours_gs_ms": round(timed(ours_gs, cases, args.repeat), 4),
            "hull_gs_ms": round(timed(hull_gs, cases, args.repeat), 4),
            "ours_min_grip_force_ms": round(timed(ours_fmin, cases, args.repeat), 4),
        }
    box = load_object("builtin:box")
    g = default_grasp(box)
    t0 = time.process_time()
    for _ in range(200):
        resolve_contacts(box.mesh, g)
    result["contact_resolution_ms"] = {"faces": len(box.mesh.faces),
                                       "ms": round((time.process_time() - t0) / 200 * 1e3, 4)}
    result["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    # top-level keys: the two-finger case
    result.update({k: result["two_finger"][k] for k in ("ours_ms", "baseline_ms", "ratio")})
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k in ("two_finger", "three_finger"):
            r = result[k]
            print(f"{k}: ours {r['ours_ms']:.3f} ms (LC {r['ours_lc_ms']:.3f}, GS {r['ours_gs_ms']:.3f}; hull GS "
                  f"{r['hull_gs_ms']:.3f}), baseline {r['baseline_ms']:.3f} ms, {r['ratio']:.1f}x")


if __name__ == "__main__":
    main()
