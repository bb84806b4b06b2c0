"""What geometry decides before the SOCP (metrics.lift: axis_structure, MOMENT_RTOL), the SOCP's units, and what a
stalled or unverifiable solve gives: the edge cases the monotonicity property found, as regression tests."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest

from advgrasp_xsim.contacts import Contacts
from advgrasp_xsim.metrics import lift, metrics_for_contacts
from advgrasp_xsim.metrics.lift import (
    MOMENT_RTOL,
    BalanceSolverError,
    axis_structure,
    grasp_units,
    gravity_wrench,
    lift_capability,
    max_disturbance,
    min_grip_force,
)
from advgrasp_xsim.metrics.reference import reference_lift_capability, reference_min_grip_force
from advgrasp_xsim.models import ContactModel

GRAV = np.array([0.0, 0.0, -9.81])
PTS = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])


def tilted(tan: float = 0.25) -> np.ndarray:
    """Inward normals across x, the second tilted in y so that tan(tilt) = `tan` (the friction angle at mu = tan)."""
    nrm = np.array([[-1.0, 0.0, 0.0], [1.0, tan, 0.0]])
    return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def test_the_found_case_com_12_nm_off_the_axis_at_the_friction_angle():
    """The example `test_lc_and_gs_do_not_decrease_with_mu` found: tilt exactly at the friction angle, CoM 12 nm off
    the contact axis, gamma 0. Without torsion nothing resists gravity's moment about the axis (m g 12 nm), so no mu
    balances it: LC 0 at mu 0.25, at 0.2500001 (a hair above the edge, where Clarabel used to stall) and at 0.5,
    where Clarabel used to return a 2,100 N 'balance' at 0.25 and prove infeasibility at 0.5."""
    com = np.array([0.0, 12e-9, 0.0])
    for mu in (0.25, 0.2500001, 0.5):
        m = metrics_for_contacts(Contacts(points=PTS, normals=tilted(), faces=np.arange(2)), com, 1.0,
                                 ContactModel(mu=mu, gamma=0.0))
        assert m.lc == 0.0 and m.min_grip_force_n is None and m.gs == 0.0, mu
    # along y a push has no moment about the axis either: nothing helps; along z only a push of exactly m g at the
    # CoM (which removes gravity and its moment) balances, so that is the largest one
    side, up = max_disturbance(PTS, tilted(), com, 1.0, GRAV, 0.5, 0.0, 50.0, np.array([[0, 1.0, 0], [0, 0, 1.0]]))
    assert side == -np.inf and up == pytest.approx(9.81, rel=1e-6)


def test_geometry_decides_before_any_solve(monkeypatch):
    def no_solver(*args, **kwargs):
        raise AssertionError("a solver was built for a case geometry decides")

    monkeypatch.setattr(clarabel, "DefaultSolver", no_solver)
    for com in ([0.0, 12e-9, 0.0], [0.01, 0.002, -0.003]):
        assert lift_capability(PTS, tilted(0.1), np.array(com), 1.0, GRAV, 0.8, 0.0)[0] == 0.0
        assert min_grip_force(PTS, tilted(0.1), np.array(com), 1.0, GRAV, 0.8, 0.0)[0] == np.inf


@pytest.mark.parametrize("width", [0.05, 0.5])
def test_the_moment_tolerance_is_relative_to_weight_and_width(width):
    """The same relative offset of the CoM from the axis is decided the same way for a 5 cm and a 50 cm grasp:
    above MOMENT_RTOL L no balance, below it the offset counts as zero (LC as on the axis)."""
    pts = PTS * width / 0.06
    nrm = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    on_axis, _ = lift_capability(pts, nrm, np.zeros(3), 2.0, GRAV, 0.6, 0.0)
    assert on_axis == pytest.approx(np.sqrt(2) * 0.6, rel=1e-6)
    below, _ = lift_capability(pts, nrm, np.array([0.0, 0.3 * MOMENT_RTOL * width, 0.0]), 2.0, GRAV, 0.6, 0.0)
    above, _ = lift_capability(pts, nrm, np.array([0.0, 3 * MOMENT_RTOL * width, 0.0]), 2.0, GRAV, 0.6, 0.0)
    assert below == on_axis and above == 0.0


def test_a_moment_along_gravity_is_not_about_the_axis():
    """A CoM off the axis along gravity has no moment about it: still balanced (and equal to the reference)."""
    com = np.array([0.0, 0.0, 0.01])
    lc, _ = lift_capability(PTS, tilted(0.1), com, 1.0, GRAV, 0.6, 0.0)
    assert lc == pytest.approx(reference_lift_capability(PTS, tilted(0.1), com, 1.0, GRAV, 0.6, 0.0), rel=1e-6)
    assert lc > 0


def test_structure_cases():
    units = grasp_units(PTS, gravity_wrench(1.0, GRAV))
    assert units.force_n == pytest.approx(9.81) and units.length_m == pytest.approx(0.06)
    axial = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    in_plane = np.array([[0.0, 1.0, 0.0], [0.0, -0.6, 0.8]])  # both normal to the contact line
    assert axis_structure(PTS, axial, np.zeros(2), units) is not None  # two contacts without torsion
    assert axis_structure(PTS, axial, np.full(2, 0.01), units) is None  # torsion along the line resists it
    assert axis_structure(PTS, in_plane, np.full(2, 0.01), units) is not None  # normals in the normal plane
    three = np.array([[0.03, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    assert axis_structure(three, np.tile([0.0, 1.0, 0.0], (3, 1)), np.zeros(3), units) is not None  # collinear
    bent = three + np.array([[0.0, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 0.0]])
    assert axis_structure(bent, np.tile([0.0, 1.0, 0.0], (3, 1)), np.zeros(3), units) is None


def test_normals_in_one_plane_cannot_hold_a_moment_about_the_line_even_with_torsion():
    """Normals all perpendicular to the contact line: torsion acts about those normals, never about the line."""
    pts = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, 0.0]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])  # all pushing up, normal to x
    com_off = np.array([0.0, 0.005, 0.0])  # gravity's moment about the x line: m g 5 mm
    assert lift_capability(pts, nrm, com_off, 1.0, GRAV, 0.5, 0.05)[0] == 0.0
    on = lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 0.5, 0.05)[0]
    assert on == pytest.approx(reference_lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 0.5, 0.05), rel=1e-6)


@pytest.mark.parametrize("mu", [0.25, 0.2500001])
def test_at_and_a_hair_above_the_friction_angle_on_the_axis(mu):
    """CoM on the axis: exactly at the edge (a stall) reads as its limit from below (no balance); a hair above,
    the huge but finite force the reference finds (or the same edge answer if the solver cannot tell), never an
    error or an unverified value."""
    f, sol = min_grip_force(PTS, tilted(), np.zeros(3), 1.0, GRAV, mu, 0.0)
    if mu == 0.25:
        assert f == np.inf and sol is None
    else:
        assert f == np.inf or f == pytest.approx(reference_min_grip_force(PTS, tilted(), np.zeros(3), 1.0, GRAV, mu,
                                                                          0.0), rel=1e-5)


def test_scaling_makes_lc_independent_of_size_and_weight():
    nrm = tilted(0.1)
    com = np.array([0.002, 0.004, -0.001])
    base, _ = lift_capability(PTS, nrm, com, 1.0, GRAV, 0.6, 0.002)
    for k, mass in ((10.0, 0.05), (0.1, 40.0)):
        lc, _ = lift_capability(PTS * k, nrm, com * k, mass, GRAV, 0.6, 0.002 * k)
        assert lc == pytest.approx(base, rel=1e-7)
        f, _ = min_grip_force(PTS * k, nrm, com * k, mass, GRAV, 0.6, 0.002 * k)
        assert f == pytest.approx(mass * min_grip_force(PTS, nrm, com, 1.0, GRAV, 0.6, 0.002)[0], rel=1e-7)


def test_an_unverifiable_solution_is_never_returned(monkeypatch):
    """A 'solved' status whose forces do not balance the load is not a value: with both attempts returning one
    and the edge test failing, the one-line error says why."""

    class Fake:
        status = clarabel.SolverStatus.Solved
        x = np.ones(9)

    class FakeSolver:
        def __init__(self, *args):
            pass

        def solve(self):
            return Fake()

    monkeypatch.setattr(clarabel, "DefaultSolver", FakeSolver)
    lift._template.cache_clear()
    try:
        with pytest.raises(BalanceSolverError, match="does not balance the load") as err:
            lift_capability(PTS, tilted(0.1), np.zeros(3), 1.0, GRAV, 0.6, 0.01)
        assert "\n" not in str(err.value)
    finally:
        lift._template.cache_clear()


H = 0.03125  # the found contacts lie 31.25 mm above the CoM
SIDE_CASES = [  # (offset of the second contact from the first, its inward normal, gamma)
    (np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), 0.25),  # pushing sideways, along the offset
    (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.0),  # pushing up beside the first
    (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), 0.0),  # pushing across the offset
]


def near_pair(spacing: float, offset: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A contact pushing up at (0, 0, H) above the CoM, a second one `spacing` m from it."""
    pts = np.array([[0.0, 0.0, H], [0.0, 0.0, H]]) + np.outer([0.0, spacing], offset)
    return pts, np.stack([np.array([0.0, 0.0, 1.0]), normal])


