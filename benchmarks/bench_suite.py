"""Suite build time: `suite build` on some objects, wall and CPU seconds (the parent plus its worker processes).

Run:  python benchmarks/bench_suite.py --objects-dir ../shared/objects --workers 2 --json
      python benchmarks/bench_suite.py --objects-dir ../shared/objects --objects mustard_bottle,banana --json
The suite is written to a temporary file (or `--out`). Progress lines go to stderr.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--objects-dir", required=True)
    ap.add_argument("--objects", default=None, help="comma-separated names (default: all of the manifest)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = Path(a.out) if a.out else Path(tempfile.mkdtemp()) / "suite.json"
    cmd = [sys.executable, "-m", "advgrasp_xsim.cli", "suite", "build", "--objects-dir", a.objects_dir,
           "--out", str(out), "--seed", str(a.seed), "--workers", str(a.workers)]
    if a.objects:
        cmd += ["--objects", a.objects]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=_REPO, stderr=sys.stderr, stdout=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(r.returncode)
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    suite = json.loads(out.read_text())
    kept = {f: sum(1 for o in suite["objects"] for g in o["grasps"] if g["family"] == f)
            for f in ("dexnet", "graspnet", "gendex")}
    trials = sum(c.get("trials", 0) for o in suite["objects"] for c in o["candidates"].values())
    res = {"objects": len(suite["objects"]), "workers": a.workers, "wall_s": round(wall, 1),
           "cpu_s": round(ru.ru_utime + ru.ru_stime, 1), "kept": kept, "pybullet_filter_trials": trials,
           "shortfalls": sum(len(o["shortfalls"]) for o in suite["objects"]),
           "python": platform.python_version(), "command": " ".join(cmd[1:])}
    print(json.dumps(res, indent=2) if a.json else res)


if __name__ == "__main__":
    main()
