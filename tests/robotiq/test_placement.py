"""Engine-free parts of the articulated hand: URDF kinematics, placement on the grasp, collision refusal."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends.grippers import build_gripper
from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
from advgrasp_xsim.backends.robotiq.models import robotiq_model
from advgrasp_xsim.backends.robotiq.placement import colliding_links, driver_for_separation, first_contacts, place_hand
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import Grasp, ObjectSpec
from advgrasp_xsim.objects import from_mesh, load_object


def _separation(kin: UrdfKinematics, q: float) -> float:
    f = kin.pad_faces(kin.configure({"finger_joint": q}))
    return float(np.linalg.norm(f.centres_m[1] - f.centres_m[0]))


def test_stroke_matches_the_model_files_measurement(grippers_dir):
    # shared/grippers/README.md: pad inner faces ~86.0 mm apart at 0 rad and ~1.5 mm at 0.8 rad
    kin = UrdfKinematics(robotiq_model("two_finger"))
    assert _separation(kin, 0.0) == pytest.approx(0.0860, abs=3e-4)
    assert _separation(kin, 0.8) == pytest.approx(0.0015, abs=3e-4)
    seps = [_separation(kin, q) for q in np.linspace(0, 0.8, 17)]
    assert all(a > b for a, b in zip(seps, seps[1:]))  # monotone: bisection is valid
    q = driver_for_separation(kin, 0.05)
    assert _separation(kin, q) == pytest.approx(0.05, abs=1e-6)
    with pytest.raises(UserError, match="pads open"):
        driver_for_separation(kin, 0.09)


def _placed_faces(p):
    kin = UrdfKinematics(p.model)
    f = kin.pad_faces(p.joints_contact)
    return p.base_pose.apply(f.centres_m), p.base_pose.rotate(f.normals)


@pytest.mark.parametrize("turn", [(0, 0, 0), (30, 0, 0), (10, 70, -40)])
def test_pads_meet_the_first_contacts_along_the_closing_lines(grippers_dir, turn):
    obj = load_object(ObjectSpec(source="builtin:box"))
    g0 = default_grasp(obj)
    R = Rotation.from_euler("xyz", turn, degrees=True)
    # the same grasp turned about the box's centre: the box is symmetric only for turn 0, so turn the mesh too
    mesh = obj.mesh.copy()
    mesh.apply_transform(np.block([[R.as_matrix(), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    turned = from_mesh(mesh, obj.mass, name="box", source="test")
    g = Grasp(gripper="two_finger", contacts=[tuple(R.apply(c)) for c in g0.contacts],
              closing=[tuple(R.apply(c)) for c in g0.closing], approach=tuple(R.apply(g0.approach)))
    geom = build_gripper(turned, g, "pad")
    p = place_hand(turned, g, geom, robotiq_model("two_finger"))
    centres, normals = _placed_faces(p)
    np.testing.assert_allclose(centres, first_contacts(geom), atol=1e-6)
    np.testing.assert_allclose(normals, np.array(g.closing), atol=1e-9)
    assert p.width_m == pytest.approx(0.06, abs=1e-6)
    # the fingers point along the approach: the pads lie farther along it than the base
    assert float((centres.mean(axis=0) - p.base_pose.position) @ np.array(g.approach)) > 0.12
    # the start opening is the contact width plus the clearance on each side
    start = np.linalg.norm(p.pad_centres_m[1] - p.pad_centres_m[0])
    assert start == pytest.approx(p.width_m + 2 * p.clearance_m, abs=1e-6)


def test_a_hand_that_would_start_inside_the_object_is_refused(grippers_dir):
    tall = load_object(ObjectSpec(source="builtin:box?size=0.06,0.06,0.40"))
    g = default_grasp(tall)  # through the CoM, top-down: the palm would sit inside the box's upper half
    geom = build_gripper(tall, g, "pad")
    with pytest.raises(UserError, match="collides with the object: .*robotiq_arg2f_base_link"):
        place_hand(tall, g, geom, robotiq_model("two_finger"))
    p = place_hand(tall, g, geom, robotiq_model("two_finger"), check_collision=False)
    assert "robotiq_arg2f_base_link" in colliding_links(tall, p)


def test_a_clear_grasp_has_no_colliding_link(grippers_dir):
    obj = load_object(ObjectSpec(source="builtin:box"))
    g = default_grasp(obj)
    p = place_hand(obj, g, build_gripper(obj, g, "pad"), robotiq_model("two_finger"), check_collision=False)
    assert colliding_links(obj, p) == []


def test_gripper_place_command(grippers_dir, capsys):
    from advgrasp_xsim.cli import run

    assert run(["gripper", "place", "--object", "builtin:box", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["model"] == "robotiq_2f85" and data["width_m"] == pytest.approx(0.06, abs=1e-6)
    assert run(["gripper", "place", "--object", "builtin:box?size=0.06,0.06,0.40"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "collides" in err[0]


def test_models_directory_errors_are_one_line(tmp_path, monkeypatch):
    from advgrasp_xsim.backends.robotiq.models import GRIPPERS_ENV, grippers_dir as find

    monkeypatch.setenv(GRIPPERS_ENV, str(tmp_path))
    with pytest.raises(UserError, match=GRIPPERS_ENV):
        find()


def test_unknown_gripper_model_is_a_user_error():
    from advgrasp_xsim.backends.registry import get_backend

    with pytest.raises(UserError, match="unknown gripper model"):
        get_backend("pybullet", gripper_model="allegro")


def test_the_three_finger_model_refuses_grasps_its_fingers_cannot_take(grippers_dir):
    from advgrasp_xsim.backends.robotiq.placement import three_finger_closing_directions

    dirs = three_finger_closing_directions(robotiq_model("three_finger"))
    # measured from the URDF: fingers 1 and 2 close side by side, the middle finger against them
    for d in dirs:
        assert float(d[0] @ d[1]) > np.cos(np.radians(5)) and float(d[0] @ d[2]) < -np.cos(np.radians(5))
    obj = load_object(ObjectSpec(source="builtin:box"))
    g = default_grasp(obj, "three_finger")  # 120 degrees apart
    with pytest.raises(UserError, match=r"within 2\.\d degrees of parallel.*120\.0 degrees apart"):
        place_hand(obj, g, build_gripper(obj, g, "pad"), robotiq_model("three_finger"))


@pytest.mark.parametrize("perm", [(0, 1, 2), (2, 0, 1), (1, 2, 0)])
def test_three_finger_pads_meet_the_contacts_in_any_finger_order(grippers_dir, perm):
    from advgrasp_xsim.backends.robotiq.placement import IK_TOL_M, side_by_side_three_finger_grasp

    obj = load_object(ObjectSpec(source="builtin:box"))
    g0 = side_by_side_three_finger_grasp(obj)
    g = Grasp(gripper="three_finger", contacts=[g0.contacts[i] for i in perm],
              closing=[g0.closing[i] for i in perm], approach=g0.approach)
    geom = build_gripper(obj, g, "pad")
    p = place_hand(obj, g, geom, robotiq_model("three_finger"))
    kin = UrdfKinematics(p.model)
    faces = kin.pad_faces(p.joints_contact)
    centres, normals = p.base_pose.apply(faces.centres_m), p.base_pose.rotate(faces.normals)
    first = first_contacts(geom)
    # model finger k (finger_1, finger_2, middle) sits on grasp finger grasp_finger[k]
    assert sorted(p.grasp_finger) == [0, 1, 2]
    assert p.grasp_finger[2] == perm.index(2)  # the lone finger is the middle one
    for k, gi in enumerate(p.grasp_finger):
        assert np.linalg.norm(centres[k] - first[gi]) <= IK_TOL_M
        assert float(normals[k] @ np.array(g.closing[gi])) > np.cos(np.radians(5))
    for name, q in {**p.joints_contact, **p.joints_start}.items():
        lo, hi = kin.joint_limits[name]
        assert lo - 1e-9 <= q <= hi + 1e-9, name
    # the start opens each finger back along its closing line
    start = p.base_pose.apply(kin.pad_faces(p.joints_start).centres_m)
    for k, gi in enumerate(p.grasp_finger):
        assert float((first[gi] - start[k]) @ np.array(g.closing[gi])) == pytest.approx(p.clearance_m, abs=2e-4)


def test_links_that_share_the_squeeze_are_named(grippers_dir):
    """On the conformance box (6 cm tall, pads at mid-height) the 2F-85's inner knuckles reach the box's top edges
    at the contact opening (measured in all three engines: the pads then carry almost nothing); 5 cm tall, only
    the pads touch."""
    for source, expected in (("builtin:box", ["left_inner_knuckle", "right_inner_knuckle"]),
                             ("builtin:box?size=0.06,0.1,0.05", [])):
        obj = load_object(ObjectSpec(source=source))
        g = default_grasp(obj)
        p = place_hand(obj, g, build_gripper(obj, g, "pad"), robotiq_model("two_finger"))
        assert sorted(p.links_at_contact) == expected
        assert any("share the squeeze" in n for n in p.notes) == bool(expected)
