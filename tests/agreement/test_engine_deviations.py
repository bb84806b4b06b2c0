"""Measured deviations of an engine from the analytic contact model, asserted as they are (backends.deviations).

If one of these tests fails, the engine now behaves like the analytic model (or differently again): update
advgrasp_xsim/backends/deviations.py so that the lift properties run on every case in that engine again, and
docs/AGREEMENT.md.
"""

from __future__ import annotations

import math

import pytest

from advgrasp_xsim.backends.registry import available_engines, is_installed
from advgrasp_xsim.protocols.tolerances import lift_gravity, lift_tolerance_n

from advgrasp_xsim.testing.cases import Case
from advgrasp_xsim.testing.checks import coupled_min_force, lift_agreement


def _box_case(offset_m: float) -> Case:
    """0.2 kg box grasped across its 30 mm side, the closing line `offset_m` beside the CoM: gravity's moment about
    the closing axis must be carried by torsion (gamma 1 mm), gravity itself by friction (mu 0.3)."""
    return Case("box", (0.076, 0.03, 0.03), 0.2, (0.0, 0.0, 0.0), "two_finger",
                ((offset_m, 0.015, 0.0), (offset_m, -0.015, 0.0)), ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0)), 0.3, 0.001,
                f"box across y, {offset_m * 1000:g} mm off the CoM")


@pytest.mark.engine
@pytest.mark.skipif("mujoco" not in available_engines() or not is_installed("mujoco"),
                    reason="engine 'mujoco' not registered or not installed")
@pytest.mark.parametrize("offset_mm", [2.0, 3.0])
def test_mujoco_couples_sliding_and_torsional_friction(offset_mm):
    from advgrasp_xsim.backends.base import TrialConfig

    case = _box_case(offset_mm / 1000)
    load = case.mass_kg * lift_gravity(TrialConfig())
    friction = load / (2 * case.mu)  # each finger carries half the load in friction
    torsion = load * (offset_mm / 1000) / (2 * case.gamma_m)  # and half the moment in torsion
    coupled = math.hypot(friction, torsion)
    assert coupled_min_force(case, lift_gravity(TrialConfig())) == pytest.approx(coupled, rel=1e-3)
    rec = lift_agreement("mujoco", case)
    sim = rec.numbers["simulated_n"]
    analytic = rec.numbers["analytic_n"]
    assert analytic == pytest.approx(max(friction, torsion), rel=1e-3), rec.text()  # the decoupled model
    assert abs(sim - coupled) <= lift_tolerance_n(coupled) / 2, rec.text()
    assert sim - analytic > lift_tolerance_n(analytic), rec.text()  # still outside the lift tolerance
