"""The classifier's geometry without torch: gripper frame, closing-region crop, depth camera, PointNetGPD labels."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.dnn.camera import grasp_camera, region_corners, render
from advgrasp_xsim.dnn.frame import (CLOSING_HALF_EXTENTS_M, GripperFrame, crop_closing_region, frame_from_axes,
                                     gripper_frame, resample)
from advgrasp_xsim.dnn.labels import label_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import load_object


def _rotated_frame(rng: np.random.Generator) -> GripperFrame:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 2] *= -1
    return GripperFrame(origin=rng.normal(size=3) * 0.1, rotation=q)


def test_crop_keeps_exactly_the_points_inside_the_closing_region_in_the_gripper_frame():
    rng = np.random.default_rng(3)
    frame = _rotated_frame(rng)
    h = CLOSING_HALF_EXTENTS_M
    inside = rng.uniform(-1, 1, size=(200, 3)) * h
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h * (1 - 1e-9)
    inside = np.vstack([inside, corners, np.zeros((1, 3))])
    # Outside: just beyond one face (1 mm), the rest of the coordinates inside, on every face.
    outside = []
    for axis in range(3):
        for sign in (-1, 1):
            p = rng.uniform(-1, 1, size=(20, 3)) * h
            p[:, axis] = sign * (h[axis] + 0.001)
            outside.append(p)
    outside = np.vstack(outside + [rng.uniform(-1, 1, size=(50, 3)) * 0.3 + [0.2, 0, 0]])
    cloud_g = np.vstack([inside, outside])
    perm = rng.permutation(len(cloud_g))
    cloud_obj = frame.to_object(cloud_g[perm])
    crop = crop_closing_region(cloud_obj, frame)
    assert len(crop) == len(inside)
    key = lambda a: a[np.lexsort(np.round(a, 9).T)]  # noqa: E731
    np.testing.assert_allclose(key(crop), key(inside), atol=1e-12)


def test_gripper_frame_of_a_box_grasp_puts_finger_0_at_plus_y_and_the_approach_along_x():
    obj = load_object("builtin:box")  # 6 x 10 x 6 cm
    grasp = default_grasp(obj)  # along x, top-down
    frame = gripper_frame(obj, grasp)
    contacts = resolve_contacts(obj.mesh, grasp).points
    np.testing.assert_allclose(frame.origin, contacts.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(frame.to_gripper(contacts), [[0, 0.03, 0], [0, -0.03, 0]], atol=1e-9)
    np.testing.assert_allclose(frame.rotation[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(frame.rotation.T @ frame.rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame.rotation) == pytest.approx(1.0)


def test_three_finger_grasps_and_approach_along_the_jaw_are_user_errors():
    obj = load_object("builtin:box")
    with pytest.raises(UserError, match="two-finger"):
        gripper_frame(obj, default_grasp(obj, "three_finger"))
    with pytest.raises(UserError, match="approach"):
        frame_from_axes(np.zeros(3), np.array([0, 1.0, 0]), np.array([0, 1.0, 0]))


def test_resample_is_seeded_and_exact_in_count():
    pts = np.arange(30, dtype=float).reshape(10, 3)
    a = resample(pts, np.random.default_rng(1), 750)
    b = resample(pts, np.random.default_rng(1), 750)
    assert a.shape == (750, 3) and np.array_equal(a, b)
    sub = resample(np.arange(3000, dtype=float).reshape(1000, 3), np.random.default_rng(1), 750)
    assert len(np.unique(sub[:, 0])) == 750  # without replacement when there are enough points


@pytest.mark.parametrize("source", ["builtin:box", "pybullet_data:random/5"])
def test_culled_ray_caster_gives_trimesh_s_first_hits(source):
    obj = load_object(source)
    frame = gripper_frame(obj, default_grasp(obj))
    cam = grasp_camera(frame)
    a = render(obj.mesh, cam, np.random.default_rng(0), roi=region_corners(frame), noise_m=0.0, caster="culled")
    b = render(obj.mesh, cam, np.random.default_rng(0), roi=region_corners(frame), noise_m=0.0, caster="trimesh")
    assert len(a) > 100 and a.shape == b.shape
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_the_camera_sees_one_side_with_depth_noise_of_the_stated_size():
    obj = load_object("builtin:box")  # faces at x = +-0.03
    frame = gripper_frame(obj, default_grasp(obj))
    cam = grasp_camera(frame)  # tilted toward finger 0, which touches the face x = +0.03
    exact = render(obj.mesh, cam, np.random.default_rng(0), roi=region_corners(frame), noise_m=0.0)
    crop = crop_closing_region(exact, frame)
    assert len(crop) > 50
    np.testing.assert_allclose(crop[:, 1], 0.03, atol=1e-9)  # only finger 0's contact face is in view
    noisy = render(obj.mesh, cam, np.random.default_rng(0), roi=region_corners(frame), noise_m=0.001)
    depth = lambda p: (p - cam.position) @ cam.rotation[:, 2]  # noqa: E731
    err = depth(noisy) - depth(exact)
    assert 0.0008 < float(np.std(err)) < 0.0012
    again = render(obj.mesh, cam, np.random.default_rng(0), roi=region_corners(frame), noise_m=0.001)
    assert np.array_equal(noisy, again)


def _box_line(angle_deg: float) -> Grasp:
    """A closing line through the box centre tilted by `angle_deg` from the x axis in the x-z plane."""
    a = np.radians(angle_deg)
    d = np.array([np.cos(a), 0.0, np.sin(a)])
    return Grasp(contacts=[tuple(0.01 * d), tuple(-0.01 * d)], closing=[tuple(-d), tuple(d)], approach=(0, 1.0, 0))


def test_labels_follow_the_friction_threshold_computed_by_hand():
    obj = load_object("builtin:box")
    # Opposite faces, line at angle a to both normals: force closure iff mu > tan(a) (the tilt lies along a cone
    # edge of the linearised cone, so the 8-edge cone is exact here). tan: 21 -> 0.38, 24 -> 0.45, 26 -> 0.49,
    # 28 -> 0.53, 40 -> 0.84; at 60 degrees the line meets the top and bottom faces, 30 degrees off their normals.
    for angle, mu_min, good in ((0.0, 0.4, True), (21.0, 0.4, True), (24.0, 0.45, True), (26.0, 0.5, True),
                                (28.0, 0.8, False), (40.0, 1.2, False), (60.0, 0.8, False)):
        g = _box_line(angle)
        lab = label_contacts(resolve_contacts(obj.mesh, g), obj.com, g.approach_array())
        assert lab.mu_min == mu_min and lab.good is good, angle
        assert (lab.epsilon > 0) == (mu_min is not None)


def test_a_grazing_line_on_a_sphere_is_never_force_closure_and_is_bad():
    obj = load_object("builtin:sphere?radius=0.035")
    for offset, mu_min in ((0.3, 0.4), (0.95, None)):  # normals at asin(offset) to the line: tan 0.31, tan 3.0
        y = offset * 0.035
        g = Grasp(contacts=[(0.01, y, 0), (-0.01, y, 0)], closing=[(-1, 0, 0), (1, 0, 0)], approach=(0, 0, -1.0))
        lab = label_contacts(resolve_contacts(obj.mesh, g), obj.com, g.approach_array())
        assert lab.mu_min == mu_min and lab.good is (mu_min is not None)


def test_the_training_data_is_the_same_for_the_same_seed():
    from advgrasp_xsim.dnn.data import build_dataset

    src = ["pybullet_data:random/4"]
    a = build_dataset(4, src, pool=20, per_class=3, views=2)
    b = build_dataset(4, src, pool=20, per_class=3, views=2)
    assert len(a.labels) > 0 and np.array_equal(a.clouds, b.clouds, equal_nan=True)
    assert np.array_equal(a.labels, b.labels)
    assert a.objects[0].candidates > 0 and a.clouds.shape[1:] == (2, 750, 3)
    assert not np.array_equal(a.clouds[:, 0], a.clouds[:, 1])  # two views: other poses, other points
