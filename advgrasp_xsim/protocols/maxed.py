"""MaxED: the maximal external disturbance (N) a grasp resists while holding 1 kg at 50 N per finger.

A disturbance is a force of magnitude f along one of 50 Fibonacci-sphere directions, applied at the CoM for
8 ms during the hold; after settling, the slip test is made from just before the pulse. Starting at 1 N,
f grows by 1 N and is incremented only while no direction slips; the answer is the last f at which every
direction held.

Paper: every (f, direction) is a fresh trial (close, lift, hold, pulse, settle), directions in index order.
Fast: one settled hold is simulated and snapshotted; each disturbance runs detached from it
(`Backend.run_detached`: restored, or on a forked copy where restoring would re-simulate) and simulates only
the pulse and settling. Where slip is monotone in f, MaxED is (the smallest per-direction slip threshold) - 1 N,
so fast mode searches per direction: the statically weakest direction (analytic bound,
`metrics.lift.max_disturbance`) has its threshold searched on the 1 N grid first; every other direction
(plain: statically weakest first; guided: the one nearest where the thresholds found so far point lowest) is
then tried once at the current answer, and only one that slips there is searched below it. The default (`guided`)
searches a direction's threshold with the trials' severities (`protocols.guided`: how close each came to
slipping locates the threshold) from 32 N up; `per_direction` brackets (1, 2, 4, ... N) and bisects. That costs
the search of one direction (guided: about 6-11 trials, plain: about 2 log2(MaxED)) + (n - 1) + k lowering
searches (guided: about 2-13 trials each, plain: 2-12) instead of about 50 trials per held level. The earlier fast
search (`levelwise`: bracket-and-bisect over force levels, every direction tried at each held level, worst
first) is kept as the reference the regression tests compare with. All answer the same question; with exact
restore they agree wherever slip is monotone in f.
"""

from __future__ import annotations

from typing import Any, Literal
from collections.abc import Callable

import numpy as np

from advgrasp_xsim.backends.base import Backend, Disturbance, Snapshot, TrialResult
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.protocols.guided import guided_search, severity_exponent
from advgrasp_xsim.protocols.result import Ledger, LevelRecord, Progress, ProtocolResult, from_sweep
from advgrasp_xsim.protocols.slip import severity
from advgrasp_xsim.protocols.sweep import (Mode, Outcome, Probe, SweepOutcome, bracket_below, fast_search, grid_last,
                                          grid_value, search)
from advgrasp_xsim.protocols.trial import run_disturbance, run_trial, settled_hold

START_N = 1.0
STEP_N = 1.0
CAP_N = 1000.0
N_DIRECTIONS = 50
MASS_KG = 1.0
GRIP_N = 50.0
#: the guided search's first force (N): below most grasps' MaxED (40-270 N in the quick run), so it doubles up
#: from here; a lower MaxED is found by stepping down
GUIDED_START_N = 32.0

#: fast-mode search strategies: the severity-guided per-direction search (default), the plain per-direction
#: search it refines, and the former level-by-level search
Algorithm = Literal["guided", "per_direction", "levelwise"]
ALGORITHMS: tuple[str, ...] = ("guided", "per_direction", "levelwise")


def static_bounds(backend: Backend, dirs: np.ndarray, mass_kg: float, grip_force_n: float) -> np.ndarray | None:
    """Per direction, the analytic static disturbance bound at the CoM (N); None when the grasp's contacts
    cannot be resolved on this backend's object (then the search falls back to index order)."""
    from advgrasp_xsim.contacts import resolve_contacts
    from advgrasp_xsim.metrics.lift import max_disturbance

    grasp = getattr(backend, "grasp", None)
    obj, cm = backend.obj, backend.contact_model
    if grasp is None or obj is None or cm is None:
        return None
    try:
        c = resolve_contacts(obj.mesh, grasp)
        bounds = max_disturbance(c.points, c.normals, obj.com, mass_kg, backend.gravity_vector, cm.mu, cm.gamma,
                                 grip_force_n, dirs)
    except Exception:  # noqa: BLE001 - only a search heuristic: any failure falls back to index order
        return None
    return np.where(np.isfinite(bounds), bounds, -1e18)


