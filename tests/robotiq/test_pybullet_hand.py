"""The articulated Robotiq hands in PyBullet: model, gear closure, calibration ratio, resets, palm; the shared
conformance claims are tests/robotiq/test_conformance.py.

Reference case: the conformance box (1 kg, 0.06 x 0.10 x 0.06 m), mu 0.6, gamma 0.3 m, pads across its 6 cm
side from above. The default grasp puts the pads' centres at the box's mid-height, 30 mm from its top face:
there the 2F-85's inner knuckles, which swing in below the pads as the hand closes, touch the box's top edges
and the pads stop short (tested below). The conformance claims therefore use the same box and closing line
10 mm toward the palm (`GRASP`): only the pads touch, and the CoM is still straight below the pads' midpoint
along gravity, so the analytic MinGF of the pads alone is unchanged (m g / (2 mu) = 8.18 N, 8.66 N with the
lift's acceleration). Tolerances are the measured ones (docs/robotiq/pybullet.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pb = pytest.importorskip("pybullet", reason="pybullet not installed (pip install pybullet)")

from advgrasp_xsim.backends.base import Disturbance  # noqa: E402
from advgrasp_xsim.backends.registry import get_backend  # noqa: E402
from advgrasp_xsim.errors import UserError  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import min_grasp_force, run_disturbance, run_trial, settled_hold  # noqa: E402

pytestmark = pytest.mark.engine

CM = ContactModel()
#: the conformance box's closing line, 10 mm toward the palm from its mid-height (see the module docstring)
GRASP = Grasp(gripper="two_finger", contacts=[(0.03, 0.0, 0.01), (-0.03, 0.0, 0.01)],
              closing=[(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)], approach=(0.0, 0.0, -1.0))


def _box():
    return load_object(ObjectSpec(source="builtin:box"))


def _hand(obj=None, grasp: Grasp = GRASP, settings=None, cm: ContactModel = CM):
    obj = obj if obj is not None else _box()
    b = get_backend("pybullet", gripper_model="robotiq", settings=settings)
    b.setup(obj, grasp, cm, "pad")
    return b


def _pad_rates(b) -> tuple[float, float]:
    """Pad 0's face velocity per driver radian at the contact opening, from the URDF kinematics: closing
    component and component away from the palm (the pads ride out as they close)."""
    from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics

    p = b.placement
    kin = UrdfKinematics(p.model)
    q, h = p.joints_contact["finger_joint"], 1e-5
    a = kin.pad_faces(kin.configure({"finger_joint": q - h}))
    c = kin.pad_faces(kin.configure({"finger_joint": q + h}))
    v = (c.centres_m[0] - a.centres_m[0]) / (2 * h)
    return float(v @ a.normals[0]), float(v[2])


def test_registry_model_masses_and_gears(grippers_dir):
    from advgrasp_xsim.backends.robotiq.pybullet_hand import PyBulletRobotiqBackend

    with _hand() as b:
        assert isinstance(b, PyBulletRobotiqBackend) and b.gripper_model == "robotiq"
        c, h = b._cid, b._hand
        # the CAD masses upstream commented out, not PyBullet's 1 kg default; pads 3.5 g
        mass = {n: pb.getDynamicsInfo(h, link, physicsClientId=c)[0] for n, link in b._link.items()}
        assert mass["left_outer_knuckle"] == pytest.approx(0.00853198, rel=1e-5)
        assert mass["left_inner_knuckle"] == pytest.approx(0.02711773, rel=1e-5)
        assert mass["right_inner_finger_pad"] == pytest.approx(0.0035)
        assert max(mass[n] for links in b.placement.model.finger_links for n in links) < 0.03
        # the driver link carries the MJCF's armature on every axis (triangle inequality kept)
        inertia = pb.getDynamicsInfo(h, b._link["left_outer_knuckle"], physicsClientId=c)[2]
        assert min(inertia) > 0.005 and max(inertia) < 0.00501
        # one gear per URDF mimic joint, none disabled
        assert len(b._gears) == len(b.placement.model.mimic) == 5
        # PyBullet's and the placement's (URDF) kinematics agree on the pads' faces at the start opening
        assert np.allclose(b.observe().fingertips_m, b.placement.pad_centres_m, atol=1e-6)
        assert np.allclose(b.hand_pose().position, 0.0) and abs(b.hand_pose().quaternion[3]) == pytest.approx(1.0)
    with pytest.raises(UserError, match="pad"):
        get_backend("pybullet", gripper_model="robotiq").setup(_box(), GRASP, CM, "point")


def test_mimic_gears_hold_the_linkage_under_the_largest_command(grippers_dir):
    """10 N m (about 95 N per pad here) at the end of closing: every mimic joint within 2e-3 rad of
    multiplier x driver (measured 1.15e-3 at worst; 0.1 degree of pad tilt), the pads within 1 % of each
    other, no finger link but the pads loaded."""
    with _hand() as b:
        b.set_command(10.0)
        b.advance(b.config.close_s)
        errors = b.mimic_errors()
        forces = b.pad_forces()
        loads = {n: v[0] for n, v in ((n, b._contacts_by_link().get(link)) for n, link in b._link.items()) if v}
    assert max(abs(e) for e in errors.values()) < 2e-3, errors
    assert forces.min() > 90.0 and abs(forces[0] - forces[1]) < 0.01 * forces.mean(), forces
    assert all(v == 0.0 for n, v in loads.items() if not n.endswith("_pad")), loads


def test_shipped_calibration_is_the_linkage_ratio(grippers_dir):
    """The shipped curve's gain per width equals the ideal linkage's 1 / (2 dx/dq) (virtual work, pad face
    speed per driver radian from the URDF kinematics) within 1 % (measured 0.39 % at worst), with offsets
    under 0.1 N: the gears transmit the driver torque as the kinematics says."""
    from advgrasp_xsim.backends.robotiq.calibration import load_transmission
    from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
    from advgrasp_xsim.backends.robotiq.models import robotiq_model
    from advgrasp_xsim.backends.robotiq.placement import driver_for_separation

    curve = load_transmission("pybullet", "robotiq_2f85")
    kin = UrdfKinematics(robotiq_model("two_finger"))
    assert len(curve.widths_m) >= 5 and min(curve.commands) <= 0.25 and max(curve.commands) >= 10.0
    for w, gain, offset in zip(curve.widths_m, curve.gain_n_per_unit, curve.offset_n):
        q, h = driver_for_separation(kin, w), 1e-5
        a, c = (kin.pad_faces(kin.configure({"finger_joint": q + s})) for s in (-h, h))
        rate = float((c.centres_m[0] - a.centres_m[0]) @ a.normals[0]) / (2 * h)
        assert gain == pytest.approx(1.0 / (2.0 * rate), rel=0.01), w
        assert abs(offset) < 0.1


def test_inner_knuckles_touch_the_box_at_mid_height(grippers_dir):
    """The default grasp's pads at mid-height: the inner knuckles meet the top edges and the pads stop
    about 3 mm short (measured 3.3 mm), at any torque. A real limit of the 2F-85's geometry (the placement's
    coal check at the contact opening finds the same), reported as pad force 0, never hidden."""
    obj = _box()
    with _hand(obj, default_grasp(obj)) as b:
        b.close_fingers(40.0)
        by_link = b._contacts_by_link()
        knuckles = sum(by_link.get(b._link[n], (0.0, 0.0))[0] for n in ("left_inner_knuckle", "right_inner_knuckle"))
        gap = abs(float(b.observe().fingertips_m[0, 0])) - 0.03
        pads = b.pad_forces()
    assert knuckles > 20.0 and np.all(pads == 0.0)
    assert 0.002 < gap < 0.005


def test_mingf_is_the_pads_friction_limit_through_the_linkage(grippers_dir):
    """MinGF with the articulated hand, torque-controlled, is below the analytic 8.18-8.66 N, for a reason
    that is the linkage's: the pads ride away from the palm as they close (ratio r = dz/dx of the pad's path,
    0.4775 at this width), so the object's weight pulling the pads away adds r x (m g / 2) to each pad's
    normal force (measured dFn/dFt = 0.488 with gravity off and a pull on the box). The hold then needs a
    commanded force of m (g + a) / 2 x (1/mu - r) = 6.12 N, and the hand links' own weight adds ~0.6 N
    more squeeze (measured: MinGF 5.4 N; band 0.85-1.0 of the prediction). Where the box just holds, the pad
    normal force is the pads-only analytic value (measured 8.42-8.94 N during the hold at 5.6 N)."""
    with _hand() as b:
        dx, dz = _pad_rates(b)
        r = dz / dx
        assert r == pytest.approx(0.4775, abs=0.002)
        predicted = 1.0 * 9.81 * (8.66 / 8.175) / 2 * (1 / CM.mu - r)
        res = min_grasp_force(b, "fast")
        assert res.status == "ok" and res.held_at_start
        assert 0.85 * predicted <= res.value <= predicted, (res.value, predicted)
        # the pads' normal force while the box just holds, end of the hold
        hold = run_trial(b, res.value, 1.0)
        assert hold.held
        assert 8.18 * 0.97 <= float(b.pad_forces().mean()) <= 8.66 * 1.05


def test_reset_by_restore_equals_reset_by_rebuild(grippers_dir):
    """The default reset restores the built world's saved state (no URDF reload); a rebuild gives the same
    trial to the last bit, whatever ran before."""
    from advgrasp_xsim.backends.robotiq.pybullet_hand import PyBulletRobotiqSettings

    assert PyBulletRobotiqSettings().rebuild_per_trial is False
    d = Disturbance(force_n=(0.0, 40.0, -90.0))
    out = []
    for rebuild in (True, False):
        with _hand(settings=PyBulletRobotiqSettings(rebuild_per_trial=rebuild)) as b:
            run_trial(b, 30.0, 2.0)
            out.append(run_trial(b, 50.0, 1.0, d))
    assert out[0].displacement_m == out[1].displacement_m and out[0].rotation_deg == out[1].rotation_deg


def test_non_finite_and_pushed_through_are_invalid_not_slips(grippers_dir):
    from advgrasp_xsim.backends.robotiq.pybullet_hand import PyBulletRobotiqSettings

    with _hand() as b:
        _, snap = settled_hold(b, 50.0, 1.0)
        r = run_disturbance(b, snap, Disturbance(force_n=(math.nan, 0.0, 0.0)))
    assert not r.valid and r.slipped is None and any("non-finite" in x for x in r.invalid_reasons)
    # contacts 100x softer than the default: 50 N per pad sinks the pads into the box
    soft = PyBulletRobotiqSettings(contact_stiffness_n_m=1e3, contact_damping_n_s_m=30.0)
    with _hand(settings=soft) as b:
        r = run_trial(b, 50.0, 1.0)
    assert not r.valid and r.slipped is None and r.outcome == "invalid"
    assert any("penetrates" in x or "beyond the object's centre plane" in x for x in r.invalid_reasons), r


def test_palm_penetration_is_invalid(grippers_dir):
    """The open hand (no squeeze: the linkage is free) and a 1000 N push toward the palm for 20 ms: the box
    shoves the fingers open and sinks 13 mm into the palm (measured), which the palm check reports."""
    with _hand() as b:
        assert b.palm_contact().penetration_m == 0.0
        b.advance(0.02, force_n=np.array([0.0, 0.0, 1000.0]))  # toward the palm (+z: the hand is above)
        reasons = b.health()
        assert b.palm_contact().penetration_m > b.config.max_penetration_m
    assert any("palm penetrates" in x for x in reasons), reasons


# ---- the Robotiq 3-Finger ---------------------------------------------------------------------------
def _three_finger():
    from advgrasp_xsim.backends.robotiq.placement import side_by_side_three_finger_grasp

    obj = _box()
    b = get_backend("pybullet", gripper_model="robotiq")
    b.setup(obj, side_by_side_three_finger_grasp(obj), CM, "pad")
    return b


def test_three_finger_model_preshape_and_balanced_squeeze(grippers_dir):
    """The 3-Finger on the box, two fingers side by side against the middle one: masses from the URDF with
    hull inertias (the URDF's tensors are placeholders), pads where the placement put them; squeezing with the
    calibrated 20 N and 40 N (the most loaded pad's force): that pad within 3 %, the middle
    pad carrying the pair's sum within 2 % (statics; measured 0.1 %), the pre-shape joints held within 1e-3
    rad (measured 3e-5)."""
    with _three_finger() as b:
        c, h = b._cid, b._hand
        from advgrasp_xsim.backends.robotiq.hand import driver_torque_shares, pad_force_shares

        assert pad_force_shares(b.placement) == pytest.approx([0.5, 0.5, 1.0])  # the lone finger pushes the pair's sum
        assert b._weights == pytest.approx(driver_torque_shares(b.placement))
        for name in ("finger_1_link_1", "finger_middle_link_3", "palm"):
            mass, _, inertia = pb.getDynamicsInfo(h, b._link[name], physicsClientId=c)[:3]
            assert mass == pytest.approx({"finger_1_link_1": 0.15, "finger_middle_link_3": 0.05, "palm": 1.3}[name])
            assert min(inertia) > 0 and max(inertia) < 0.01
        assert np.allclose(b.observe().fingertips_m, b.placement.pad_centres_m[np.argsort(b.placement.grasp_finger)],
                           atol=1e-6)
        for force in (20.0, 40.0):
            b.reset()
            b.close_fingers(force)
            pads = b.pad_forces()  # grasp order: the pair, then the lone (middle) finger
            assert pads.max() == pytest.approx(force, rel=0.03), pads  # the grip force is the most loaded pad's
            assert pads[2] == pytest.approx(pads[0] + pads[1], rel=0.02), pads
        q = b.joint_positions()
        drift = max(abs(q[n] - b.placement.joints_start[n]) for n in q if not n.endswith("joint_1"))
    assert drift < 1e-3

