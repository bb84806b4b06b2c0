"""The conformance claims that apply to the articulated Robotiq hands, in every engine, with measured tolerances.

Cases: the 2F-85 on the conformance box 5 cm tall (0.06 x 0.10 x 0.05 m, 1 kg; 6 cm tall, the inner knuckles
reach its top edges and share the squeeze: tests/robotiq/test_placement.py), and the 3-Finger side by side on
the same box 3 cm tall (0.06 m tall, the medial phalanges touch it). mu 0.6, gamma 0.3 m.

- The calibration reads back: a requested 20 N and 40 N at the most loaded pad (measured on 2-3 boxes per
  model: 2F-85 within 1.2 %, 3-Finger within 6.2 %; its curve scatters, docs/ENGINES.md).
- MinGF is the pads' Coulomb limit: the hand's linkage changes the pad force between closing and the hold
  (the 2F-85's pads ride away from the palm, so the load tightens them: MinGF 5.4-6.0 N at closing), but at
  MinGF the most loaded pad's force during the hold is m g / (2 mu) = 8.18 N up to the lift's acceleration
  (8.66 N): measured 8.23-8.71 N over the six cases, checked within 2 % of that band.
- Monotone: held at MinGF implies held at 2 MinGF; half of MinGF slips.
- Snapshot/restore: restoring and replaying a pulse gives the identical state.
- A NaN in the simulation is invalid with its reason, never a slip.
- The 3-Finger's pads balance: the lone finger pushes the pair's sum, and the block stays put.
- A palm pushed deeper than the limit makes the run invalid (the one palm check of robotiq/hand.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from advgrasp_xsim.backends.base import Disturbance
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.protocols import min_grasp_force, run_disturbance, run_trial, settled_hold

pytestmark = pytest.mark.engine

ENGINES = ("pybullet", "mujoco", "sapien")
MODELS = ("two_finger", "three_finger")
CM = ContactModel()
#: read-back tolerance of the calibration (relative), from the measured worst case of each model
READBACK_TOL = {"two_finger": 0.02, "three_finger": 0.07}
ANALYTIC_BAND_N = (9.81 / (2 * 0.6), 9.81 * (1 + 0.058) / (2 * 0.6))  # the lift's peak acceleration: 0.58 m/s^2
BAND_TOL = 0.02
#: MinGF's grid step for the Coulomb-limit claim: the protocol's 0.2 N command step moves the most loaded pad's
#: force by about 0.3 N on the 2F-85 (3.5 %, more than BAND_TOL), so on the default grid the first holding level
#: can lie past the band although the threshold itself lies inside it; 0.05 N resolves the threshold to ~1 %.
COULOMB_STEP_N = 0.05


@pytest.fixture(params=[(e, m) for e in ENGINES for m in MODELS], ids=lambda p: f"{p[0]}-{p[1]}")
def hand(request, grippers_dir):
    engine, model = request.param
    if not is_installed(engine):
        pytest.skip(f"{engine} is not installed")
    from advgrasp_xsim.backends.robotiq.placement import pads_only_box_case

    obj, grasp = pads_only_box_case(model)
    b = get_backend(engine, gripper_model="robotiq")
    b.setup(obj, grasp, CM, "pad")
    yield b
    b.close()


def test_pads_start_on_the_placement_and_nothing_else_touches(hand):
    p = hand.placement
    model_order = hand.observe().fingertips_m[np.asarray(p.grasp_finger)]
    np.testing.assert_allclose(model_order, p.pad_centres_m, atol=1e-6)
    assert p.links_at_contact == ()


@pytest.mark.parametrize("force_n", [20.0, 40.0])
def test_calibration_reads_back_at_the_most_loaded_pad(hand, force_n):
    hand.set_grip_force(force_n)
    hand.advance(hand.config.close_s + 0.2)
    pads = hand.pad_forces()
    assert not hand.health()
    tol = READBACK_TOL[hand.placement.model.gripper]
    assert abs(pads.max() - force_n) <= tol * force_n, pads
    if hand.placement.model.gripper == "three_finger":  # the pair pushes half each
        assert np.sort(pads)[:2] == pytest.approx([force_n / 2] * 2, rel=2 * tol), pads


def test_mingf_is_the_coulomb_limit_at_the_pads_during_the_hold(hand):
    r = min_grasp_force(hand, "fast", step_n=COULOMB_STEP_N)
    assert r.status == "ok" and r.held_at_start
    hand.reset()
    hand.close_fingers(r.value)
    hand.set_gravity(True)
    hand.lift_and_hold()
    assert not hand.stopped
    held = float(hand.pad_forces().max())
    lo, hi = ANALYTIC_BAND_N
    assert lo * (1 - BAND_TOL) <= held <= hi * (1 + BAND_TOL), (r.value, held)


def test_monotone_held_at_f_implies_held_at_2f(hand):
    r = min_grasp_force(hand, "fast")
    held, double, below = (run_trial(hand, k * r.value, 1.0) for k in (1.0, 2.0, 0.5))
    assert held.held and double.held
    assert below.valid and below.slipped


def test_snapshot_restore_replays_exactly(hand):
    d = Disturbance(force_n=(0.0, 40.0, -80.0))
    hold, snap = settled_hold(hand, 50.0, 1.0)
    assert hold.held and snap is not None
    first = run_disturbance(hand, snap, d)
    pose_a = hand.object_pose_in_hand()
    second = run_disturbance(hand, snap, d)
    pose_b = hand.object_pose_in_hand()
    assert first.displacement_m == second.displacement_m and first.rotation_deg == second.rotation_deg
    np.testing.assert_array_equal(pose_a.position, pose_b.position)
    np.testing.assert_array_equal(pose_a.quaternion, pose_b.quaternion)


def test_a_nan_is_invalid_not_a_slip(hand):
    _, snap = settled_hold(hand, 30.0, 1.0)
    r = run_disturbance(hand, snap, Disturbance(force_n=(math.nan, 0.0, 0.0)))
    assert not r.valid and r.slipped is None and any("non-finite" in x for x in r.invalid_reasons), r


@pytest.mark.parametrize("hand", [(e, "three_finger") for e in ENGINES], indirect=True,
                         ids=lambda p: f"{p[0]}-{p[1]}")
def test_three_finger_pads_balance_and_the_block_stays(hand):
    """(The 2F-85's two pads balance by symmetry: one actuator drives both.)"""
    hand.set_grip_force(20.0)
    hand.advance(hand.config.close_s + 0.2)
    pads = hand.pad_forces()[np.asarray(hand.placement.grasp_finger)]  # model order: finger_1, finger_2, middle
    moved = float(np.linalg.norm(hand.object_pose().position))
    assert pads[2] == pytest.approx(pads[0] + pads[1], rel=0.05), pads
    assert moved < 0.002, moved


def test_a_palm_pushed_deeper_than_the_limit_is_invalid(hand):
    """The open hand (no grip command) and the box shoved toward the palm with 3000 N, checked every 2.5 ms:
    it sinks past the penetration limit into the palm (measured 12-49 mm in the six cases; 1500 N leaves
    SAPIEN's 2F-85 box on the inner knuckles), which the hand core's palm check reports in every engine. The
    release distance is widened so that the box reaching the palm 10 cm away is not a release first."""
    hand.config = hand.config.model_copy(update={"release_distance_m": 0.5})
    toward_palm = -np.asarray(hand.placement.approach, dtype=float)
    toward_palm /= np.linalg.norm(toward_palm)
    assert hand.palm_contact().penetration_m == 0.0
    for _ in range(40):
        hand.advance(0.0025, force_n=3000.0 * toward_palm)
        if hand.stopped:
            break
    reasons = hand.health()
    assert any("palm penetrates" in x for x in reasons), reasons