def max_external_disturbance(backend: Backend, mode: Mode = "fast", mass_kg: float = MASS_KG,
                             grip_force_n: float = GRIP_N, start_n: float = START_N, step_n: float = STEP_N,
                             cap_n: float = CAP_N, n_directions: int = N_DIRECTIONS,
                             progress: Progress | None = None,
                             algorithm: Algorithm = "guided") -> ProtocolResult:
    """MaxED on a set-up backend; `algorithm` chooses the fast-mode search (paper mode ignores it)."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown MaxED algorithm {algorithm!r}")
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
    extra: dict[str, Any] = {"hold_displacement_m": base.displacement_m, "hold_rotation_deg": base.rotation_deg,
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
            return run_disturbance(backend, snap, d, detached=True)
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

    if mode == "fast" and algorithm != "levelwise":
        bounds = static_bounds(backend, dirs, mass_kg, grip_force_n)
        order = (list(range(n_directions)) if bounds is None  # else statically weakest first
                 else [int(i) for i in np.lexsort((np.arange(n_directions), bounds))])
        guide = None
        if algorithm == "guided":
            def guide(r: TrialResult) -> float:
                return severity(r.displacement_m, r.rotation_deg, backend.config)
        start = min(last, max(0, round((GUIDED_START_N - start_n) / step_n)))
        out = _per_direction(disturb, order, last, value, ledger, levels, dirs, guide, start, -start_n / step_n)
    else:
        out = search(test, last, mode)
    extra["algorithm"] = algorithm if mode == "fast" else "paper"
    reasons = [x for lv in levels for x in lv.invalid_reasons]
    return from_sweep(backend, "maxed", mode, "N", out.index, out.capped, value, last, start_n, step_n, ledger,
                      levels, "<", fixed, reasons, extra=extra)


def _per_direction(disturb, order: list[int], last: int, value, ledger: Ledger, levels: list[LevelRecord],
                   dirs: np.ndarray, guide: Callable[[TrialResult], float] | None = None,
                   start: int = 0, origin: float = -1.0) -> SweepOutcome:
    """The per-direction search: `m` is the lowest grid index known to slip in some direction (last + 1 while
    none has); the answer is m - 1. A direction is first tried at m - 1; only if it slips there is its own
    threshold searched below m - 1. With `guide` (a trial's severity) each search is `guided_search` (the first
    from index `start`; `origin`: the grid index of zero force); without, bracket-and-bisect (the first from 0,
    the others bracketing down from m - 1)."""
    out = SweepOutcome(index=None)
    seen: dict[int, dict[int, float]] = {i: {} for i in order}  # per direction: grid index -> severity
    exponent: float | None = None  # of severity against force near the last searched direction's threshold

    def trial(i: int, k: int) -> tuple[Outcome, float]:
        f = value(k)
        r = ledger.add(disturb(f, i), f"MaxED {f:g} N, direction {i}")
        levels.append(LevelRecord(value=f, outcome=r.outcome, trials=1, displacement_m=r.displacement_m,
                                  rotation_deg=r.rotation_deg, direction=dirs[i].tolist(),
                                  invalid_reasons=r.invalid_reasons))
        out.tested[k] = "slipped" if out.tested.get(k) == "slipped" else r.outcome  # type: ignore[assignment]
        if r.outcome == "invalid":
            out.invalid_at = k
        return r.outcome, (guide(r) if guide is not None and r.valid else float("inf"))  # type: ignore[return-value]

    def probe_direction(i: int) -> Probe:
        def probe(k: int) -> Outcome | None:
            o, _ = trial(i, k)
            return None if o == "invalid" else o
        return probe

    def severity_probe(i: int) -> Callable[[int], tuple[Outcome, float] | None]:
        def probe(k: int) -> tuple[Outcome, float] | None:
            o, sev = trial(i, k)
            return None if o == "invalid" else (o, sev)
        return probe

    def search(i: int, hi: int | None) -> tuple[int, int | None] | None:
        """Direction i's neighbours (held, slipped) below `hi` (None: anywhere on the grid)."""
        nonlocal exponent
        if guide is None:
            if hi is not None:
                return bracket_below(probe_direction(i), -1, hi)
            sub = fast_search(lambda k: trial(i, k)[0], last)
            return None if sub.index is None else (sub.index, None if sub.capped else sub.index + 1)
        found = guided_search(severity_probe(i), -1, hi, last, start, seen[i], origin, exponent)
        if found is not None:
            exponent = severity_exponent(seen[i], origin) or exponent
        return found

    first = order[0]
    found = search(first, None)
    if found is None:
        return out
    m = last + 1 if found[1] is None else found[1]
    rest = list(order[1:])
    thresholds = [] if found[1] is None else [(first, found[1])]  # (direction, its lowest slipped index)
    while rest:
        if m == 0:
            break  # some direction already slips at the start: nothing lower to find
        if guide is None:
            i = rest.pop(0)
        else:  # the untested direction nearest where the thresholds found so far point lowest
            i = rest.pop(int(np.argmax(dirs[rest] @ _toward_minimum(dirs, thresholds, first))))
        o, seen[i][m - 1] = trial(i, m - 1)
        if o == "invalid":
            return out
        if o == "held":
            continue
        found = search(i, m - 1)  # slipped at m - 1: the highest held index below it
        if found is None:
            return out
        assert found[1] is not None  # a search below a slipped index ends next to one
        m = found[1]
        thresholds.append((i, m))
    out.index = m - 1
    out.capped = m == last + 1
    return out


def _toward_minimum(dirs: np.ndarray, thresholds: list[tuple[int, int]], first: int) -> np.ndarray:
    """Where on the sphere the thresholds found so far point lowest (slip thresholds vary smoothly over the
    sphere): the minimiser -b of the least-norm linear fit t = a + b . d once two are known, else the weakest
    direction itself (the first direction while none has slipped)."""
    if not thresholds:
        return dirs[first]
    weakest = min(thresholds, key=lambda x: x[1])[0]
    if len(thresholds) < 2:
        return dirs[weakest]
    d = dirs[[j for j, _ in thresholds]]
    t = np.array([float(k) for _, k in thresholds])
    coef = np.linalg.lstsq(np.hstack([np.ones((len(t), 1)), d]), t, rcond=None)[0]
    b = coef[1:]
    n = float(np.linalg.norm(b))
    return dirs[weakest] if n == 0 else -b / n
