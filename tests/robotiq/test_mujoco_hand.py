"""The articulated Robotiq hands in MuJoCo (the MJCF 2F-85, the URDF 3-Finger): linkage, command, spring
compensation, knuckles; the shared conformance claims are tests/robotiq/test_conformance.py.

Measured values and the reasons behind every tolerance: docs/robotiq/mujoco.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="mujoco not installed (pip install mujoco)")

from advgrasp_xsim.backends.base import Disturbance  # noqa: E402
from advgrasp_xsim.backends.registry import get_backend  # noqa: E402
from advgrasp_xsim.grasps import default_grasp  # noqa: E402
from advgrasp_xsim.models import ContactModel, ObjectSpec  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402
from advgrasp_xsim.protocols import max_liftable_mass, min_grasp_force, run_disturbance, settled_hold  # noqa: E402

pytestmark = pytest.mark.engine

CM = ContactModel()
#: the conformance box (60 mm along the approach) and the same box 30 mm along it (shorter than the pads)
BOX = "builtin:box"
SHORT_BOX = "builtin:box?size=0.06,0.10,0.03"


def _hand(source: str = SHORT_BOX, settings=None, cm: ContactModel = CM):
    from advgrasp_xsim.backends.robotiq.mujoco_hand import MuJoCoRobotiqBackend

    obj = load_object(ObjectSpec(source=source, mass=1.0))
    b = MuJoCoRobotiqBackend(settings=settings)
    b.setup(obj, default_grasp(obj, "two_finger"), cm, "pad")
    return b


@pytest.fixture(scope="module")
def short_hand(grippers_dir):
    b = _hand()
    yield b
    b.close()


def test_registry_gives_the_articulated_hand(grippers_dir):
    from advgrasp_xsim.backends.robotiq.mujoco_hand import MuJoCoRobotiqBackend

    b = get_backend("mujoco", gripper_model="robotiq")
    assert isinstance(b, MuJoCoRobotiqBackend) and b.gripper_model == "robotiq"
    with pytest.raises(Exception, match="pad"):
        obj = load_object(BOX)
        b.setup(obj, default_grasp(obj), CM, "point")


def test_scene_is_the_mjcf_linkage_with_explicit_pairs_only(short_hand):
    b = short_hand
    m = b._m
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # the MJCF's own loop closures (two connects) and driver equality, all active; its tendon carries the drive
    kinds = sorted(int(t) for t in m.eq_type)
    assert kinds == sorted([int(mujoco.mjtEq.mjEQ_CONNECT)] * 2 + [int(mujoco.mjtEq.mjEQ_JOINT)])
    assert np.all(m.eq_active0 == 1)
    assert m.actuator_trntype[b._grip_act[0]] == mujoco.mjtTrn.mjTRN_TENDON
    assert m.tendon(int(m.actuator_trnid[b._grip_act[0], 0])).name == "g_split"
    # every pad, link and palm geom against every object piece, with exactly mu and gamma
    hand_geoms = b._parts.keys()
    assert len(hand_geoms) == 14  # 2 x (2 pad boxes + driver, coupler, spring link, follower) + base + mount
    assert m.npair == len(hand_geoms) * len(b._piece_geoms)
    assert set(m.pair_geom1) | set(m.pair_geom2) == hand_geoms | b._piece_geoms
    assert np.all(m.pair_dim == 4) and np.allclose(m.pair_friction[:, :3], [CM.mu, CM.mu, CM.gamma])


def test_start_pads_on_the_placement_and_contact_on_the_closing_line(short_hand):
    b = short_hand
    b.reset()
    p = b.placement
    assert np.allclose(b.observe().fingertips_m, p.pad_centres_m, atol=1e-6)
    b.close_fingers(20.0)
    tips = b.observe().fingertips_m
    # the MJCF's pads ride along the approach a little differently from the URDF's (placement): measured 0.15 mm
    for k, f in enumerate(b.gripper.fingers):
        off = tips[k] - f.contact_m
        along = float(off @ f.closing)
        off_line = float(np.linalg.norm(off - along * f.closing))
        assert off_line < 0.3e-3, off_line
        assert abs(along) < 0.2e-3  # the face sits on the object's face (contact softness)


def test_command_zero_is_no_squeeze_and_the_spring_compensation_is_why(grippers_dir):
    from advgrasp_xsim.backends.robotiq.mujoco_hand import MuJoCoRobotiqSettings

    forces = {}
    for comp in (True, False):
        with _hand(settings=MuJoCoRobotiqSettings(spring_compensation=comp)) as b:
            b.set_command(0.0)
            b.advance(0.7)
            forces[comp] = b.pad_forces()
    assert np.all(forces[True] == 0.0)
    # without it the MJCF's spring links alone squeeze (measured 2.3 N per pad at this width)
    assert np.all(forces[False] > 1.5), forces[False]


def test_mingf_on_the_conformance_box_knuckles_share_the_squeeze(grippers_dir):
    """On the 60 mm tall box the inner knuckles (spring links) reach the box's top edge and take part of the
    actuator's effort: the pads get less than the calibrated force (measured 43 % of it at 8 N)."""
    with _hand(BOX) as b:
        b.close_fingers(8.0)
        f = b.pad_forces()
        assert np.all(f < 0.6 * 8.0), f
        knuckle = [g for g in b._parts.keys() if "spring_link" in b._m.body(int(b._m.geom_bodyid[g])).name]
        assert any(int(c.geom1) in knuckle or int(c.geom2) in knuckle for c in b._d.contact[:b._d.ncon])
        r = min_grasp_force(b, "fast")
    assert r.status == "ok" and 5.8 <= r.value <= 7.0, r