@pytest.mark.parametrize("spacing", [1e-14, 1e-12, 1e-9, 1e-7, 1e-5])
@pytest.mark.parametrize("case", range(len(SIDE_CASES)))
def test_contacts_picometres_apart_are_two_contacts(spacing, case):
    """The two examples `test_fast_metrics_agree_with_reference` found (the first two cases at 1 pm, mu 1) and their
    neighbours. The CoM is straight below the first contact; whatever the second one carries has a moment about the
    first that nothing else resists (its friction along z about y, its normal force about z or x), so the first
    carries m g alone: LC 1, grip force m g, at any spacing. Posed with moments about the CoM, 31 mm away, that
    moment was 3e-11 of the coefficients, below the solver's tolerance: the reference shared the load (LC 1.414, grip
    m g / 2) and the fast path found forces it could not verify (an error)."""
    offset, normal, gamma = SIDE_CASES[case]
    pts, nrm = near_pair(spacing, offset, normal)
    lc, _ = lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, gamma)
    f, _ = min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, gamma)
    assert lc == pytest.approx(1.0, rel=1e-7) and f == pytest.approx(9.81, rel=1e-7)
    assert reference_lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, gamma) == pytest.approx(1.0, rel=1e-6)
    assert reference_min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, gamma) == pytest.approx(9.81, rel=1e-6)


