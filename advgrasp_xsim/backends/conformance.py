"""The conformance suite of the trial and the protocols, runnable on any `Backend` subclass in one call.

`check_backend(MyBackend)` runs every check below on a new engine (each builds its own backends with
`MyBackend(config=...)`) and returns one `CheckOutcome` per check and parameter set; the package's own tests
(tests/conformance) run the same checks on PyBullet, MuJoCo and SAPIEN.

Reference case: a 1 kg box 0.06 x 0.10 x 0.06 m held across its 6 cm side with point fingertips,
mu 0.6, gamma 0.3 m. Analytic: MinGF = m g / (2 mu) = 8.18 N (the lift's acceleration adds ~6%);
MaxLM = 2 mu 50 N / g = 6.12 kg. Fast mode everywhere, paper mode on the agreement cases only.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from unittest import mock

import numpy as np

from advgrasp_xsim.backends import base as base_mod
from advgrasp_xsim.backends.base import Backend, Disturbance, TrialConfig
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics import evaluate_grasp
from advgrasp_xsim.models import ContactModel, ObjectSpec
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.protocols import (max_external_disturbance, max_liftable_mass, min_grasp_force, run_disturbance,
                                     run_trial, settled_hold)

BOX = "builtin:box"
CM = ContactModel()
BackendClass = type[Backend]


class ConformanceError(AssertionError):
    """A backend broke one of the trial's or the protocols' claims."""


def _check(ok: bool, *what: object) -> None:
    if not ok:
        raise ConformanceError(", ".join(repr(w) for w in what) if what else "check failed")


def _box(com: tuple[float, float, float] | None = None) -> RigidObject:
    return load_object(ObjectSpec(source=BOX, com=com))


def _backend(cls: BackendClass, obj: RigidObject | None = None, fingertip: str = "point",
             config: TrialConfig | None = None) -> Backend:
    obj = obj if obj is not None else _box()
    b = cls(config=config)
    b.setup(obj, default_grasp(_box()), CM, fingertip)  # type: ignore[arg-type]
    return b


def _analytic(obj: RigidObject) -> float:
    f = evaluate_grasp(obj, default_grasp(_box()), CM).min_grip_force_n
    _check(f is not None, "no analytic grip force on the reference box")
    return float(f)  # type: ignore[arg-type]  # checked just above


def _approx(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * abs(b)


# ---- the checks --------------------------------------------------------------------------------------------
def mingf_on_axis_within_10_percent_of_analytic(cls: BackendClass) -> None:
    obj = _box()
    analytic = _analytic(obj)
    _check(_approx(analytic, 9.81 / (2 * 0.6), 1e-3), analytic)
    with _backend(cls, obj) as b:
        r = min_grasp_force(b, "fast")
    _check(r.status == "ok" and bool(r.held_at_start), r.status)
    _check(r.value is not None and abs(r.value - analytic) <= 0.10 * analytic, r.value, analytic)


def mingf_paper_and_fast_agree(cls: BackendClass) -> None:
    with _backend(cls) as b:
        fast = min_grasp_force(b, "fast")
        paper = min_grasp_force(b, "paper")
    _check(paper.status == fast.status == "ok", paper.status, fast.status)
    assert paper.value is not None and fast.value is not None
    _check(abs(paper.value - fast.value) <= paper.resolution + 1e-9, paper.value, fast.value)
    _check(paper.trials >= 10 * fast.trials, paper.trials, fast.trials)  # the benchmark's target


def mingf_rises_with_com_offset_along_the_axis(cls: BackendClass) -> None:
    """CoM moved e along the grasp axis: analytic F = m g (1/2 + e/w) / mu (no motion allowed).

    With the method's criterion (10 degrees) point fingers let the box pivot a few degrees into a wedged
    hold, so MinGF rises with e but less than the no-motion prediction. With a no-motion criterion (1 degree,
    2 mm) the simulated MinGF is the analytic one within 10%.
    """
    values: dict[float, float] = {}
    for e in (0.0, 0.01, 0.02):
        obj = _box((e, 0.0, 0.0))
        with _backend(cls, obj) as b:
            v = min_grasp_force(b, "fast", guess_n=_analytic(obj)).value
        _check(v is not None, e, v)
        values[e] = float(v)  # type: ignore[arg-type]
    _check(values[0.0] <= values[0.01] <= values[0.02], values)
    _check(values[0.02] > values[0.0] + 1.0, values)
    strict = TrialConfig(slip_angle_deg=1.0, slip_distance_m=0.002)
    for e in (0.01, 0.02):
        obj = _box((e, 0.0, 0.0))
        analytic = _analytic(obj)
        _check(_approx(analytic, 9.81 * (0.5 + e / 0.06) / 0.6, 1e-3), e, analytic)
        with _backend(cls, obj, config=strict) as b:
            r = min_grasp_force(b, "fast", guess_n=analytic)
        _check(r.value is not None and abs(r.value - analytic) <= 0.10 * analytic, e, r.value, analytic)


def maxlm_within_10_percent_and_paper_agrees(cls: BackendClass) -> None:
    target = 2 * 0.6 * 50.0 / 9.81
    with _backend(cls) as b:
        fast = max_liftable_mass(b, "fast")
        paper = max_liftable_mass(b, "paper")
    _check(fast.status == "ok", fast.status)
    assert fast.value is not None
    _check(abs(fast.value - target) <= 0.10 * target, fast.value, target)
    _check(paper.value is not None and abs(paper.value - fast.value) <= fast.resolution + 1e-9,
           paper.value, fast.value)


DIRECTIONS = ((0, 0, -1), (0, 1, 0), (1, 0, 0), (0, 0, 1))


def small_disturbance_holds_and_large_one_slips(cls: BackendClass, direction: tuple[float, float, float]) -> None:
    """20 N for 8 ms is far below what 2 mu 50 N of friction can stop; 2000 N is far above."""
    d = np.asarray(direction, dtype=float)
    with _backend(cls) as b:
        hold, snap = settled_hold(b, 50.0, 1.0)
        _check(hold.held and snap is not None, hold)
        assert snap is not None
        small = run_disturbance(b, snap, Disturbance(force_n=tuple(20.0 * d)))
        large = run_disturbance(b, snap, Disturbance(force_n=tuple(2000.0 * d)))
    _check(small.valid and not small.slipped, small)
    _check(large.valid and bool(large.slipped), large)


def snapshot_restore_reproduces_a_trial_exactly(cls: BackendClass) -> None:
    d = Disturbance(force_n=(0.0, 60.0, -120.0))
    with _backend(cls) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        assert snap is not None
        run_disturbance(b, snap, d)
        pose_a = b.object_pose_in_hand()
        b.reset()  # unrelated work in between must not matter
        run_trial(b, 12.0, 2.0)
        try:
            b.restore(snap)  # a snapshot is valid until the next reset, then refused
        except ValueError:
            pass
        else:
            raise ConformanceError("a snapshot taken before the last reset was restored")
    with _backend(cls) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        assert snap is not None
        a2 = run_disturbance(b, snap, d)
        pose_a2 = b.object_pose_in_hand()
        b.restore(snap)
        b.apply_pulse(np.array(d.force_n))
        b.settle()
        pose_b = b.object_pose_in_hand()
        fresh = run_trial(b, 50.0, 1.0, d)
        pose_fresh = b.object_pose_in_hand()
    _check(np.array_equal(pose_a.position, pose_a2.position), pose_a.position, pose_a2.position)
    _check(np.array_equal(pose_a2.position, pose_b.position) and np.array_equal(pose_a2.quaternion, pose_b.quaternion),
           pose_a2, pose_b)
    # the snapshot reproduces the uninterrupted fresh trial exactly: restore loses nothing
    _check(np.array_equal(pose_fresh.position, pose_a2.position), pose_fresh.position, pose_a2.position)
    _check(fresh.displacement_m == a2.displacement_m and fresh.rotation_deg == a2.rotation_deg, fresh, a2)


def deterministic_across_backends(cls: BackendClass) -> None:
    d = Disturbance(force_n=(0.0, 0.0, -150.0))
    results = []
    for _ in range(2):
        with _backend(cls) as b:
            results.append((run_trial(b, 20.0, 1.0), run_trial(b, 50.0, 1.0, d)))
    for r1, r2 in zip(*results):
        _check(r1.displacement_m == r2.displacement_m and r1.rotation_deg == r2.rotation_deg, r1, r2)
        _check(r1.slipped == r2.slipped and r1.sim_seconds == r2.sim_seconds, r1, r2)


def non_finite_simulation_is_invalid_not_a_slip(cls: BackendClass) -> None:
    with _backend(cls) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        assert snap is not None
        r = run_disturbance(b, snap, Disturbance(force_n=(math.nan, 0.0, 0.0)))
    _check(not r.valid and r.slipped is None and r.outcome == "invalid", r)
    _check(any("non-finite" in x for x in r.invalid_reasons), r.invalid_reasons)


def invalid_trial_stops_a_protocol_with_its_reason(cls: BackendClass) -> None:
    """A protocol never counts an invalid run: MaxED with a NaN pulse level reports status invalid."""
    import advgrasp_xsim.protocols.maxed as maxed_mod

    real = maxed_mod.grid_value

    def nan_from_two(s: float, st: float, k: int) -> float:  # from 3 N up, whichever level the search tries
        return math.nan if k >= 2 else real(s, st, k)

    with mock.patch.object(maxed_mod, "grid_value", nan_from_two), _backend(cls) as b:
        r = max_external_disturbance(b, "fast", n_directions=2)
    _check(r.status == "invalid" and r.value is None and bool(r.invalid_reasons), r.status, r.value)


def object_dropped_is_a_slip_and_ends_early(cls: BackendClass) -> None:
    with _backend(cls) as b:
        r = run_trial(b, 2.0, 1.0)
    _check(r.valid and bool(r.slipped) and r.released, r)
    _check(r.sim_seconds < 1.9, r.sim_seconds)  # stopped once the box left the hand


def maxed_paper_and_fast_agree_on_a_small_case(cls: BackendClass) -> None:
    """Few directions and a light grip keep the paper sweep short; the answer must be identical."""
    with _backend(cls) as b:
        fast = max_external_disturbance(b, "fast", grip_force_n=12.0, n_directions=3)
        paper = max_external_disturbance(b, "paper", grip_force_n=12.0, n_directions=3)
    _check(fast.status == paper.status == "ok", fast.status, paper.status)
    _check(fast.value == paper.value, fast.value, paper.value)
    _check(paper.sim_seconds > 10 * fast.sim_seconds, paper.sim_seconds, fast.sim_seconds)


def three_finger_and_pads_run(cls: BackendClass) -> None:
    obj = load_object("builtin:cylinder")
    for gripper in ("two_finger", "three_finger"):
        for tip in ("pad", "point"):
            with cls() as b:
                b.setup(obj, default_grasp(obj, gripper), CM, tip)
                r = run_trial(b, 50.0, 1.0)
            _check(r.valid and r.held, gripper, tip, r)


def result_records_engine_and_settings(cls: BackendClass) -> None:
    with _backend(cls) as b:
        r = max_liftable_mass(b, "fast", cap_kg=1.5)
    _check(r.engine == cls.name and cls.name in r.engine_version, r.engine, r.engine_version)
    _check(r.settings["timestep_s"] > 0 and r.trial_config["slip_distance_m"] == 0.02, r.settings)
    _check(r.status == "capped" and r.bound == ">=" and r.bound_value == 1.5 and r.value is None, r)


@contextmanager
def late_first_finger() -> Iterator[None]:
    """Grippers are built with finger 0 starting 1.5 mm farther out than estimated (a late first contact)."""
    real = base_mod.build_gripper

    def late(*args: Any, **kwargs: Any) -> Any:
        g = real(*args, **kwargs)
        f0 = g.fingers[0]
        f0 = dataclasses.replace(f0, tip_start_m=f0.tip_start_m - 0.0015 * f0.closing)
        return dataclasses.replace(g, fingers=(f0, *g.fingers[1:]))

    with mock.patch.object(base_mod, "build_gripper", late):
        yield


LATE_FINGER_CASES = ((0.8, 50.0, 45.0), (0.6, 20.0, 10.0))


def three_fingers_all_touch_when_one_arrives_late(cls: BackendClass, mu: float, grip_n: float,
                                                  min_closing_n: float) -> None:
    """Regression: with rigidly coupled closing, two fingers jammed a scanned can by friction when the third
    finger's first contact was 0.3 mm farther than estimated. Here finger 0 starts 1.5 mm too far out; the
    fingers close independently, so all three still press with the grip force before they are coupled."""
    obj = load_object("builtin:cylinder")
    with late_first_finger(), cls() as b:
        b.setup(obj, default_grasp(obj, "three_finger"), ContactModel(mu=mu), "point")
        r = run_trial(b, grip_n, 1.0)
    _check(r.held and min(r.closing_forces_n) > min_closing_n, r.closing_forces_n)


#: every check and its parameter sets (one empty tuple: no parameters)
_CHECK_LIST: list[tuple[Callable[..., None], tuple[tuple[Any, ...], ...]]] = [
    (mingf_on_axis_within_10_percent_of_analytic, ((),)),
    (mingf_paper_and_fast_agree, ((),)),
    (mingf_rises_with_com_offset_along_the_axis, ((),)),
    (maxlm_within_10_percent_and_paper_agrees, ((),)),
    (small_disturbance_holds_and_large_one_slips, tuple((d,) for d in DIRECTIONS)),
    (snapshot_restore_reproduces_a_trial_exactly, ((),)),
    (deterministic_across_backends, ((),)),
    (non_finite_simulation_is_invalid_not_a_slip, ((),)),
    (invalid_trial_stops_a_protocol_with_its_reason, ((),)),
    (object_dropped_is_a_slip_and_ends_early, ((),)),
    (maxed_paper_and_fast_agree_on_a_small_case, ((),)),
    (three_finger_and_pads_run, ((),)),
    (result_records_engine_and_settings, ((),)),
    (three_fingers_all_touch_when_one_arrives_late, LATE_FINGER_CASES),
]
CHECKS = {f.__name__: (f, params) for f, params in _CHECK_LIST}


@dataclass(frozen=True)
class CheckOutcome:
    """One check on one parameter set: passed, or why not."""

    check: str
    params: tuple[Any, ...]
    passed: bool
    message: str
    seconds: float


def check_backend(backend_cls: BackendClass, only: list[str] | None = None) -> list[CheckOutcome]:
    """Run the conformance suite (or the checks named in `only`) on a Backend subclass; one outcome per check
    and parameter set. A check that raises anything but a broken claim is reported failed with its error."""
    unknown = sorted(set(only or ()) - set(CHECKS))
    if unknown:
        raise ValueError(f"unknown conformance checks: {', '.join(unknown)}; choose from {', '.join(CHECKS)}")
    out = []
    for name, (fn, param_sets) in CHECKS.items():
        if only is not None and name not in only:
            continue
        for params in param_sets:
            t0 = time.perf_counter()
            try:
                fn(backend_cls, *params)
                passed, message = True, ""
            except AssertionError as err:
                passed, message = False, str(err) or type(err).__name__
            except Exception as err:  # noqa: BLE001 - a crashing engine fails its check, the others still run
                passed, message = False, f"{type(err).__name__}: {err}"
            out.append(CheckOutcome(name, params, passed, message, time.perf_counter() - t0))
    return out


__all__ = ["CHECKS", "CheckOutcome", "ConformanceError", "check_backend"]
