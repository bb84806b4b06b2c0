"""Property 3, closure agreement, in every engine.

- A grasp with clear force closure (GS > 1e-3) whose analytic force is below the 50 N grip holds, after an
  undisturbed hold at 50 N, an 8 ms pulse as large as the analytic static bound along each of 16 directions.
- A grasp without force closure (GS = 0) fails to hold, or slips under a small pulse (10 N, a fifth of the grip)
  along some direction. Tested on grasps without torsion (gamma = 0) where the analytic model says gravity alone
  cannot be held (LC = 0) and the object cannot come to rest within the slip limit (see the test); the GS = 0
  grasps that can hold gravity (LC > 0), those that find a rest within the limit, and those squeezed out of the
  hand are measured by benchmarks/agreement.py and discussed in docs/AGREEMENT.md.
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given, note

from advgrasp_xsim.backends.base import TrialConfig

from advgrasp_xsim.testing.checks import closure_agreement, lift_capability_of, swing_to_rest_deg
from advgrasp_xsim.testing.strategies import cases, no_closure_cases

from .engines import engine_params, property_settings

SLIP_ANGLE_DEG = TrialConfig().slip_angle_deg


@pytest.mark.parametrize("engine", engine_params("closure"))
@property_settings("closure")
@given(case=cases())
def test_clear_closure_holds_the_analytic_bound(engine, case):
    rec = closure_agreement(engine, case)
    note(rec.text())
    assume(rec.ok is not None and rec.numbers["gs"] > 0)
    assert rec.ok, rec.text()


@pytest.mark.parametrize("engine", engine_params("no-closure"))
@property_settings("no-closure")
@given(case=no_closure_cases(kinds=("no torsion",)))
def test_no_closure_fails_to_hold(engine, case):
    # No torsion makes the two contacts a pivot: the object swings until its CoM hangs below the grasp axis, and
    # a swing under the 10-degree slip limit counts as held (measured: 8 degrees, held, in docs/AGREEMENT.md).
    # The claim is tested where the swing to rest is more than twice the slip limit.
    assume(lift_capability_of(case) == 0.0)
    assume(swing_to_rest_deg(case) > 2 * SLIP_ANGLE_DEG)
    rec = closure_agreement(engine, case)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.numbers["gs"] == 0.0, rec.text()
    assert rec.ok, rec.text()
