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

from .checks import lift_agreement, lift_bounds
from .engines import engine_params, property_settings
from .strategies import cases


@pytest.mark.parametrize("engine", engine_params("lift"))
@property_settings("lift")
@given(case=cases(centred=True))
def test_lift_agreement(engine, case):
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
    rec = lift_bounds(engine, case)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.ok, rec.text()
