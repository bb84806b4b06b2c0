"""Contact resolution against exact line-surface intersections on primitives."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

from advgrasp_xsim.contacts import FingerMissError, resolve_contacts, resolve_lines
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import load_object

BOX = load_object("builtin:box?size=0.06,0.1,0.06")


@given(y=st.floats(-0.045, 0.045), z=st.floats(-0.025, 0.025), x0=st.floats(-0.2, 0.2))
def test_box_lines_along_x_hit_the_side_faces(y, z, x0):
    # The given point may be anywhere on the line, even inside or beyond the object: the finger comes from outside.
    g = Grasp(contacts=[(x0 + 0.5, y, z), (x0 - 0.5, y, z)], closing=[(-1, 0, 0), (1, 0, 0)])
    c = resolve_contacts(BOX.mesh, g)
    np.testing.assert_allclose(c.points, [[0.03, y, z], [-0.03, y, z]], atol=1e-12)
    np.testing.assert_allclose(c.normals, [[-1, 0, 0], [1, 0, 0]], atol=1e-12)


@given(theta=st.floats(0, 2 * np.pi), phi=st.floats(0.2, np.pi - 0.2), offset=st.floats(0, 0.02))
def test_sphere_lines_hit_the_tessellated_sphere(theta, phi, offset):
    r = 0.04
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=r)
    d = -np.array([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)])
    perp = np.cross(d, [0, 0, 1.0])
    perp /= np.linalg.norm(perp)
    p = offset * perp
    c = resolve_lines(sphere, p[None], d[None])
    # exact intersection of the line p + t d with the sphere, entering side
    b = p @ d
    t = -b - np.sqrt(b * b - (p @ p - r * r))
    exact = p + t * d
    sagitta = r * (1 - np.cos(np.radians(3.0)))  # icosphere(4) facets span under ~3 degrees
    assert np.linalg.norm(c.points[0] - exact) < 3 * sagitta / max(np.cos(np.arcsin(offset / r)), 0.3)
    assert np.dot(c.normals[0], exact / r) < -0.99  # inward normal


def test_cylinder_side_and_cap_hits():
    cyl = load_object("builtin:cylinder?radius=0.03&height=0.12")
    c = resolve_lines(cyl.mesh, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
                      np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(c.points[0], [0, 0, 0.06], atol=1e-12)  # cap at the top, finger moving down
    np.testing.assert_allclose(c.normals[0], [0, 0, -1], atol=1e-9)
    assert c.points[1][0] == pytest.approx(0.03, abs=0.03 * (1 - np.cos(np.pi / 32)) + 1e-12)


def test_a_missing_finger_is_named():
    g = Grasp(contacts=[(0.03, 0, 0), (-0.03, 0.5, 0)], closing=[(-1, 0, 0), (1, 0, 0)])
    with pytest.raises(FingerMissError, match="finger 1") as err:
        resolve_contacts(BOX.mesh, g)
    assert err.value.finger == 1


def test_first_hit_is_the_near_side_of_a_concave_object():
    banana = load_object("builtin:banana?radius=0.018")
    lo, hi = banana.mesh.bounds
    # a vertical line through the middle of the arc meets the upper surface of the tube's lowest section
    c = resolve_lines(banana.mesh, np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, -1.0]]))
    assert c.points[0][2] == pytest.approx(lo[2] + 2 * 0.018, abs=1e-3)
    # a horizontal line at the height of the raised tips meets the near tip, not the far one
    for sign in (1.0, -1.0):
        c = resolve_lines(banana.mesh, np.array([[0.0, 0.0, hi[2] - 0.01]]), np.array([[sign, 0.0, 0.0]]))
        assert sign * c.points[0][0] < -0.05
