"""What "the simulator agrees with the analytic metrics" means, in numbers (docs/AGREEMENT.md), and the
protocols' grid steps, which bound how closely two answers can agree.

- The trial lifts the hand `lift_height_m` over `lift_s` along a minimum-jerk profile, so the object needs
  more than m g at the peak acceleration: the analytic minimal grip force that a trial should find is
  `min_grip_force` computed with gravity magnitude g + a_peak (it is linear in the load).
- Lift agreement tolerance: 10 % of that force or 0.5 N, whichever is larger. MinGF searches a 0.2 N grid and
  reports the last force that held, at most one step above the true threshold; that step is inside this
  tolerance, it is not added to it.

SI units throughout: N, kg, m, s.
"""

from __future__ import annotations

import math

import numpy as np

from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.metrics.lift import min_grip_force
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols import maxed, maxlm, mingf
from advgrasp_xsim.protocols.measure import UNITS

#: Peak of the minimum-jerk profile's second derivative, s'' = 60 s - 180 s^2 + 120 s^3, at s = 1/2 - sqrt(3)/6.
MIN_JERK_PEAK = 10.0 / math.sqrt(3.0)  # 5.7735: a_peak = MIN_JERK_PEAK * h / T^2
LIFT_REL_TOL = 0.10
LIFT_ABS_TOL_N = 0.5

#: Each protocol's grid step (MinGF N, MaxLM kg, MaxED N): the resolution of its answer.
GRID_STEPS: dict[str, float] = {"mingf": mingf.STEP_N, "maxlm": maxlm.STEP_KG, "maxed": maxed.STEP_N}


def grid_steps_text() -> str:
    """The grid steps in words for prose, MinGF, MaxLM then MaxED: "0.2 N, 0.1 kg, 1 N"."""
    return ", ".join(f"{GRID_STEPS[m]:g} {UNITS[m]}" for m in ("mingf", "maxlm", "maxed"))


def peak_lift_acceleration(config: TrialConfig) -> float:
    """Peak upward acceleration (m/s^2) of the trial's minimum-jerk lift: 5.77 h / T^2."""
    return MIN_JERK_PEAK * config.lift_height_m / config.lift_s**2


def lift_gravity(config: TrialConfig) -> float:
    """The load magnitude (m/s^2) a held object feels at the lift's peak: g + a_peak."""
    return config.gravity_m_s2 + peak_lift_acceleration(config)


def analytic_min_force(obj: RigidObject, grasp: Grasp, cm: ContactModel, mass_kg: float,
                       gravity_m_s2: float) -> float:
    """Analytic minimal per-finger grip force (N) holding `mass_kg` under gravity `gravity_m_s2` (inf if none)."""
    c = resolve_contacts(obj.mesh, grasp)
    f, _ = min_grip_force(c.points, c.normals, obj.com, mass_kg, np.array([0.0, 0.0, -gravity_m_s2]),
                          cm.mu, cm.gamma)
    return float(f)


def lift_tolerance_n(analytic_n: float) -> float:
    """Allowed |simulated MinGF - lift-corrected analytic force|: max(10 %, 0.5 N)."""
    return max(LIFT_REL_TOL * analytic_n, LIFT_ABS_TOL_N)