@pytest.mark.parametrize("spacing", [1e-16, 1.1754943508222875e-38, 5e-324])
def test_contacts_within_a_femtometre_are_one_point(spacing):
    """Below LINE_RTOL MIN_WIDTH_M (1e-15 m) the two contacts are one point: both pushing up there share the load
    (LC sqrt 2, grip m g / 2) in the fast path and in the reference, and nothing overflows (the smallest normal float
    and the smallest subnormal as spacing)."""
    pts, nrm = near_pair(spacing, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    lc, _ = lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.0)
    f, _ = min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.0)
    assert lc == pytest.approx(np.sqrt(2), rel=1e-7) and f == pytest.approx(9.81 / 2, rel=1e-7)
    assert reference_lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.0) == pytest.approx(lc, rel=1e-6)


@pytest.mark.parametrize("k", [1e-9, 1e-11])
def test_a_grasp_picometres_wide_has_the_lc_of_its_enlargement(k):
    """Moments about a contact and each moment row in units of its own lever arms: a 6 cm grasp shrunk to 60 pm (its
    CoM and gamma too) keeps its LC and, per kg, its grip force; the line tests are relative to the width itself."""
    nrm = tilted(0.1)
    com = np.array([0.002, 0.004, -0.001])
    for gamma in (0.002, 0.0):
        base, _ = lift_capability(PTS, nrm, com, 1.0, GRAV, 0.6, gamma)
        lc, _ = lift_capability(PTS * k, nrm, com * k, 1.0, GRAV, 0.6, gamma * k)
        assert lc == pytest.approx(base, rel=1e-7), gamma
        assert lc == pytest.approx(reference_lift_capability(PTS * k, nrm, com * k, 1.0, GRAV, 0.6, gamma * k),
                                   rel=1e-6)


