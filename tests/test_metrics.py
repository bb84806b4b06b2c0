"""Analytic metrics: closed forms, invariances, monotonicity, and agreement with slow reference solvers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from advgrasp_xsim.contacts import Contacts
from advgrasp_xsim.metrics import evaluate_grasp, metrics_for_contacts
from advgrasp_xsim.metrics.lift import lift_capability, max_disturbance, min_grip_force
from advgrasp_xsim.metrics.reference import (
    reference_epsilon_quality,
    reference_lift_capability,
    reference_min_grip_force,
)
from advgrasp_xsim.metrics.stability import epsilon_quality
from advgrasp_xsim.metrics.wrench import wrench_primitives
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec
from advgrasp_xsim.objects import load_object

G = 9.81
W = 0.06  # the box is held across its 6 cm side
BOX = load_object("builtin:box?size=0.06,0.1,0.06")
AXIS_GRASP = Grasp(contacts=[(W / 2, 0, 0), (-W / 2, 0, 0)])
GRAV = np.array([0.0, 0.0, -G])


def axis_contacts(w: float = W) -> Contacts:
    return Contacts(points=np.array([[w / 2, 0, 0], [-w / 2, 0, 0.0]]),
                    normals=np.array([[-1.0, 0, 0], [1.0, 0, 0]]), faces=np.array([0, 1]))


def test_closed_form_on_axis():
    m = evaluate_grasp(BOX, AXIS_GRASP, ContactModel(mu=0.6))
    assert m.min_grip_force_n == pytest.approx(G / (2 * 0.6), rel=1e-6)  # 8.175 N
    assert m.min_grip_force_n == pytest.approx(8.175, abs=1e-3)
    assert m.lc == pytest.approx(np.sqrt(2) * 0.6, rel=1e-6)  # 0.8485
    assert m.force_closure and m.gs > 0


@pytest.mark.parametrize("e", [-0.02, -0.01, 0.005, 0.01, 0.02])
def test_closed_form_com_along_axis(e):
    obj = load_object(ObjectSpec(source="builtin:box?size=0.06,0.1,0.06", com=(e, 0, 0)))
    m = evaluate_grasp(obj, AXIS_GRASP)
    assert m.min_grip_force_n == pytest.approx(G * (0.5 + abs(e) / W) / 0.6, rel=1e-6)


@given(d=st.floats(0.0, 0.04), gamma=st.floats(0.001, 0.5), mu=st.floats(0.2, 1.2))
def test_closed_form_com_off_axis_needs_torsion(d, gamma, mu):
    # Gravity torque about the grasp axis (m g d) is carried by torsion at both fingers: 2 gamma f_n >= m g d.
    com = np.array([0.0, d, 0.0])
    f, _ = min_grip_force(axis_contacts().points, axis_contacts().normals, com, 1.0, GRAV, mu, gamma)
    assert f == pytest.approx(max(G / (2 * mu), G * d / (2 * gamma)), rel=1e-5)


def test_three_finger_closed_form():
    ang = np.radians([90, 210, 330])
    dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], 1)
    c = Contacts(points=0.03 * dirs, normals=-dirs, faces=np.arange(3))
    m = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel(mu=0.5))
    assert m.min_grip_force_n == pytest.approx(G / (3 * 0.5), rel=1e-6)
    assert m.lc == pytest.approx(np.sqrt(3) * 0.5, rel=1e-6)
    assert m.force_closure


def random_rigid(data_rot, data_t):
    return Rotation.from_rotvec(np.asarray(data_rot)), np.asarray(data_t)


vec3 = st.tuples(*[st.floats(-1.0, 1.0)] * 3)
small3 = st.tuples(*[st.floats(-0.2, 0.2)] * 3)


@given(rotvec=vec3, t=small3, y=st.floats(-0.03, 0.03), z=st.floats(-0.02, 0.02),
       com=st.tuples(st.floats(-0.02, 0.02), st.floats(-0.03, 0.03), st.floats(-0.02, 0.02)))
def test_metrics_invariant_under_rigid_motion(rotvec, t, y, z, com):
    R, t = random_rigid(rotvec, t)
    obj = load_object(ObjectSpec(source="builtin:box?size=0.06,0.1,0.06", com=com))
    grasp = Grasp(contacts=[(0.05, y, z), (-0.05, y, z)], closing=[(-1, 0, 0), (1, 0, 0)], approach=(0, 0, -1))
    before = evaluate_grasp(obj, grasp, gravity=GRAV)
    moved_mesh = obj.mesh.copy()
    moved_mesh.apply_transform(np.block([[R.as_matrix(), t[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
    moved = obj.with_mesh(moved_mesh)
    moved.com = R.apply(obj.com) + t
    moved_grasp = Grasp(contacts=[tuple(R.apply(p) + t) for p in grasp.contact_array()],
                        closing=[tuple(R.apply(d)) for d in grasp.closing_array()],
                        approach=tuple(R.apply(grasp.approach_array())))
    after = evaluate_grasp(moved, moved_grasp, gravity=R.apply(GRAV))
    assert after.lc == pytest.approx(before.lc, rel=1e-5, abs=1e-9)
    assert after.gs == pytest.approx(before.gs, rel=1e-6, abs=1e-9)
    assert after.min_grip_force_n == pytest.approx(before.min_grip_force_n, rel=1e-5)


@given(mass=st.floats(0.05, 20.0), e=st.floats(-0.02, 0.02), d=st.floats(0, 0.03))
def test_min_grip_force_proportional_to_mass_and_lc_independent(mass, e, d):
    c = axis_contacts()
    com = np.array([e, d, 0.0])
    f1, _ = min_grip_force(c.points, c.normals, com, 1.0, GRAV, 0.6, 0.01)
    fm, _ = min_grip_force(c.points, c.normals, com, mass, GRAV, 0.6, 0.01)
    assert fm == pytest.approx(mass * f1, rel=1e-5)
    l1, _ = lift_capability(c.points, c.normals, com, 1.0, GRAV, 0.6, 0.01)
    lm, _ = lift_capability(c.points, c.normals, com, mass, GRAV, 0.6, 0.01)
    assert lm == pytest.approx(l1, rel=1e-5)


normal_tilt = st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))


@given(mu1=st.floats(0.1, 1.0), factor=st.floats(1.0, 2.0), tilt1=normal_tilt, tilt2=normal_tilt,
       gamma=st.floats(0.0, 0.4), com=small3.map(lambda v: tuple(0.1 * np.asarray(v))))
def test_lc_and_gs_do_not_decrease_with_mu(mu1, factor, tilt1, tilt2, gamma, com):
    pts = np.array([[0.03, 0, 0], [-0.03, 0.0, 0.0]])
    nrm = np.array([[-1, *tilt1], [1, *tilt2]], float)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    c = Contacts(points=pts, normals=nrm, faces=np.arange(2))
    a = metrics_for_contacts(c, np.asarray(com), 1.0, ContactModel(mu=mu1, gamma=gamma))
    b = metrics_for_contacts(c, np.asarray(com), 1.0, ContactModel(mu=mu1 * factor, gamma=gamma))
    assert b.lc >= a.lc * (1 - 1e-6) - 1e-9
    assert b.gs >= a.gs * (1 - 1e-6) - 1e-9


def test_no_closure_and_no_balance_give_zero():
    # both fingers push the same way: nothing balances gravity, no force closure
    c = Contacts(points=np.array([[0.03, 0, 0], [0.03, 0.02, 0.0]]),
                 normals=np.array([[-1.0, 0, 0], [-1.0, 0, 0]]), faces=np.arange(2))
    m = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel())
    assert m.lc == 0 and m.gs == 0 and not m.force_closure and m.min_grip_force_n is None


def test_no_torsion_two_fingers_lifts_but_has_no_closure():
    m = metrics_for_contacts(axis_contacts(), np.zeros(3), 1.0, ContactModel(gamma=0.0))
    assert m.gs == 0 and not m.force_closure  # no wrench can twist about the grasp axis
    assert m.lc == pytest.approx(np.sqrt(2) * 0.6, rel=1e-6)


def test_low_friction_fails_to_hold_a_tilted_pair():
    # normals tilted 30 degrees upward (a wedge narrowing downward squeezes the object out) with mu < tan 30.
    tilt = np.radians(30)
    nrm = np.array([[-np.cos(tilt), 0, -np.sin(tilt)], [np.cos(tilt), 0, -np.sin(tilt)]])
    c = Contacts(points=np.array([[0.03, 0, 0], [-0.03, 0, 0.0]]), normals=nrm, faces=np.arange(2))
    held = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel(mu=0.7))
    dropped = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel(mu=0.3))
    assert held.min_grip_force_n is not None
    assert dropped.gs == 0  # mu below tan(30 deg): the cones do not overlap


contact_sets = st.integers(2, 3).flatmap(
    lambda n: st.tuples(
        st.just(n),
        st.lists(st.tuples(*[st.floats(-0.05, 0.05)] * 3), min_size=n, max_size=n),
        st.lists(st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.2), min_size=n, max_size=n),
    )
)


@given(cs=contact_sets, mu=st.floats(0.2, 1.0), gamma=st.floats(0.0, 0.3))
def test_fast_metrics_agree_with_reference(cs, mu, gamma):
    n, pts, nrm = cs
    pts = np.asarray(pts)
    # normals pointing roughly inward (toward the centroid) so that some sets hold
    nrm = np.asarray(nrm) / np.linalg.norm(nrm, axis=1, keepdims=True)
    inward = pts.mean(0) - pts
    flip = np.einsum("ij,ij->i", nrm, inward) < 0
    nrm[flip] *= -1
    com = np.zeros(3)
    lc, _ = lift_capability(pts, nrm, com, 1.0, GRAV, mu, gamma)
    assert lc == pytest.approx(reference_lift_capability(pts, nrm, com, 1.0, GRAV, mu, gamma), rel=1e-4, abs=1e-6)
    f, _ = min_grip_force(pts, nrm, com, 1.0, GRAV, mu, gamma)
    f_ref = reference_min_grip_force(pts, nrm, com, 1.0, GRAV, mu, gamma)
    if np.isfinite(f_ref) and f_ref < 1e4:
        assert f == pytest.approx(f_ref, rel=1e-4)
    Wp = wrench_primitives(pts, nrm, com, mu, gamma, 8)
    assert epsilon_quality(Wp) == pytest.approx(reference_epsilon_quality(Wp), rel=1e-6, abs=1e-9)


def test_gs_grows_with_torque_scale_only_through_torques():
    c = axis_contacts()
    base = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel(torque_scale=1.0))
    scaled = metrics_for_contacts(c, np.zeros(3), 1.0, ContactModel(torque_scale=10.0))
    assert scaled.gs != pytest.approx(base.gs)
    assert scaled.lc == pytest.approx(base.lc)  # LC uses physical torques


def test_gravity_direction_is_honoured():
    # gravity along the grasp axis is carried by the normal force of one finger alone
    m = evaluate_grasp(BOX, AXIS_GRASP, gravity=(-G, 0, 0))
    assert m.min_grip_force_n == pytest.approx(G, rel=1e-5)


@given(mu=st.floats(0.2, 1.2), grip=st.floats(10, 100), mass=st.floats(0.1, 3.0))
def test_max_disturbance_closed_forms(mu, grip, mass):
    # Two opposing fingers each squeezing with at most `grip`: the friction budget is 2 mu grip.
    c = axis_contacts()
    dirs = np.array([[0, 0, 1.0], [0, 0, -1.0], [0, 1.0, 0]])
    up, down, side = max_disturbance(c.points, c.normals, np.zeros(3), mass, GRAV, mu, 0.3, grip, dirs)
    budget = 2 * mu * grip
    if budget < mass * G:  # gravity alone is not held: negative values say how much help along d is needed
        assert side == -np.inf
        assert up == pytest.approx(budget + mass * G, rel=1e-5)
        assert down == pytest.approx(budget - mass * G, rel=1e-5) and down < 0
        return
    assert up == pytest.approx(budget + mass * G, rel=1e-5)
    assert down == pytest.approx(budget - mass * G, rel=1e-5, abs=1e-6)
    assert side == pytest.approx(np.sqrt(budget**2 - (mass * G) ** 2), rel=1e-5, abs=1e-6)


def test_max_disturbance_consistent_with_min_grip_force():
    # at exactly the minimal grip force, nothing more can be resisted downward
    c = axis_contacts()
    f, _ = min_grip_force(c.points, c.normals, np.zeros(3), 1.0, GRAV, 0.6, 0.3)
    (down,) = max_disturbance(c.points, c.normals, np.zeros(3), 1.0, GRAV, 0.6, 0.3, f, np.array([[0, 0, -1.0]]))
    assert abs(down) < 1e-4


def test_a_normal_tilted_by_exactly_the_friction_angle_cannot_balance():
    """On the edge of feasibility (tan(tilt) = mu, gamma 0) the forces needed diverge and Clarabel stalls rather
    than certifying anything (found by hypothesis in test_lc_and_gs_do_not_decrease_with_mu): the edge must read
    as its limit from below (no balance), and just above it a finite force exists."""
    pts = np.array([[0.03, 0, 0], [-0.03, 0.0, 0.0]])
    nrm = np.array([[-1, 0.0, 0.0], [1, 0.25, 0.0]], float)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    edge = metrics_for_contacts(Contacts(points=pts, normals=nrm, faces=np.arange(2)), np.zeros(3), 1.0,
                                ContactModel(mu=0.25, gamma=0.0))
    assert edge.lc == 0 and edge.min_grip_force_n is None
    below, _ = lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 0.25 * (1 - 1e-3), 0.0)
    above, _ = lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 0.25 * (1 + 1e-3), 0.0)
    assert below == 0 and 0 < above < 0.05