def test_maxlm_at_50_n(short_hand):
    """The self-tightening linkage lifts more than 2 mu F / g = 6.12 kg (measured 8.1 kg)."""
    r = max_liftable_mass(short_hand, "fast")
    assert r.status == "ok" and 7.6 <= r.value <= 8.6, r


def test_bad_simulations_are_invalid_not_slips(short_hand):
    b = short_hand
    _, snap = settled_hold(b, 20.0, 1.0)
    nan = run_disturbance(b, snap, Disturbance(force_n=(math.nan, 0.0, 0.0)))
    assert not nan.valid and nan.slipped is None and any("non-finite" in r for r in nan.invalid_reasons)
    # a huge push along the closing line drives the object through a pad (it then spins at ~3400 rad/s):
    # reported, never a slip
    through = run_disturbance(b, snap, Disturbance(force_n=(2.0e5, 0.0, 0.0)))
    assert not through.valid and through.slipped is None, through


def test_three_finger_builds_on_its_placement_with_locked_joints(grippers_dir):
    """The 3-Finger from its URDF starts on the placement's pad
    centres, joints 2 and 3 and the scissor joints stay at the placement's values while joint_1 squeezes."""
    from advgrasp_xsim.backends.robotiq.mujoco_hand import MuJoCoRobotiqBackend
    from advgrasp_xsim.backends.robotiq.placement import side_by_side_three_finger_grasp

    obj = load_object(ObjectSpec(source=BOX, mass=1.0))
    with MuJoCoRobotiqBackend() as b:
        b.setup(obj, side_by_side_three_finger_grasp(obj), CM, "pad")
        p = b.placement
        assert np.allclose(b.observe().fingertips_m, p.pad_centres_m[np.argsort(p.grasp_finger)], atol=1e-6)
        m, d = b._m, b._d
        names = [m.equality(i).name for i in range(m.neq)]
        assert sum(n.startswith("lock_") for n in names) == 8 and sum(n.startswith("coupling") for n in names) == 2
        assert len(b._grip_act) == 3 and b.command_unit == "N m at each finger's joint_1"
        b.set_command(2.0)
        b.advance(0.15)
        locked = [j for j in p.joints_start if not j.endswith("_joint_1")]
        drift = max(abs(d.qpos[m.jnt_qposadr[m.joint("g_" + j).id]] - p.joints_start[j]) for j in locked)
        assert drift < 1e-3, drift  # measured 6e-5 rad at 2 N m
        assert np.all(b.pad_forces() > 1.0)  # every distal phalanx meets the box
        assert not np.any(d.eq_active[b._eq])  # the fingers close independently ...
        b._engine_set_coupling(True)  # ... and are locked relative to finger_1 after closing
        q = d.qpos[b._finger_qadr]
        assert np.all(d.eq_active[b._eq]) and np.allclose(m.eq_data[b._eq, 0], q[1:] - q[0])
