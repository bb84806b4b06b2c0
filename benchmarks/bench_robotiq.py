"""The articulated Robotiq hand against the parametric fingertips: speed per engine, and the quick-subset table.

Speed: the conformance box (builtin:box, 0.06 x 0.10 x 0.06 m, 1 kg, mu 0.6, gamma 0.3 m) held with pads at
50 N per finger: one trial (close, lift 0.1 m, hold) `--repeats` times per engine and hand, simulated steps per
wall second and seconds per trial (best of the repeats; the set-up is timed apart).

Table (`--store`): a bench store holding both hands' measurements (run `bench run` once with each
`--gripper-model` on the same store; the measurement keys differ), compared by `advgrasp_xsim.reports.hands`.

    nice -n 10 python benchmarks/bench_robotiq.py --speed --json
    python benchmarks/bench_robotiq.py --store /work/r15/RUN.sqlite --markdown /tmp/hands.md --json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from advgrasp_xsim.backends.registry import available_engines, get_backend, is_installed  # noqa: E402
from advgrasp_xsim.errors import UserError  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols.trial import run_trial  # noqa: E402


def speed(engine: str, hand: str, repeats: int) -> dict[str, Any]:
    obj = load_object(ObjectSpec(source="builtin:box"))
    grasp = default_grasp(obj)
    t0 = time.perf_counter()
    b = get_backend(engine, gripper_model=hand)
    with b:
        b.setup(obj, grasp, ContactModel(), "pad")
        setup_s = time.perf_counter() - t0
        best = None
        outcome = None
        for _ in range(repeats):
            r = run_trial(b, 50.0, 1.0)
            steps = r.sim_seconds / b.dt
            if best is None or r.wall_seconds < best[1]:
                best = (steps, r.wall_seconds)
            outcome = r.outcome
    assert best is not None
    return {"engine": engine, "hand": hand, "version": b.version, "dt_s": b.dt, "setup_s": setup_s,
            "steps": best[0], "trial_s": best[1], "steps_per_s": best[0] / best[1], "outcome": outcome}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", action="store_true", help="time one box trial per engine and hand")
    ap.add_argument("--engines", default=",".join(available_engines()))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--store", type=Path, help="bench store with both hands' measurements")
    ap.add_argument("--markdown", type=Path, help="write the comparison tables here")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args()
    out: dict[str, Any] = {}
    if a.speed:
        rows = []
        for e in a.engines.split(","):
            if not is_installed(e):
                rows.append({"engine": e, "error": "not installed"})
                continue
            for hand in ("parametric", "robotiq"):
                try:
                    rows.append(speed(e, hand, a.repeats))
                except UserError as err:
                    rows.append({"engine": e, "hand": hand, "error": str(err)})
        out["speed"] = rows
        if not a.json:
            for r in rows:
                print(r)
    if a.store is not None:
        from advgrasp_xsim.reports.hands import compare_hands, markdown
        from advgrasp_xsim.runner.store import load_benchmark_data

        res = compare_hands(load_benchmark_data(a.store))
        text = markdown(res)
        if a.markdown is not None:
            a.markdown.write_text(text)
        out["hands"] = res
        if not a.json:
            print(text)
    if a.json:
        print(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
