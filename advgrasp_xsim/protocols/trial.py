"""One grasp trial, written once for every engine: close, gravity on, lift and hold, optional pulse.

`run_trial` is the fresh, honest trial (the backend is reset first). `settled_hold` runs the same trial up
to the end of the hold and returns a snapshot there, and `run_disturbance` resumes from such a snapshot:
many disturbances then share one settled hold, which is what makes the fast MaxED mode cheap. Because
snapshot/restore is exact, a disturbance from the snapshot gives the same result as a fresh trial (detached
or not).
"""

from __future__ import annotations

import time

import numpy as np

from advgrasp_xsim.backends.base import Backend, Disturbance, Pose, Snapshot, TrialResult
from advgrasp_xsim.protocols.slip import is_slip, slip_measure


def _result(backend: Backend, ref: Pose | None, grip_force_n: float, mass_kg: float, t0_sim: float,
            t0_wall: float, disturbance: Disturbance | None = None, pulse_s: float | None = None,
            closing: list[float] | None = None) -> TrialResult:
    assert backend.obj is not None
    reasons = backend.health()
    if reasons or ref is None:
        d = r = None
        slipped = None
        if ref is None and not reasons:  # pragma: no cover - every path sets a reference or a reason
            reasons = ["the trial never reached its reference pose"]
    else:
        d, r = slip_measure(ref, backend.object_pose_in_hand(), backend.obj.com)
        slipped = backend.released or is_slip(d, r, backend.config)
    return TrialResult(
        grip_force_n=grip_force_n, mass_kg=mass_kg, disturbance=disturbance, pulse_s=pulse_s,
        displacement_m=d, rotation_deg=r, slipped=slipped, valid=not reasons, invalid_reasons=reasons,
        released=backend.released, closing_forces_n=closing or [],
        sim_seconds=backend.sim_time_s - t0_sim, wall_seconds=time.perf_counter() - t0_wall,
    )


def _close_lift_hold(backend: Backend, grip_force_n: float, mass_kg: float) -> tuple[Pose | None, list[float]]:
    backend.reset()
    start = backend.object_pose_in_hand()
    backend.set_mass(mass_kg)
    backend.set_gravity(False)
    backend.close_fingers(grip_force_n)
    if backend.released:  # squeezed out while closing: judged from the start pose, a slip
        return start, []
    if backend.stopped:
        return None, []
    ref = backend.mark_reference()
    closing = [c.normal_force_n for c in backend.finger_contacts()]
    backend.set_gravity(True)
    backend.lift_and_hold()
    return ref, closing


def _pulse_and_settle(backend: Backend, disturbance: Disturbance) -> tuple[Pose | None, float | None]:
    if backend.stopped:
        return None, None
    ref = backend.mark_reference()
    pulse_s = backend.apply_pulse(np.asarray(disturbance.force_n, dtype=float), disturbance.duration_s)
    backend.settle()
    return ref, pulse_s


def run_trial(backend: Backend, grip_force_n: float, mass_kg: float,
              disturbance: Disturbance | None = None) -> TrialResult:
    """A fresh trial; slip is judged from the end of closing to the end of the hold, or, with a
    disturbance, from just before the pulse to the end of the settling."""
    t_wall = time.perf_counter()
    ref, closing = _close_lift_hold(backend, grip_force_n, mass_kg)
    if disturbance is None or ref is None:
        return _result(backend, ref, grip_force_n, mass_kg, 0.0, t_wall, disturbance, None, closing)
    hold = _result(backend, ref, grip_force_n, mass_kg, 0.0, t_wall)
    if not hold.valid:
        return hold.model_copy(update={"disturbance": disturbance, "closing_forces_n": closing})
    ref2, pulse_s = _pulse_and_settle(backend, disturbance)
    return _result(backend, ref2, grip_force_n, mass_kg, 0.0, t_wall, disturbance, pulse_s, closing)


def settled_hold(backend: Backend, grip_force_n: float, mass_kg: float) -> tuple[TrialResult, Snapshot | None]:
    """The undisturbed trial, plus a snapshot at the end of its hold (None when it went bad or fell)."""
    t_wall = time.perf_counter()
    ref, closing = _close_lift_hold(backend, grip_force_n, mass_kg)
    res = _result(backend, ref, grip_force_n, mass_kg, 0.0, t_wall, closing=closing)
    snap = backend.snapshot() if res.valid and not backend.stopped else None
    return res, snap


def run_disturbance(backend: Backend, snap: Snapshot, disturbance: Disturbance,
                    detached: bool = False) -> TrialResult:
    """A pulse and settling resumed from a settled-hold snapshot; `sim_seconds` counts only what was simulated.
    `detached`: the backend may run it on a throwaway copy and stay at the snapshot (`Backend.run_detached`)."""
    t_wall = time.perf_counter()

    def pulse() -> TrialResult:
        t0 = backend.sim_time_s
        ref, pulse_s = _pulse_and_settle(backend, disturbance)
        return _result(backend, ref, backend.grip_force_n, backend.mass_kg, t0, t_wall, disturbance, pulse_s)

    if not detached:
        backend.restore(snap)
        return pulse()
    r = backend.run_detached(snap, pulse)
    return r.model_copy(update={"wall_seconds": time.perf_counter() - t_wall})