@pytest.mark.parametrize("where, normals, mu, gamma", [
    ((0.0, 0.0, 0.0), [(1.0, 0.0, 0.0), (1.0, 0.0, -5e-324)], 0.9282391493853237, 0.1850518348881717),
    ((0.0, 0.03125, 0.0), [(0.0, 1.0, 0.0), (-1.5356725572452478e-95 / np.sqrt(2), 1 / np.sqrt(2), 1 / np.sqrt(2))],
     1.0, 0.21875),
    ((0.0, 0.0, 0.0), [(0.0, 1.0, 0.0), (1.0, 0.0, 0.0)], 1.0, 0.0),
])
def test_coincident_contacts_the_property_found(where, normals, mu, gamma):
    """Three more examples of `test_fast_metrics_agree_with_reference` (seed 1): two contacts at one point, which
    no forces there can balance (both pushing +x; +y and +y+z 31 mm from the CoM, whose moment about x only a torsion
    1e-95 along x could carry; +y and +x, where friction cancels the other's push with nothing left for the weight).
    Before: a moment row scaled up by 1e91 (the fast path stalled), a torsion coefficient 1e-318 inverted (the
    reference overflowed), and the last one, infeasible only in the limit of infinite forces, stalled the reference.
    Now all read no balance in both."""
    pts = np.array([where, where])
    nrm = np.array(normals)
    assert lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, mu, gamma)[0] == 0.0
    assert min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, mu, gamma)[0] == np.inf
    assert reference_lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, mu, gamma) == 0.0
    assert reference_min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, mu, gamma) == np.inf


def _inward(pts: list, nrm: list) -> tuple[np.ndarray, np.ndarray]:
    """The property's contacts: unit normals, flipped to point toward the contacts' centroid."""
    p, n = np.array(pts, dtype=float), np.array(nrm, dtype=float)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[np.einsum("ij,ij->i", n, p.mean(0) - p) < 0] *= -1
    return p, n


@pytest.mark.parametrize("pts, nrm, mu, gamma, lc", [
    ([(1e-12, 0, 0), (0, 0, 0)], [(-0.5, 0.25, 1.0), (-0.5, 0.25, 0.75)], 0.5, 0.1875, 0.0),
    ([(1e-12, 0, 0), (0, 0, 0)], [(0.0, 0.25, 0.5), (-1.0, 0.0, 1.0)], 1.0, 0.125, 0.0),
    ([(0, 0, 0), (0, 0, 1e-12)], [(0.0, 0.0, 1.0), (1.0, 1.0, 0.0)], 1.0, 0.25, 1.0),
])
def test_torsion_a_hundred_billion_times_the_lever_arms(pts, nrm, mu, gamma, lc):
    """Seed 2's second round: contacts 1 pm apart with gamma 0.1 to 0.25 m. Two contacts twist only in the plane of
    their normals; about that plane's normal only the 1 pm lever arms balance a moment, an equation that in world
    axes sat beside torsion terms 1e11 times larger (the reference gave LC 0 with a finite grip force, or shared the
    load; the fast path stalled). In `torsion_frame` it is one row: the first two have no balance (their weight's
    1 pm moment about that normal needs forces the cones cannot give; checked by hand in well-scaled units), in the
    third the contact below the CoM carries m g alone."""
    p, n = _inward(pts, nrm)
    assert lift_capability(p, n, np.zeros(3), 1.0, GRAV, mu, gamma)[0] == pytest.approx(lc, rel=1e-7)
    assert reference_lift_capability(p, n, np.zeros(3), 1.0, GRAV, mu, gamma) == pytest.approx(lc, rel=1e-6)
    f_ref = reference_min_grip_force(p, n, np.zeros(3), 1.0, GRAV, mu, gamma)
    if lc:
        assert min_grip_force(p, n, np.zeros(3), 1.0, GRAV, mu, gamma)[0] == pytest.approx(9.81, rel=1e-7)
        assert f_ref == pytest.approx(9.81, rel=1e-6)
    else:
        assert min_grip_force(p, n, np.zeros(3), 1.0, GRAV, mu, gamma)[0] == np.inf and f_ref == np.inf


