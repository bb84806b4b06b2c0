"""Cost of the pad-aware objective against the paper's point objective: the same attack, full schedule, one core.

Cases: the scanned mustard bottle (4,000 faces; a 5,120-face superquadric when the objects are absent), ALC and
AdvGrasp, default settings (2 % budget, seed 0), `--fingertip point` and `--fingertip pad` (mean over the
nominal and 4 perturbed poses). Prints one JSON object with `--json`; the figure is the CPU-time ratio.

    python benchmarks/bench_attack_fingertip.py --json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from advgrasp_xsim.attack.run import AttackParams, run_attack  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402

TARGET_RATIO = 3.0


def _source() -> tuple[str, Path | None]:
    d = os.environ.get("ADVGRASP_OBJECTS")
    for p in ([Path(d)] if d else []) + [REPO.parent / "shared" / "objects", REPO.parent.parent / "shared" / "objects"]:
        if (p / "MANIFEST.json").is_file():
            return "objects:mustard_bottle", p
    return "builtin:superquadric", None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alpha", type=float, default=0.98, help="cooling rate (0.98: the paper's 912 proposals a cycle)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    source, root = _source()
    obj = load_object(source, root)
    grasp = default_grasp(obj)
    cases = []
    for method in ("alc", "advgrasp"):
        cpu = {}
        for tip in ("point", "pad"):
            t = time.process_time()
            res, _ = run_attack(obj, grasp, AttackParams(method=method, fingertip=tip, alpha=a.alpha))
            cpu[tip] = time.process_time() - t
            cases.append({"object": source, "method": method, "fingertip": tip, "cpu_seconds": round(cpu[tip], 2),
                          "evaluations": res.evaluations,
                          "cpu_ms_per_evaluation": round(1000 * cpu[tip] / res.evaluations, 3),
                          "lc": [round(res.lc_before, 4), round(res.lc_after, 4)],
                          "gs": [round(res.gs_before, 6), round(res.gs_after, 6)],
                          "hausdorff": round(res.hausdorff, 5)})
        cases[-1]["cpu_ratio_pad_over_point"] = round(cpu["pad"] / cpu["point"], 2)
    data = {"cases": cases, "target_ratio": TARGET_RATIO,
            "met": all(c["cpu_ratio_pad_over_point"] <= TARGET_RATIO for c in cases if "cpu_ratio_pad_over_point" in c)}
    if a.json:
        print(json.dumps(data, indent=1))
    else:
        for c in cases:
            print(c)


if __name__ == "__main__":
    main()
