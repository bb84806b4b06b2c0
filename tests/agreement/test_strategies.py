"""The generators and helpers behind the agreement properties, without an engine: every generated case is a real
object and a grasp the gripper can execute, centred cases are centred, no-closure cases have GS = 0, and the
lift correction is the minimum-jerk profile's true peak acceleration."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from advgrasp_xsim.backends.base import TrialConfig, min_jerk
from advgrasp_xsim.backends.grippers import build_gripper
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.protocols.tolerances import lift_gravity, lift_tolerance_n, peak_lift_acceleration

from advgrasp_xsim.testing.checks import swing_to_rest_deg
from advgrasp_xsim.testing.strategies import CENTRED_M, cases, grasp_pairs, no_closure_cases

FAST = settings(max_examples=30, deadline=None)


def test_peak_lift_acceleration_is_the_min_jerk_peak():
    cfg = TrialConfig()
    t = np.linspace(0.0, cfg.lift_s, 200_001)
    z = cfg.lift_height_m * min_jerk(t / cfg.lift_s)
    a = np.gradient(np.gradient(z, t), t)
    assert peak_lift_acceleration(cfg) == pytest.approx(a.max(), rel=1e-4)
    assert peak_lift_acceleration(cfg) == pytest.approx(0.577, abs=1e-3)  # 5.77 h / T^2 for 0.1 m over 1 s
    assert lift_gravity(cfg) == pytest.approx(cfg.gravity_m_s2 + a.max(), rel=1e-6)


def test_lift_tolerance():
    assert lift_tolerance_n(20.0) == pytest.approx(2.0)
    assert lift_tolerance_n(3.0) == pytest.approx(0.5)


@FAST
@given(case=cases())
def test_cases_are_executable(case):
    obj = case.object()
    assert obj.mesh.contains(obj.com[None, :])[0]
    assert 0.2 <= obj.mass <= 2.0
    g = build_gripper(obj, case.grasp, "point")
    assert g.n_fingers == len(case.contacts_m)
    c = resolve_contacts(obj.mesh, case.grasp)
    # grasp lines meet face centres, so the contact normal is along the closing line; the exception is the second
    # and third finger of a three-finger grasp on the 32-face cylinder (120 degrees is 10.67 faces): 3.75 degrees
    cosines = np.einsum("ij,ij->i", c.normals, case.grasp.closing_array())
    limit = 3.76 if (case.shape == "cylinder" and case.gripper == "three_finger") else 1e-4
    assert np.all(cosines >= np.cos(np.radians(limit))), cosines


@FAST
@given(case=cases(centred=True))
def test_centred_cases_are_centred(case):
    obj = case.object()
    c = resolve_contacts(obj.mesh, case.grasp).points
    centre = c.mean(axis=0)
    if case.gripper == "two_finger":
        axis = (c[0] - c[1]) / np.linalg.norm(c[0] - c[1])
        assert abs(float((obj.com - centre) @ axis)) <= CENTRED_M * 1.01 + 1e-9
    else:
        assert np.all(np.abs(obj.com[:2]) <= CENTRED_M + 1e-9)


@FAST
@given(pair=grasp_pairs())
def test_pairs_share_object_and_contact_model(pair):
    a, b = pair
    assert (a.source, a.mass_kg, a.com_m, a.mu, a.gamma_m) == (b.source, b.mass_kg, b.com_m, b.mu, b.gamma_m)
    assert a.closing == b.closing


@FAST
@given(case=no_closure_cases())
def test_no_closure_cases_have_no_force_closure(case):
    m = evaluate_grasp(case.object(), case.grasp, case.contact_model)
    assert m.gs == 0.0 and not m.force_closure
    if case.gamma_m == 0.0:
        assert 0.0 <= swing_to_rest_deg(case) <= 180.0
