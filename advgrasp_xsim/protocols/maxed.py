"""MaxED: the maximal external disturbance (N) a grasp resists while holding 1 kg at 50 N per finger.

A disturbance is a force of magnitude f along one of 50 Fibonacci-sphere directions, applied at the CoM for
8 ms during the hold; after settling, the slip test is made from just before the pulse. Starting at 1 N,
f grows by 1 N and is incremented only while no direction slips; the answer is the last f at which every
direction held.

Paper: every (f, direction) is a fresh trial (close, lift, hold, pulse, settle), directions in index order.
Fast: one settled hold is simulated and snapshotted; each disturbance restores it and simulates only the
pulse and settling. The force is bracketed and bisected on the same 1 N grid, and at each level the
directions are tried worst first (largest slip measure seen so far), so a failing level usually costs one
trial. Both answer the same question; with exact restore they agree wherever slip is monotone in f.
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.backends.base import Backend, Disturbance, Snapshot, TrialResult
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.protocols.result import Ledger, LevelRecord, Progress, ProtocolResult, from_sweep
from advgrasp_xsim.protocols.slip import severity
from advgrasp_xsim.protocols.sweep import Mode, Outcome, grid_last, grid_value, search
from advgrasp_xsim.protocols.trial import run_disturbance, run_trial, settled_hold

START_N = 1.0
STEP_N = 1.0
CAP_N = 1000.0
N_DIRECTIONS = 50
MASS_KG = 1.0
GRIP_N = 50.0


def max_external_disturbance(backend: Backend, mode: Mode = "fast", mass_kg: float = MASS_KG,
                             grip_force_n: float = GRIP_N, start_n: float = START_N, step_n: float = STEP_N,
                             cap_n: float = CAP_N, n_directions: int = N_DIRECTIONS,
                             progress: Progress | None = None) -> ProtocolResult:
    """MaxED on a set-up backend."""
    ledger = Ledger(progress)
    dirs = fibonacci_sphere(n_directions)
    last = grid_last(start_n, step_n, cap_n)
    levels: list[LevelRecord] = []
    fixed = {"mass_kg": mass_kg, "grip_force_n": grip_force_n, "directions": float(n_directions)}
    pulse_s = backend.config.pulse_s

    def value(k: int) -> float:
        return grid_value(start_n, step_n, k)

    snap: Snapshot | None = None
    if mode == "fast":
        base, snap = settled_hold(backend, grip_force_n, mass_kg)
    else:
        base = run_trial(backend, grip_force_n, mass_kg)
    ledger.add(base, "MaxED: undisturbed hold")
    extra = {"hold_displacement_m": base.displacement_m, "hold_rotation_deg": base.rotation_deg,
             "pulse_s": pulse_s}
    if not base.held:
        note = (f"MaxED undefined: the grasp does not hold {mass_kg:g} kg at {grip_force_n:g} N without a disturbance"
                if base.valid else None)
        return from_sweep(backend, "maxed", mode, "N", -1 if base.valid else None, False, value, last, start_n,
                          step_n, ledger, levels, "<", fixed, base.invalid_reasons, note, extra)

    sev = np.zeros(n_directions)
    disp = np.zeros(n_directions)
    rot = np.zeros(n_directions)
    order = list(range(n_directions))

    def disturb(f: float, i: int) -> TrialResult:
        d = Disturbance(force_n=tuple(float(x) for x in f * dirs[i]), duration_s=pulse_s)
        if snap is not None:
            return run_disturbance(backend, snap, d)
        return run_trial(backend, grip_force_n, mass_kg, d)

    def test(k: int) -> Outcome:
        nonlocal order
        f = value(k)
        tried = 0
        seq = order if mode == "fast" else range(n_directions)
        for i in seq:
            r = ledger.add(disturb(f, i), f"MaxED {f:g} N, direction {i}")
            tried += 1
            sev[i] = severity(r.displacement_m, r.rotation_deg, backend.config)
            if r.valid:
                disp[i], rot[i] = r.displacement_m, r.rotation_deg
            if r.outcome != "held":
                levels.append(LevelRecord(value=f, outcome=r.outcome, trials=tried, displacement_m=r.displacement_m,
                                          rotation_deg=r.rotation_deg, direction=dirs[i].tolist(),
                                          invalid_reasons=r.invalid_reasons))
                order = sorted(range(n_directions), key=lambda j: (-sev[j], j))
                return r.outcome  # type: ignore[return-value]
        worst = int(np.argmax(sev))  # every direction was tried at this level: report the closest to slipping
        levels.append(LevelRecord(value=f, outcome="held", trials=tried, direction=dirs[worst].tolist(),
                                  displacement_m=float(disp[worst]), rotation_deg=float(rot[worst])))
        order = sorted(range(n_directions), key=lambda j: (-sev[j], j))
        return "held"

    out = search(test, last, mode)
    reasons = [x for lv in levels for x in lv.invalid_reasons]
    return from_sweep(backend, "maxed", mode, "N", out.index, out.capped, value, last, start_n, step_n, ledger,
                      levels, "<", fixed, reasons, extra=extra)