def test_the_reference_asks_a_second_solver_where_clarabel_fails():
    """Three contacts whose balance Clarabel (through cvxpy) neither solves nor refutes, not on the edge of mu
    either: SCS certifies what the fast path finds, no balance."""
    p, n = _inward([(0.0, 0.03125, 0.046875), (0.0, 1e-07, 0.0), (0.03125, 0.0, 0.0)],
                   [(0.0, 1.0, 0.25), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)])
    assert lift_capability(p, n, np.zeros(3), 1.0, GRAV, 0.5, 0.0)[0] == 0.0
    assert reference_lift_capability(p, n, np.zeros(3), 1.0, GRAV, 0.5, 0.0) == 0.0


def test_a_moment_no_contact_can_exert_is_decided_by_geometry():
    """Seed 2's third round: two contacts at one point 31 mm beside the CoM with one normal: their torsion acts about
    one axis, nothing exerts a moment about the other two, and the weight has one about them: no balance, decided
    before any solve (Clarabel used to stop with InsufficientProgress); a push of m g up at the CoM still helps."""
    pts = np.array([[0.0, 0.03125, 0.0], [0.0, 0.03125, 0.0]])
    nrm = np.tile(np.array([1.0, 1.0, 1.0]) / np.sqrt(3), (2, 1))
    assert lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.125)[0] == 0.0
    assert min_grip_force(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.125)[0] == np.inf
    assert reference_lift_capability(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.125) == 0.0
    up, side = max_disturbance(pts, nrm, np.zeros(3), 1.0, GRAV, 1.0, 0.125, 50.0, np.array([[0, 0, 1.0], [1.0, 0, 0]]))
    assert up == pytest.approx(9.81, rel=1e-6) and side == -np.inf


@pytest.mark.xfail(strict=True, reason="open: a false certificate of infeasibility (docs/AGREEMENT.md)")
@pytest.mark.parametrize("z, n1, mu", [(-0.0037313017373779983, (0.0, 0.0, 1.0), 0.91015625),
                                       (-0.00390625, (0.0, 0.0, -0.3040872790701491), 0.9096572802094176)])
def test_seed_3_a_false_certificate_of_infeasibility(z, n1, mu):
    """Seed 3 of `test_fast_metrics_agree_with_reference`: feasible (the reference and the fast path's other objective
    find forces), but one of the fast path's two solves is certified infeasible. Strict: passes only once fixed."""
    p, n = _inward([(0.03125, 0.03536001135816573, z), (0.03125, 0.0, z), (0.0, 1e-10, 0.0)],
                   [n1, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
    lc = lift_capability(p, n, np.zeros(3), 1.0, GRAV, mu, 0.0)[0]
    f = min_grip_force(p, n, np.zeros(3), 1.0, GRAV, mu, 0.0)[0]
    assert lc == pytest.approx(reference_lift_capability(p, n, np.zeros(3), 1.0, GRAV, mu, 0.0), rel=1e-4)
    assert f == pytest.approx(reference_min_grip_force(p, n, np.zeros(3), 1.0, GRAV, mu, 0.0), rel=1e-4)
