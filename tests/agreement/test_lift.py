"""Property 1, lift agreement: the simulated MinGF lies within max(10 %, 0.5 N) of the analytic minimal grip
force computed for the lift's peak acceleration (g + 5.77 h / T^2), in every engine.

The population is the issue's, with the grasp centred on the CoM horizontally (strategies.CENTRED_M): the
analytic model takes the contacts where they are at rest, while in a trial an object whose CoM lies off the
grasp centre tilts in the hand by a few degrees (under the 10-degree slip limit) until the squeezing fingers'
couple carries the gravity moment, and then holds with less force than the analytic value. That larger
population is covered by `test_lift_bounds_any_com` (the two bounds that do hold) and measured by
benchmarks/agreement.py (docs/AGREEMENT.md).
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given, note

from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.protocols.tolerances import analytic_min_force, lift_gravity
from advgrasp_xsim.testing.cases import Case
from advgrasp_xsim.testing.checks import coupled_min_force, lift_agreement, lift_bounds
from advgrasp_xsim.testing.strategies import cases

from .engines import COUPLED_FRICTION, COUPLING_MARGIN, engine_params, property_settings


def _assume_engine_contact_model_agrees(engine: str, case: Case) -> None:
    """In an engine that couples sliding and torsional friction, only cases where coupling them changes the
    analytic minimal force by at most COUPLING_MARGIN (Finding 5; the coupling itself is asserted in
    test_engine_deviations.py)."""
    if engine in COUPLED_FRICTION:
        g = lift_gravity(TrialConfig())
        f = analytic_min_force(case.object(), case.grasp, case.contact_model, case.mass_kg, g)
        assume(coupled_min_force(case, g) <= (1 + COUPLING_MARGIN) * f)


@pytest.mark.parametrize("engine", engine_params("lift"))
@property_settings("lift")
@given(case=cases(centred=True))
def test_lift_agreement(engine, case):
    _assume_engine_contact_model_agrees(engine, case)
    rec = lift_agreement(engine, case)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.ok, rec.text()


@pytest.mark.parametrize("engine", engine_params("lift-bounds"))
@property_settings("lift-bounds")
@given(case=cases())
def test_lift_bounds_any_com(engine, case):
    """Any CoM inside the object: the analytic force always suffices (simulated MinGF <= analytic + tolerance),
    and no grasp holds with less friction than gravity needs (>= the force with the CoM moved onto the grasp
    centre, minus the tolerance)."""
    _assume_engine_contact_model_agrees(engine, case)
    rec = lift_bounds(engine, case)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.ok, rec.text()
