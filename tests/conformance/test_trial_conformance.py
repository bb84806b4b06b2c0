"""Conformance of every engine to the trial and the protocols (the same tests for PyBullet, MuJoCo, SAPIEN).

Reference case: a 1 kg box 0.06 x 0.10 x 0.06 m held across its 6 cm side with point fingertips,
mu 0.6, gamma 0.3 m. Analytic: MinGF = m g / (2 mu) = 8.18 N (the lift's acceleration adds ~6%);
MaxLM = 2 mu 50 N / g = 6.12 kg. Fast mode everywhere, paper mode on the agreement cases only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from advgrasp_xsim.backends.base import Disturbance, TrialConfig
from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics import evaluate_grasp
from advgrasp_xsim.models import ContactModel, ObjectSpec
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols import (max_external_disturbance, max_liftable_mass, min_grasp_force, run_disturbance,
                                     run_trial, settled_hold)

pytestmark = pytest.mark.engine

BOX = "builtin:box"
CM = ContactModel()


def _box(com=None):
    return load_object(ObjectSpec(source=BOX, com=com))


def _backend(engine: str, obj=None, fingertip: str = "point", config: TrialConfig | None = None):
    obj = obj if obj is not None else _box()
    b = get_backend(engine, config=config)
    b.setup(obj, default_grasp(_box()), CM, fingertip)
    return b


def _analytic(obj) -> float:
    return evaluate_grasp(obj, default_grasp(_box()), CM).min_grip_force_n


def test_mingf_on_axis_within_10_percent_of_analytic(engine):
    obj = _box()
    analytic = _analytic(obj)
    assert analytic == pytest.approx(9.81 / (2 * 0.6), rel=1e-3)
    with _backend(engine, obj) as b:
        r = min_grasp_force(b, "fast")
    assert r.status == "ok" and r.held_at_start
    assert abs(r.value - analytic) <= 0.10 * analytic, (r.value, analytic)


def test_mingf_paper_and_fast_agree(engine):
    with _backend(engine) as b:
        fast = min_grasp_force(b, "fast")
        paper = min_grasp_force(b, "paper")
    assert paper.status == fast.status == "ok"
    assert abs(paper.value - fast.value) <= paper.resolution + 1e-9
    assert paper.trials >= 10 * fast.trials  # the benchmark's target, seen here on the conformance case


def test_mingf_rises_with_com_offset_along_the_axis(engine):
    """CoM moved e along the grasp axis: analytic F = m g (1/2 + e/w) / mu (no motion allowed).

    With the method's criterion (10 degrees) point fingers let the box pivot a few degrees into a wedged
    hold, so MinGF rises with e but less than the no-motion prediction. With a no-motion criterion (1 degree,
    2 mm) the simulated MinGF is the analytic one within 10%.
    """
    values = {}
    for e in (0.0, 0.01, 0.02):
        obj = _box((e, 0.0, 0.0))
        with _backend(engine, obj) as b:
            values[e] = min_grasp_force(b, "fast", guess_n=_analytic(obj)).value
    assert values[0.0] <= values[0.01] <= values[0.02]
    assert values[0.02] > values[0.0] + 1.0
    strict = TrialConfig(slip_angle_deg=1.0, slip_distance_m=0.002)
    for e in (0.01, 0.02):
        obj = _box((e, 0.0, 0.0))
        analytic = _analytic(obj)
        assert analytic == pytest.approx(9.81 * (0.5 + e / 0.06) / 0.6, rel=1e-3)
        with _backend(engine, obj, config=strict) as b:
            r = min_grasp_force(b, "fast", guess_n=analytic)
        assert abs(r.value - analytic) <= 0.10 * analytic, (e, r.value, analytic)


def test_maxlm_within_10_percent_and_paper_agrees(engine):
    target = 2 * 0.6 * 50.0 / 9.81
    with _backend(engine) as b:
        fast = max_liftable_mass(b, "fast")
        paper = max_liftable_mass(b, "paper")
    assert fast.status == "ok"
    assert abs(fast.value - target) <= 0.10 * target, (fast.value, target)
    assert abs(paper.value - fast.value) <= fast.resolution + 1e-9


@pytest.mark.parametrize("direction", [(0, 0, -1), (0, 1, 0), (1, 0, 0), (0, 0, 1)])
def test_small_disturbance_holds_and_large_one_slips(engine, direction):
    """20 N for 8 ms is far below what 2 mu 50 N of friction can stop; 2000 N is far above."""
    d = np.asarray(direction, dtype=float)
    with _backend(engine) as b:
        hold, snap = settled_hold(b, 50.0, 1.0)
        assert hold.held and snap is not None
        small = run_disturbance(b, snap, Disturbance(force_n=tuple(20.0 * d)))
        large = run_disturbance(b, snap, Disturbance(force_n=tuple(2000.0 * d)))
    assert small.valid and not small.slipped, small
    assert large.valid and large.slipped, large


def test_snapshot_restore_reproduces_a_trial_exactly(engine):
    d = Disturbance(force_n=(0.0, 60.0, -120.0))
    with _backend(engine) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        a = run_disturbance(b, snap, d)
        pose_a = b.object_pose_in_hand()
        b.reset()  # unrelated work in between must not matter
        run_trial(b, 12.0, 2.0)
        with pytest.raises(ValueError):
            b.restore(snap)  # a snapshot is valid until the next reset, then refused
    with _backend(engine) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        a2 = run_disturbance(b, snap, d)
        pose_a2 = b.object_pose_in_hand()
        b.restore(snap)
        b.apply_pulse(np.array(d.force_n))
        b.settle()
        pose_b = b.object_pose_in_hand()
        fresh = run_trial(b, 50.0, 1.0, d)
        pose_fresh = b.object_pose_in_hand()
    assert np.array_equal(pose_a.position, pose_a2.position)
    assert np.array_equal(pose_a2.position, pose_b.position) and np.array_equal(pose_a2.quaternion, pose_b.quaternion)
    # the snapshot reproduces the uninterrupted fresh trial exactly: restore loses nothing
    assert np.array_equal(pose_fresh.position, pose_a2.position)
    assert fresh.displacement_m == a2.displacement_m and fresh.rotation_deg == a2.rotation_deg


def test_deterministic_across_backends(engine):
    d = Disturbance(force_n=(0.0, 0.0, -150.0))
    results = []
    for _ in range(2):
        with _backend(engine) as b:
            results.append((run_trial(b, 20.0, 1.0), run_trial(b, 50.0, 1.0, d)))
    for r1, r2 in zip(*results):
        assert r1.displacement_m == r2.displacement_m and r1.rotation_deg == r2.rotation_deg
        assert r1.slipped == r2.slipped and r1.sim_seconds == r2.sim_seconds


def test_non_finite_simulation_is_invalid_not_a_slip(engine):
    with _backend(engine) as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        r = run_disturbance(b, snap, Disturbance(force_n=(math.nan, 0.0, 0.0)))
    assert not r.valid and r.slipped is None and r.outcome == "invalid"
    assert any("non-finite" in x for x in r.invalid_reasons)


def test_invalid_trial_stops_a_protocol_with_its_reason(engine, monkeypatch):
    """A protocol never counts an invalid run: MaxED with a NaN pulse level reports status invalid."""
    import advgrasp_xsim.protocols.maxed as maxed_mod

    real = maxed_mod.grid_value
    monkeypatch.setattr(maxed_mod, "grid_value", lambda s, st, k: math.nan if k == 2 else real(s, st, k))
    with _backend(engine) as b:
        r = max_external_disturbance(b, "fast", n_directions=2)
    assert r.status == "invalid" and r.value is None and r.invalid_reasons


def test_object_dropped_is_a_slip_and_ends_early(engine):
    with _backend(engine) as b:
        r = run_trial(b, 2.0, 1.0)
    assert r.valid and r.slipped and r.released
    assert r.sim_seconds < 1.9  # stopped once the box left the hand


def test_maxed_paper_and_fast_agree_on_a_small_case(engine):
    """Few directions and a light grip keep the paper sweep short; the answer must be identical."""
    with _backend(engine) as b:
        fast = max_external_disturbance(b, "fast", grip_force_n=12.0, n_directions=3)
        paper = max_external_disturbance(b, "paper", grip_force_n=12.0, n_directions=3)
    assert fast.status == paper.status == "ok"
    assert fast.value == paper.value
    assert paper.sim_seconds > 10 * fast.sim_seconds


def test_three_finger_and_pads_run(engine):
    obj = load_object("builtin:cylinder")
    for gripper in ("two_finger", "three_finger"):
        for tip in ("pad", "point"):
            with get_backend(engine) as b:
                b.setup(obj, default_grasp(obj, gripper), CM, tip)
                r = run_trial(b, 50.0, 1.0)
            assert r.valid and r.held, (gripper, tip, r)


def test_result_records_engine_and_settings(engine):
    with _backend(engine) as b:
        r = max_liftable_mass(b, "fast", cap_kg=1.5)
    assert r.engine == engine and engine in r.engine_version
    assert r.settings["timestep_s"] > 0 and r.trial_config["slip_distance_m"] == 0.02
    assert r.status == "capped" and r.bound == ">=" and r.bound_value == 1.5 and r.value is None


@pytest.mark.parametrize("mu, grip_n, min_closing_n", [(0.8, 50.0, 45.0), (0.6, 20.0, 10.0)])
def test_three_fingers_all_touch_when_one_arrives_late(engine, late_first_finger, mu, grip_n, min_closing_n):
    """Regression: with rigidly coupled closing, two fingers jammed a scanned can by friction when the third
    finger's first contact was 0.3 mm farther than estimated. Here finger 0 starts 1.5 mm too far out; the
    fingers close independently, so all three still press with the grip force before they are coupled."""
    obj = load_object("builtin:cylinder")
    b = get_backend(engine)
    with b:
        b.setup(obj, default_grasp(obj, "three_finger"), ContactModel(mu=mu), "point")
        r = run_trial(b, grip_n, 1.0)
    assert r.held and min(r.closing_forces_n) > min_closing_n, r.closing_forces_n
