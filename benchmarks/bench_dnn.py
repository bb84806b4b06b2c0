"""Speed of the classifier path: the depth-camera cloud of a grasp, and scoring a batch with PointNetGPD.

Per object: `--grasps` candidates from the suite's Dex-Net sampler, then
- `cloud`: camera render (culled caster) + crop, per grasp;
- `cloud_trimesh`: the same render with trimesh's rtree caster, per grasp (the alternative not taken);
- `score`: `score_grasps(..., "pointnetgpd")` for the whole batch (clouds + resampling + one forward pass).
Times are wall (`seconds`) and process CPU (`cpu_seconds`), one torch thread.
`--train-steps K` adds the cost of K training steps (a batch of 32 clouds of 750 points, forward, backward,
Adam), per setting: torch threads 1 or 2, bfloat16 autocast on or off, glibc keeping freed memory or not
(each setting in a fresh process: the allocator setting cannot be undone); user and kernel CPU apart.

Run:  python benchmarks/bench_dnn.py --json [--train-steps 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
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


def train_steps(steps: int, threads: int, bf16: bool, keep_memory: bool) -> dict:
    """Wall, user and kernel CPU seconds per training step in this process (run it in a fresh one)."""
    import torch
    import torch.nn.functional as F

    from advgrasp_xsim.dnn.model import PointNetGPD
    from advgrasp_xsim.dnn.train import keep_freed_memory, seed_torch

    seed_torch(0, threads)
    if keep_memory:
        keep_freed_memory()
    model = PointNetGPD()
    opt = torch.optim.Adam(model.parameters())
    x, y = torch.randn(32, 750, 3) * 0.02, torch.randint(0, 2, (32,))

    def step() -> None:
        opt.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            logits = model(x)
        F.cross_entropy(logits.float(), y).backward()
        opt.step()

    step()  # warm-up
    t, r0 = time.perf_counter(), os.times()
    for _ in range(steps):
        step()
    r1 = os.times()
    return {"threads": threads, "bf16": bf16, "keep_freed_memory": keep_memory, "steps": steps,
            "wall_s_per_step": (time.perf_counter() - t) / steps, "user_s_per_step": (r1.user - r0.user) / steps,
            "sys_s_per_step": (r1.system - r0.system) / steps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=20)
    ap.add_argument("--train-steps", type=int, default=0)
    ap.add_argument("--one-setting", help=argparse.SUPPRESS)  # "threads,bf16,keep": child process mode
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.one_setting:
        t, b, k = args.one_setting.split(",")
        print(json.dumps(train_steps(args.train_steps, int(t), b == "1", k == "1")))
        return
    steps = []
    for setting in ("1,0,0", "1,1,0", "1,1,1", "2,1,1") if args.train_steps else ():
        r = subprocess.run([sys.executable, __file__, "--train-steps", str(args.train_steps), "--one-setting",
                            setting], capture_output=True, text=True, check=True)
        steps.append(json.loads(r.stdout))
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
    out = {"python": platform.python_version(), "machine": platform.machine(), "load_average": os.getloadavg(),
           "rows": rows, "train_steps": steps}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for r in rows:
            print(f"{r['object']:24s} {r['faces']:5d} faces  cloud {r['cloud_cpu_ms_per_grasp']:.1f} ms CPU "
                  f"(trimesh {r['cloud_trimesh_cpu_ms_per_grasp']:.1f})  "
                  f"score {r['score_cpu_ms_per_grasp']:.1f} ms CPU")
        for s in steps:
            print(f"train step: threads {s['threads']} bf16 {s['bf16']:d} keep-memory {s['keep_freed_memory']:d}  "
                  f"wall {s['wall_s_per_step']:.2f} s  user {s['user_s_per_step']:.2f} s  "
                  f"sys {s['sys_s_per_step']:.2f} s")


if __name__ == "__main__":
    main()
