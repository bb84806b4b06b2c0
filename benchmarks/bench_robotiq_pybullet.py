"""Benchmark: the articulated Robotiq 2F-85 against the parametric hand in PyBullet, on the conformance box.

Per hand (parametric pads, robotiq) and grasp (two-finger: the default grasp at the box's mid-height, and the
same line 10 mm toward the palm, where only the 2F-85's pads touch; three-finger: two fingers side by side
against one, the 3-Finger's kind of grasp): MinGF and MaxLM (fast mode), and the speed of the
same box trial (50 N, 1 kg, close + lift + hold = 475 steps) repeated `--repeats` times: steps per second of
CPU time and of wall time, with the setup and reset costs. `--figure PATH` also draws the shipped
transmission curve (pad force against driver torque per block width). `--json` prints one JSON object.
Run from the repository root (ADVGRASP_GRIPPERS pointing at the shared gripper models):

    nice -n 10 python benchmarks/bench_robotiq_pybullet.py --json --figure docs/robotiq/images/pybullet_transmission.png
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
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import max_liftable_mass, min_grasp_force, run_trial  # noqa: E402

#: the conformance box's closing line 10 mm toward the palm (tests/robotiq/test_pybullet_hand.py)
TOWARD_PALM = Grasp(gripper="two_finger", contacts=[(0.03, 0.0, 0.01), (-0.03, 0.0, 0.01)],
                    closing=[(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)], approach=(0.0, 0.0, -1.0))


def measure(hand: str, grasp_name: str, grasp: Grasp, repeats: int) -> dict:
    obj = load_object(ObjectSpec(source="builtin:box"))
    cm = ContactModel()
    b = get_backend("pybullet", gripper_model=hand)
    try:
        t_cpu, t_wall = time.process_time(), time.perf_counter()
        b.setup(obj, grasp, cm, "pad")
        setup_cpu, setup_wall = time.process_time() - t_cpu, time.perf_counter() - t_wall
        t_cpu = time.process_time()
        for _ in range(20):
            b.reset()
        reset_cpu = (time.process_time() - t_cpu) / 20
        steps, cpu, wall = 0, 0.0, 0.0
        trial = None
        for _ in range(repeats):
            t_cpu, t_wall = time.process_time(), time.perf_counter()
            trial = run_trial(b, 50.0, 1.0)
            cpu += time.process_time() - t_cpu
            wall += time.perf_counter() - t_wall
            steps += round(trial.sim_seconds / b.dt)
        assert trial is not None
        mingf = min_grasp_force(b, "fast")
        maxlm = max_liftable_mass(b, "fast")
        return {
            "hand": hand, "grasp": grasp_name, "engine_version": b.version,
            "trial_outcome": trial.outcome, "closing_forces_n": trial.closing_forces_n,
            "steps": steps, "cpu_s": cpu, "wall_s": wall, "steps_per_cpu_s": steps / cpu,
            "steps_per_wall_s": steps / wall, "setup_cpu_s": setup_cpu, "setup_wall_s": setup_wall,
            "reset_cpu_s": reset_cpu,
            "mingf_n": mingf.value, "mingf_status": mingf.status, "mingf_trials": mingf.trials,
            "maxlm_kg": maxlm.value, "maxlm_status": maxlm.status, "maxlm_trials": maxlm.trials,
        }
    finally:
        b.close()


def ideal_gain(width_m: float) -> float:
    """Pad force per driver torque of a frictionless ideal linkage (virtual work: tau = 2 F dx/dq), N per N m."""
    from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
    from advgrasp_xsim.backends.robotiq.models import robotiq_model
    from advgrasp_xsim.backends.robotiq.placement import driver_for_separation

    kin = UrdfKinematics(robotiq_model("two_finger"))
    q, h = driver_for_separation(kin, width_m), 1e-5
    a, b = (kin.pad_faces(kin.configure({"finger_joint": q + s})) for s in (-h, h))
    return 1.0 / (2.0 * float((b.centres_m[0] - a.centres_m[0]) @ a.normals[0] / (2 * h)))


def figure(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from advgrasp_xsim.backends.robotiq.calibration import load_transmission

    curve = load_transmission("pybullet", "robotiq_2f85")
    fig, (a, g) = plt.subplots(1, 2, figsize=(10, 4))
    cmds = np.array(curve.commands)
    for w, row in zip(curve.widths_m, curve.pad_force_n):
        a.plot(cmds, [np.nan if f is None else f for f in row], "o-", label=f"{w * 1000:.0f} mm")
    a.set_xlabel("driver torque command (N m at finger_joint)")
    a.set_ylabel("mean pad normal force (N)")
    a.set_title("PyBullet 2F-85: pad force per command")
    a.legend(title="block width", fontsize=8)
    a.grid(alpha=0.3)
    g.plot(np.array(curve.widths_m) * 1000, curve.gain_n_per_unit, "s", label="measured (fit per width)")
    widths = np.linspace(min(curve.widths_m), max(curve.widths_m), 40)
    g.plot(widths * 1000, [ideal_gain(w) for w in widths], "-", label="1 / (2 dx/dq), URDF kinematics")
    g.legend(fontsize=8)
    g.set_xlabel("block width (mm)")
    g.set_ylabel("fitted gain (N per N m)")
    g.set_title("gain over the stroke")
    g.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20, help="box trials timed per hand and grasp")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--figure", type=Path, default=None, help="also draw the transmission curve here (PNG)")
    args = ap.parse_args()
    rows = []
    from advgrasp_xsim.backends.robotiq.placement import side_by_side_three_finger_grasp

    box = load_object(ObjectSpec(source="builtin:box"))
    for grasp_name, grasp in (("toward_palm", TOWARD_PALM), ("default", default_grasp(box)),
                              ("3f_side_by_side", side_by_side_three_finger_grasp(box))):
        for hand in ("parametric", "robotiq"):
            g = grasp
            rows.append(measure(hand, grasp_name, g, args.repeats))
            if not args.json:
                r = rows[-1]
                print(f"{hand:10s} {grasp_name:11s} {r['steps_per_cpu_s']:7.0f} steps/CPU s  MinGF {r['mingf_n']} N  "
                      f"MaxLM {r['maxlm_kg']} kg", file=sys.stderr)
    if args.figure is not None:
        figure(args.figure)
    out = {"machine": platform.platform(), "python": platform.python_version(), "load_average": os.getloadavg(),
           "repeats": args.repeats, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
