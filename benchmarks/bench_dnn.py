"""Speed of the classifier path: the depth-camera cloud of a grasp, and scoring a batch with PointNetGPD.

Per object: `--grasps` candidates from the suite's Dex-Net sampler, then
- `cloud`: camera render (culled caster) + crop, per grasp;
- `cloud_trimesh`: the same render with trimesh's rtree caster, per grasp (the alternative not taken);
- `score`: `score_grasps(..., "pointnetgpd")` for the whole batch (clouds + resampling + one forward pass).
Times are wall (`seconds`) and process CPU (`cpu_seconds`), one torch thread.

Run:  python benchmarks/bench_dnn.py --json
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(_REPO)]  # this checkout, never an installed copy

import numpy as np  # noqa: E402

from advgrasp_xsim.dnn.api import grasp_cloud, score_grasps  # noqa: E402
from advgrasp_xsim.dnn.camera import grasp_camera, region_corners, render  # noqa: E402
from advgrasp_xsim.dnn.frame import gripper_frame  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.suite.samplers import sample_dexnet  # noqa: E402

OBJECTS = ("builtin:box", "builtin:cylinder", "pybullet_data:teddy")


def _timed(fn, *args):
    """fn(*args), its wall and CPU seconds."""
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - t, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for src in OBJECTS:
        obj = load_object(src)
        grasps = [c.grasp for c in sample_dexnet(obj, np.random.default_rng(0), args.grasps)]
        score_grasps(obj, grasps[:1])  # load the weights outside the timing
        _, w1, c1 = _timed(lambda o, gs: [grasp_cloud(o, g) for g in gs], obj, grasps)

        def trimesh_clouds(obj, grasps) -> None:
            for g in grasps:
                f = gripper_frame(obj, g)
                render(obj.mesh, grasp_camera(f), np.random.default_rng(0), roi=region_corners(f), caster="trimesh")

        _, w2, c2 = _timed(trimesh_clouds, obj, grasps)
        scores, w3, c3 = _timed(score_grasps, obj, grasps)
        n = len(grasps)
        rows.append({"object": src, "faces": int(len(obj.mesh.faces)), "grasps": n,
                     "cloud_ms_per_grasp": 1e3 * w1 / n, "cloud_cpu_ms_per_grasp": 1e3 * c1 / n,
                     "cloud_trimesh_ms_per_grasp": 1e3 * w2 / n, "cloud_trimesh_cpu_ms_per_grasp": 1e3 * c2 / n,
                     "score_ms_per_grasp": 1e3 * w3 / n, "score_cpu_ms_per_grasp": 1e3 * c3 / n,
                     "mean_p_good": float(np.mean(scores))})
    out = {"python": platform.python_version(), "machine": platform.machine(), "rows": rows}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for r in rows:
            print(f"{r['object']:24s} {r['faces']:5d} faces  cloud {r['cloud_cpu_ms_per_grasp']:.1f} ms CPU "
                  f"(trimesh {r['cloud_trimesh_cpu_ms_per_grasp']:.1f})  "
                  f"score {r['score_cpu_ms_per_grasp']:.1f} ms CPU")


if __name__ == "__main__":
    main()
