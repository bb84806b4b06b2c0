"""Property 4, attack agreement: when a short AdvGrasp attack lowers LC by more than 10 %, the simulated MinGF of
the same grasp on the adversarial object is not lower than on the original by more than the lift-agreement
tolerance, in every engine. One attack per example, shared by the engines (checks.attacked)."""

from __future__ import annotations

import pytest
from hypothesis import assume, given, note

from advgrasp_xsim.testing.checks import attack_agreement
from advgrasp_xsim.testing.strategies import attack_cases

from .engines import engine_params, property_settings


@pytest.mark.parametrize("engine", engine_params("attack"))
@property_settings("attack")
@given(case=attack_cases())
def test_attack_does_not_make_the_grasp_easier(engine, case):
    rec = attack_agreement(engine, case)
    note(rec.text())
    assume(rec.ok is not None)
    assert rec.ok, rec.text()
