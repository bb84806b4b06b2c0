"""Parametric gripper geometry: starts, stroke and coupling preconditions, identical for every engine."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.backends.grippers import START_CLEARANCE_M, build_gripper
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import load_object


def test_box_fingers_start_clear_of_the_faces_symmetrically():
    obj = load_object("builtin:box")
    g = build_gripper(obj, default_grasp(obj), "point")
    assert g.n_fingers == 2
    starts = np.array([f.tip_start_m for f in g.fingers])
    assert np.allclose(np.abs(starts[:, 0]), 0.03 + START_CLEARANCE_M)
    assert np.allclose(g.lift_direction, [0, 0, 1])
    for f in g.fingers:
        R = f.rotation()
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)


def test_two_finger_needs_opposite_coaxial_lines_and_fits_the_stroke():
    obj = load_object("builtin:box")
    with pytest.raises(UserError, match="opposite"):
        build_gripper(obj, Grasp(contacts=[(0.03, 0, 0), (-0.03, 0, 0)], closing=[(-1, 0, 0), (0, 1, 0)]), "pad")
    with pytest.raises(UserError, match="apart"):
        build_gripper(obj, Grasp(contacts=[(0.03, 0.01, 0), (-0.03, -0.01, 0)], closing=[(-1, 0, 0), (1, 0, 0)]), "pad")
    wide = load_object("builtin:box?size=0.084,0.1,0.06")
    with pytest.raises(UserError, match="stroke"):
        build_gripper(wide, Grasp(contacts=[(0.042, 0, 0), (-0.042, 0, 0)]), "pad")


def test_three_finger_and_unknown_tip():
    obj = load_object("builtin:cylinder")
    g = build_gripper(obj, default_grasp(obj, "three_finger"), "pad")
    assert g.n_fingers == 3 and g.clearance_m == pytest.approx(START_CLEARANCE_M)
    with pytest.raises(UserError, match="fingertip"):
        build_gripper(obj, default_grasp(obj), "claw")  # type: ignore[arg-type]


def test_finger_never_starts_inside_the_collision_geometry():
    """Regression: a tip whose footprint holds only far-side vertices once started inside the object."""
    obj = load_object("builtin:banana")
    g = build_gripper(obj, default_grasp(obj), "point")
    for f in g.fingers:
        assert (f.contact_m - f.tip_start_m) @ f.closing >= START_CLEARANCE_M - 1e-9


def test_default_approach_of_a_two_finger_grasp_file():
    """Regression (core models.py): a grasp without `approach` crashed in approach_array (SVD shapes)."""
    g = Grasp(contacts=[(0.03, 0, 0), (-0.03, 0, 0)])
    assert np.allclose(g.approach_array(), [0, 0, -1])
