"""The pad-aware attack objective: pad contact sets on hand-made geometry, seeded pose perturbations, and the
paper's point objective left exactly as it was."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import trimesh

from advgrasp_xsim.attack.fingertip import pad_axes, pad_contacts, perturbed_lines, vertex_face_incidence
from advgrasp_xsim.attack.run import AttackParams, run_attack
from advgrasp_xsim.backends.grippers import PAD_2F85_M
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics.lift import lift_capability
from advgrasp_xsim.objects import load_object

HALF_W, HALF_L = PAD_2F85_M[0] / 2, PAD_2F85_M[1] / 2
TOL = 0.0005


def _box():
    """The built-in 6 x 10 x 6 cm box (vertices on a grid on every face) and its default grasp (closing along x)."""
    obj = load_object("builtin:box")
    return obj, default_grasp(obj)


def _pad(mesh: trimesh.Trimesh, grasp, finger: int = 0):
    """Pad contact of one finger of `grasp` on `mesh`, with the surface normals of the mesh."""
    xt = np.ascontiguousarray(np.asarray(mesh.vertices, dtype=float).T)
    fn = np.asarray(mesh.face_normals) * np.asarray(mesh.area_faces)[:, None] * 2
    vn = (vertex_face_incidence(mesh.faces, len(mesh.vertices)) @ fn).T
    closing = grasp.closing_array()
    w, ln = pad_axes(closing, grasp.approach_array())
    i = slice(finger, finger + 1)
    return pad_contacts(xt, vn, grasp.contact_array()[i], closing[i], w[i], ln[i], HALF_W, HALF_L, TOL, 0.002)


def test_flat_face_patch_is_the_footprint_and_normal_the_faces():
    obj, grasp = _box()
    pc = _pad(obj.mesh, grasp)
    v = np.asarray(obj.mesh.vertices)
    # finger 0 closes along -x onto the face x = +0.03; its pad spans y (width) and z (length)
    expected = (np.isclose(v[:, 0], 0.03)) & (np.abs(v[:, 1]) <= HALF_W + 1e-12) & (np.abs(v[:, 2]) <= HALF_L + 1e-12)
    assert expected.sum() >= 9
    np.testing.assert_array_equal(pc.touching[0], expected)
    assert pc.flat[0]
    np.testing.assert_allclose(pc.normals[0], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pc.points[0], [0.03, 0.0, 0.0], atol=1e-9)
    assert pc.radius_m[0] > 0.005  # the patch is spread: torsion from the patch


def test_tilted_small_facet_inside_a_flat_face_pad_rests_on_the_flat_part():
    obj, grasp = _box()
    v = np.asarray(obj.mesh.vertices).copy()
    k = int(np.flatnonzero(np.isclose(v[:, 0], 0.03) & np.isclose(v[:, 1], 0.0) & np.isclose(v[:, 2], 0.0))[0])
    v[k, 0] -= 0.001  # a 1 mm dent where the closing line meets the face: the facets around it tilt
    mesh = trimesh.Trimesh(v, obj.mesh.faces, process=False)
    point = resolve_contacts(mesh, grasp)
    tilt_point = np.degrees(np.arccos(point.normals[0] @ grasp.closing_array()[0]))
    assert tilt_point > 5.0  # what the paper's objective sees
    pc = _pad(mesh, grasp)
    assert not pc.touching[0, k]
    assert pc.flat[0]
    np.testing.assert_allclose(pc.normals[0], grasp.closing_array()[0], atol=1e-12)
    assert abs(pc.first_m[0] - _pad(obj.mesh, grasp).first_m[0]) < 1e-12  # the pad still meets the face


def test_pad_on_a_tilted_face_touches_its_edge_with_the_faces_normal():
    obj, grasp = _box()
    v = np.asarray(obj.mesh.vertices).copy()
    right = v[:, 0] > 0
    v[right, 0] += 0.2 * v[right, 2]  # the face x = +0.03 now leans out toward +z (about 11 degrees)
    mesh = trimesh.Trimesh(v, obj.mesh.faces, process=False)
    pc = _pad(mesh, grasp)
    touched = np.asarray(mesh.vertices)[pc.touching[0]]
    np.testing.assert_allclose(touched[:, 2], HALF_L, atol=0.004)  # the pad's upper edge row only
    assert not pc.flat[0]
    face_inward = -np.array([1.0, 0.0, -0.2]) / np.linalg.norm([1.0, 0.0, -0.2])
    assert np.degrees(np.arccos(np.clip(pc.normals[0] @ face_inward, -1, 1))) < 1.0


def test_pose_perturbations_are_seeded_and_rigid():
    _, grasp = _box()
    a = perturbed_lines(grasp, 4, 0.002, 3.0, seed=7)
    b = perturbed_lines(grasp, 4, 0.002, 3.0, seed=7)
    c = perturbed_lines(grasp, 4, 0.002, 3.0, seed=8)
    for x, y in ((a.origins, b.origins), (a.closing, b.closing), (a.width, b.width)):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a.origins[1:], c.origins[1:])
    np.testing.assert_array_equal(a.origins[0], grasp.contact_array())  # pose 0 is the nominal grasp
    np.testing.assert_array_equal(a.closing[0], grasp.closing_array())
    assert a.n_poses == 5
    for k in range(1, 5):  # rigid: the fingers keep their distance and stay antiparallel
        d0 = np.linalg.norm(a.origins[0, 0] - a.origins[0, 1])
        assert abs(np.linalg.norm(a.origins[k, 0] - a.origins[k, 1]) - d0) < 1e-12
        assert a.closing[k, 0] @ a.closing[k, 1] == pytest.approx(-1.0, abs=1e-12)
        assert 0 < np.degrees(np.arccos(np.clip(a.closing[k, 0] @ a.closing[0, 0], -1, 1))) < 15


def _vertex_hash(mesh: trimesh.Trimesh) -> str:
    return hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes()).hexdigest()


def test_pad_attack_is_reproducible_and_differs_from_point():
    obj, grasp = _box()
    p = AttackParams(method="alc", seed=1, cycles=2, alpha=0.7, fingertip="pad")
    r1, m1 = run_attack(obj, grasp, p)
    r2, m2 = run_attack(obj, grasp, p)
    assert _vertex_hash(m1) == _vertex_hash(m2) and r1.lc_after == r2.lc_after
    _, m3 = run_attack(obj, grasp, p.model_copy(update={"fingertip": "point"}))
    assert _vertex_hash(m3) != _vertex_hash(m1)
    assert r1.lc_after <= r1.lc_before and r1.hausdorff <= 0.02 + 1e-9


#: sha256 of the adversarial vertices from the code before the pad objective existed (commit 5967bfe):
#: builtin:box, default grasp, seed 3, 2 cycles, alpha 0.8. The paper's path must stay bit for bit the same.
POINT_PINS = {"alc": "1c4b031a2837620b9717a34b1ff41d1c070670650b7afd586532fa57d2bc6725",
              "advgrasp": "f4816c8d8bd88e88f74718caf01c26909b81ea9cdb6dbedd2b8b33fb9c93508d"}


@pytest.mark.parametrize("method", sorted(POINT_PINS))
def test_point_fingertip_is_the_unchanged_paper_result(method):
    obj, grasp = _box()
    _, adv = run_attack(obj, grasp, AttackParams(method=method, seed=3, cycles=2, alpha=0.8, fingertip="point"))
    assert _vertex_hash(adv) == POINT_PINS[method]


def test_lift_accepts_one_torsional_length_per_contact():
    obj, grasp = _box()
    c = resolve_contacts(obj.mesh, grasp)
    com = np.array([0.0, 0.02, 0.0])  # off the grasp axis: torsion carries the gravity moment
    g = np.array([0.0, 0.0, -9.81])
    scalar, _ = lift_capability(c.points, c.normals, com, 1.0, g, 0.6, 0.003)
    same, _ = lift_capability(c.points, c.normals, com, 1.0, g, 0.6, np.array([0.003, 0.003]))
    more, _ = lift_capability(c.points, c.normals, com, 1.0, g, 0.6, np.array([0.003, 0.03]))
    assert same == pytest.approx(scalar, rel=1e-9)
    assert more > scalar * 1.2
