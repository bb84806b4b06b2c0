"""The articulated Robotiq hands in SAPIEN: what is particular to this engine (mimic closure, knuckle contact,
closing speed, the linkage-corrected MinGF); the shared claims are tests/robotiq/test_conformance.py.

Tolerances are the measured ones (docs/robotiq/sapien.md). The conformance box is the 1 kg box 0.06 x 0.10 x
0.06 m of tests/conformance; with the URDF's geometry the inner knuckles meet its top edges before the pads
(a model fact, tested below), so the pad claims run on the same box 5 cm tall (pads only, measured).
"""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.backends.robotiq.placement import PADS_ONLY_BOX
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel, ObjectSpec
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols import min_grasp_force, run_trial

pytestmark = [pytest.mark.engine,
              pytest.mark.skipif(not is_installed("sapien"), reason="sapien is not installed")]

CM = ContactModel()
PAD_BOX = PADS_ONLY_BOX["two_finger"]  # the conformance box, 5 cm tall: only the pads touch it


def _hand(source: str = PAD_BOX):
    obj = load_object(ObjectSpec(source=source, mass=1.0))
    b = get_backend("sapien", gripper_model="robotiq")
    b.setup(obj, default_grasp(obj), CM, "pad")
    return b


def test_linkage_stays_closed_and_pads_parallel_while_squeezing(grippers_dir):
    """The four-bars (D6 pins) and the knuckle tendon hold the URDF's mimic relations under a 10 N m squeeze."""
    with _hand() as b:
        b.set_command(10.0)
        b.advance(0.6)
        names = [j.get_name() for j in b._art.get_active_joints()]
        q = dict(zip(names, np.asarray(b._art.get_qpos(), dtype=float)))
        for joint, (driver, mult, offset) in b.placement.model.mimic.items():
            assert q[joint] == pytest.approx(mult * q[driver] + offset, abs=2e-3), joint  # measured < 5e-4 rad
        assert q["finger_joint"] == pytest.approx(b.placement.joints_contact["finger_joint"], abs=5e-3)
        assert not b.health()


def test_conformance_box_is_squeezed_by_the_inner_knuckles_not_the_pads(grippers_dir):
    """6 cm tall box, pads at mid-height: the knuckles' inner faces reach its top edges ~1 mm before the pads."""
    with _hand("builtin:box") as b:
        r = run_trial(b, 20.0, 1.0)
        assert r.valid and r.held
        assert max(r.closing_forces_n) < 0.5, r.closing_forces_n  # the pads carry nothing (measured 0.0 N)


def _self_tightening_n(b) -> float:
    """Pad force the load adds through the linkage: the pads move toward the fingertips as they close (dz/dq),
    so friction m g / 2 per pad along the approach does work on the closing: (m g / 2) (dz/dq) / (dy/dq)."""
    from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics

    kin = UrdfKinematics(b.placement.model)
    q = b.placement.joints_contact["finger_joint"]
    f0 = kin.pad_faces(kin.configure({"finger_joint": q - 1e-4})).centres_m[0]
    f1 = kin.pad_faces(kin.configure({"finger_joint": q + 1e-4})).centres_m[0]
    d = f1 - f0
    return 9.81 / 2 * abs(d[2]) / abs(d[1])


def test_mingf_in_the_linkage_band_and_monotone(grippers_dir):
    """Analytic m g / (2 mu) = 8.18 N (8.66 N with the lift) minus the linkage's self-tightening (2.35 N at 60 mm):
    5.83-6.31 N. Measured 5.4 N (fast mode); band 0.85 x 5.83 .. 6.31 N. Held at MinGF implies held at 2 MinGF."""
    with _hand() as b:
        tighten = _self_tightening_n(b)
        r = min_grasp_force(b, "fast")
        assert r.status == "ok" and r.held_at_start
        lo, hi = 0.85 * (9.81 / 1.2 - tighten), 9.81 / 1.2 * 1.06 - tighten * 1.06
        assert lo <= r.value <= hi, (r.value, lo, hi)
        held = run_trial(b, r.value, 1.0)
        double = run_trial(b, 2 * r.value, 1.0)
        below = run_trial(b, 0.5 * r.value, 1.0)
    assert held.held and double.held
    assert below.valid and below.slipped


def test_pads_close_no_faster_than_the_speed_limit(grippers_dir):
    """The driver turns at the limit over the largest pad speed per radian of the stroke (0.0571 m/rad), so the
    pads never exceed the limit; near the open end they are slower (measured 0.079-0.085 m/s at 0.1 m/s)."""
    with _hand() as b:
        b.set_command(5.0)
        closing = b.placement.closing
        speeds = []
        for _ in range(3):
            before = b.observe().fingertips_m
            b.advance(0.02)
            moved = np.einsum("ij,ij->i", b.observe().fingertips_m - before, closing)
            speeds.append(moved / 0.02)
    v = b.config.closing_speed_m_s
    assert np.all(np.array(speeds) <= v * 1.005), speeds
    assert np.all(np.array(speeds) >= 0.7 * v), speeds  # and it does close, near the limit


# ---- Robotiq 3-Finger ---------------------------------------------------------------------------------------
def _hand_3f():
    from advgrasp_xsim.backends.robotiq.placement import side_by_side_three_finger_grasp

    obj = load_object(ObjectSpec(source="builtin:box", mass=1.0))
    b = get_backend("sapien", gripper_model="robotiq")
    b.setup(obj, side_by_side_three_finger_grasp(obj), CM, "pad")
    return b

