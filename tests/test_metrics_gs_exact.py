"""The closed-form two-contact epsilon quality equals qhull's facet offsets (today's GS) within 1e-9 relative: on a
hypothesis sample of two-contact grasps and on every grasp of the shipped suite (suites/advgrasp20.json)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.metrics.stability import CLOSURE_TOL, epsilon_quality, hull_epsilon_quality, two_prism_epsilon
from advgrasp_xsim.metrics.wrench import wrench_primitives
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object

REL = 1e-9
REPO = Path(__file__).resolve().parents[1]


def assert_same_gs(W: np.ndarray) -> float | None:
    closed = two_prism_epsilon(np.ascontiguousarray(W))
    hull = hull_epsilon_quality(W)
    assert epsilon_quality(W) == (hull if closed is None else (closed if closed > CLOSURE_TOL else 0.0))
    if closed is not None:
        fast = closed if closed > CLOSURE_TOL else 0.0
        assert fast == pytest.approx(hull, rel=REL, abs=1e-15), (fast, hull)
    return closed


unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)
point = st.tuples(*[st.floats(-0.06, 0.06)] * 3)


@settings(max_examples=300, deadline=None)
@given(p1=point, p2=point, n1=unit, n2=unit, com=point, opposed=st.booleans(), mu=st.floats(0.05, 1.5),
       gamma=st.floats(1e-4, 0.5), edges=st.sampled_from([3, 4, 6, 8, 12]),
       torque_scale=st.sampled_from([0.1, 1.0, 10.0]),
       approach=unit)
def test_closed_form_gs_equals_the_hull(p1, p2, n1, n2, com, opposed, mu, gamma, edges, torque_scale, approach):
    pts = np.array([p1, p2], float)
    nrm = np.array([n1, n2], float)
    if opposed:  # the grasps that matter: roughly antipodal, often in force closure
        nrm[1] = -nrm[0] + 0.3 * nrm[1]
        pts[1] = pts[0] - 0.08 * nrm[0] / np.linalg.norm(nrm[0]) + 0.1 * pts[1]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    W = wrench_primitives(pts, nrm, 0.2 * np.asarray(com), mu, gamma, edges, torque_scale,
                          reference=np.asarray(approach))
    assert_same_gs(W)


def test_closed_form_applies_to_exactly_opposed_contacts():
    """The box held across a face (exactly opposed normals, the attack's start) takes the closed form too."""
    pts = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    nrm = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    W = wrench_primitives(pts, nrm, np.array([0.0, 0.004, -0.002]), 0.6, 0.3, 8, reference=np.array([0, 0, -1.0]))
    assert assert_same_gs(W) is not None and epsilon_quality(W) > 0


def test_other_point_sets_go_to_the_hull():
    rng = np.random.default_rng(3)
    W = rng.normal(size=(32, 6))
    assert two_prism_epsilon(W) is None
    assert epsilon_quality(W) == hull_epsilon_quality(W)
    ang = np.radians([90, 210, 330])
    dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], 1)
    W3 = wrench_primitives(0.03 * dirs, -dirs, np.zeros(3), 0.5, 0.3, 8)  # three contacts: 48 points
    assert two_prism_epsilon(W3) is None and epsilon_quality(W3) == hull_epsilon_quality(W3) > 0


def _objects_dir() -> Path | None:
    d = Path(os.environ.get("ADVGRASP_OBJECTS", "/work/shared/objects"))
    return d if (d / "MANIFEST.json").exists() else None


@pytest.mark.skipif(_objects_dir() is None, reason="the scanned objects are not available (ADVGRASP_OBJECTS)")
def test_closed_form_gs_equals_the_hull_on_every_suite_grasp():
    from advgrasp_xsim.suite.model import load_suite

    suite = load_suite(REPO / "suites" / "advgrasp20.json")
    cm = ContactModel(mu=suite.settings["analytic_mu"], gamma=suite.settings["analytic_gamma_m"])
    checked = closed_form = 0
    for so in suite.objects:
        obj = load_object(so.source, _objects_dir())
        for sg in so.grasps:
            c = resolve_contacts(obj.mesh, sg.grasp)
            W = wrench_primitives(c.points, c.normals, obj.com, cm.mu, cm.gamma, cm.cone_edges, cm.torque_scale,
                                  reference=sg.grasp.approach_array())
            closed_form += assert_same_gs(W) is not None
            checked += 1
    assert checked == 300
    two_finger = sum(sg.grasp.gripper == "two_finger" for so in suite.objects for sg in so.grasps)
    assert closed_form == two_finger  # every two-finger grasp took the closed form
