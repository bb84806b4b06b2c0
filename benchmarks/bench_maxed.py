"""Benchmark: MaxED fast mode (the severity-guided search) vs the plain per-direction and the former level-wise
searches (and paper where cheap).

Per engine and case: value, trials, simulated, wall and CPU seconds (forked runs included) of the default fast
mode (`fast`, algorithm `guided`), with `--plain` of `per_direction` (the plain per-direction search it refines)
and, unless `--no-levelwise`, of `levelwise` (the earlier fast mode), 50 directions, 1 kg at 50 N. `--paper`
adds a reduced paper-mode check per engine (8 directions, 20 N grip: few enough levels for the full
sweep), against fast mode on the same settings. Cases: the conformance cases (box with point tips, cylinder
three-finger with pads), the mustard bottle's default grasp, and with `--suite FILE` the rank-1 grasp of
each family on the quick run's objects. Run from the repository root:

    python benchmarks/bench_maxed.py --paper --suite SUITE.json --json > out/bench_maxed.json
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

from advgrasp_xsim.backends.forked import cpu_seconds
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols.maxed import max_external_disturbance

OBJECTS = os.environ.get("ADVGRASP_OBJECTS", str(Path(__file__).resolve().parents[2] / "shared" / "objects"))


def cases(suite_file: str | None) -> list[tuple[str, str, object, str]]:
    """(label, source, grasp, fingertip)"""
    out = []
    for source, gripper, tip in [("builtin:box", "two_finger", "point"), ("builtin:cylinder", "three_finger", "pad"),
                                 ("objects:mustard_bottle", "two_finger", "pad")]:
        obj = load_object(source, OBJECTS)
        out.append((f"{source} {gripper} default {tip}", source, default_grasp(obj, gripper), tip))
    if suite_file:
        from advgrasp_xsim.runner.run import QUICK_OBJECTS
        from advgrasp_xsim.suite.model import load_suite

        suite = load_suite(suite_file)
        for name in QUICK_OBJECTS:
            o = suite.object(name)
            for g in o.grasps:
                if g.rank == 1:
                    out.append((f"suite {name} {g.family}#1 pad", o.source, g.grasp, "pad"))
    return out


def measure(engine: str, source: str, grasp, tip: str, **kw) -> dict:
    obj = load_object(source, OBJECTS)
    with get_backend(engine) as b:
        b.setup(obj, grasp, ContactModel(), tip)
        t = cpu_seconds()
        r = max_external_disturbance(b, **kw)
        cpu = cpu_seconds() - t  # forked disturbances (SAPIEN) included
    return {"algorithm": r.extra.get("algorithm"), "value": r.value, "display": r.display, "status": r.status,
            "trials": r.trials,
            "sim_seconds": round(r.sim_seconds, 2), "wall_seconds": round(r.wall_seconds, 2),
            "cpu_seconds": round(cpu, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", default="pybullet,mujoco,sapien")
    ap.add_argument("--suite", default=None, help="suite file: add the quick objects' rank-1 grasps")
    ap.add_argument("--no-levelwise", action="store_true", help="skip the (expensive) level-wise reference")
    ap.add_argument("--plain", action="store_true", help="add the plain per-direction search")
    ap.add_argument("--paper", action="store_true", help="add the reduced paper-mode agreement check")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    engines = [e for e in a.engines.split(",") if is_installed(e)]
    rows = []
    t0 = time.perf_counter()
    for label, source, grasp, tip in cases(a.suite):
        for e in engines:
            row = {"case": label, "engine": e, "fast": measure(e, source, grasp, tip, mode="fast")}
            for name, on in (("per_direction", a.plain), ("levelwise", not a.no_levelwise)):
                if on:
                    row[name] = measure(e, source, grasp, tip, mode="fast", algorithm=name)
                    row[f"same_value_{name}"] = (row[name]["value"] == row["fast"]["value"]
                                                 and row[name]["status"] == row["fast"]["status"])
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    paper = []
    if a.paper:
        obj = load_object("builtin:box")
        for e in engines:
            kw = {"n_directions": 8, "grip_force_n": 20.0}
            p = measure(e, "builtin:box", default_grasp(obj), "point", mode="paper", **kw)
            f = measure(e, "builtin:box", default_grasp(obj), "point", mode="fast", **kw)
            paper.append({"case": "builtin:box point, 8 directions, 20 N", "engine": e, "paper": p, "fast": f,
                          "within_1_n": p["value"] is not None and f["value"] is not None
                          and abs(p["value"] - f["value"]) <= 1.0})
            print(json.dumps(paper[-1]), file=sys.stderr, flush=True)
    summary = {}
    for e in engines:
        mine = [r["fast"] for r in rows if r["engine"] == e]
        summary[e] = {"measurements": len(mine), "max_trials": max(m["trials"] for m in mine),
                      "median_trials": statistics.median(m["trials"] for m in mine),
                      "median_cpu_seconds": round(statistics.median(m["cpu_seconds"] for m in mine), 2),
                      "mean_cpu_seconds": round(statistics.mean(m["cpu_seconds"] for m in mine), 2)}
    out = {"python": platform.python_version(), "load_average": os.getloadavg(), "rows": rows, "paper": paper,
           "summary": summary, "total_wall_seconds": round(time.perf_counter() - t0, 1)}
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        for r in rows:
            lw = r.get("levelwise", {})
            print(f"{r['case']:<50} {r['engine']:<9} {r['fast']['display']:<12} "
                  f"{r['fast']['trials']:>4} trials  (levelwise {lw.get('display')} {lw.get('trials')})")


if __name__ == "__main__":
    main()
