"""Property 2, order agreement: two grasps whose analytic minimal forces differ by more than 25 % are ordered the
same way by the simulated MinGF, and LC orders them as the simulated MaxLM (at 50 N) does, in every engine.

Pairs are two centred grasps on one box (strategies.grasp_pairs): same object, mass, CoM and contact model,
closing lines at different distances from the CoM, so the forces differ by what torsion must carry.
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given, note

from advgrasp_xsim.testing.checks import order_agreement
from advgrasp_xsim.testing.strategies import grasp_pairs

from .engines import engine_params, property_settings


@pytest.mark.parametrize("engine", engine_params("order"))
@property_settings("order")
@given(pair=grasp_pairs())
def test_order_agreement(engine, pair):
    rec = order_agreement(engine, *pair)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.ok, rec.text()
