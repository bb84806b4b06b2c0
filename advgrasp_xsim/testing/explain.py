"""When a documented engine deviation explains a failing record: each deviation's premise, as a test on the case.

A deviation (advgrasp_xsim.backends.deviations) explains a failure only when (1) it concerns the engine, (2) its
premise holds for the case (computed analytically: the mechanism it names is at work), (3) the simulated value
lies on the side the deviation moves MinGF to, and (4) it is no larger than measured (docs/AGREEMENT.md). Such a
record is reported as "explained", never as passed. Premises (all forces lift-corrected, N):

- mujoco-coupled-cone: MuJoCo, and coupling sliding and torsional friction in one cone raises the analytic force
  by more than COUPLING_MARGIN (`checks.coupled_min_force`); the simulated value is within the lift tolerance of
  that coupled force (against the other engines: above them by at most the coupling's increase plus that
  tolerance, since an off-centre tilt can lower every engine alike).
- sapien-narrow-face-torsion / sapien-torsion-creep: SAPIEN, and torsion binds (the analytic force with this gamma
  exceeds the force with unlimited torsion by more than TORSION_BINDS_MARGIN); the simulated value is above the
  analytic one (or the other engines) by at most 15 % (narrow face, Finding 6: 11-15 %) or 40 % (creep: 9.6 N
  against 6.92 N) of the analytic force plus the lift tolerance.
- off-centre-tilt (all engines): the gravity moment needs force (the analytic force with the CoM moved onto the
  grasp centre is more than TORSION_BINDS_MARGIN lower); the simulated value is below the analytic one and not
  below that moment-free force minus its tolerance (Finding 1: up to -37 %).
- convex-hull-fill concerns attacked (non-convex) meshes only; no property of `check` tests it.

Deviations that concern every engine (off-centre-tilt, convex-hull-fill) explain a difference from the analytic
model, not a difference between engines: the cross-engine property uses only engine-specific ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.backends.deviations import COUPLED_FRICTION, DEVIATIONS, Deviation
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.protocols.tolerances import analytic_min_force, lift_gravity, lift_tolerance_n
from advgrasp_xsim.testing.cases import AnyCase
from advgrasp_xsim.testing.checks import COUPLING_MARGIN, Record, _moment_free_force, coupled_min_force

#: A mechanism "is at work" when it changes the analytic force by more than this fraction.
TORSION_BINDS_MARGIN = 0.02
#: The largest measured excess over the analytic force of each SAPIEN torsion deviation (fraction).
MEASURED_EXCESS = {"sapien-narrow-face-torsion": 0.15, "sapien-torsion-creep": 0.40}
#: A gamma (m) large enough that torsion never binds (the contact model's upper limit).
UNLIMITED_GAMMA_M = 10.0


@dataclass(frozen=True)
class Forces:
    """The analytic forces (N, lift-corrected) the premises compare."""

    analytic_n: float
    coupled_n: float
    moment_free_n: float
    unlimited_torsion_n: float

    @property
    def torsion_binds(self) -> bool:
        return self.analytic_n > (1 + TORSION_BINDS_MARGIN) * self.unlimited_torsion_n

    @property
    def moment_needs_force(self) -> bool:
        return self.moment_free_n < (1 - TORSION_BINDS_MARGIN) * self.analytic_n


@cache
def forces(case: AnyCase) -> Forces:
    """The case's analytic forces under the default trial's lift (what every backend's TrialConfig uses)."""
    g = lift_gravity(TrialConfig())
    obj = case.object()
    f = analytic_min_force(obj, case.grasp, case.contact_model, obj.mass, g)
    unlimited = analytic_min_force(obj, case.grasp, ContactModel(mu=case.mu, gamma=UNLIMITED_GAMMA_M), obj.mass, g)
    return Forces(f, coupled_min_force(case, g), _moment_free_force(case, g), unlimited)


def _applies(dev: Deviation, engine: str, case: AnyCase, value_n: float, reference_n: float | None) -> bool:
    """Does `dev` account for `engine` measuring `value_n`: against the analytic force (reference None), or
    against the other engines' `reference_n` (the cross-engine property)?"""
    fs = forces(case)
    f = fs.analytic_n
    if engine not in dev.engines:
        return False
    if dev.key == "mujoco-coupled-cone":
        if not (engine in COUPLED_FRICTION and fs.coupled_n > (1 + COUPLING_MARGIN) * f):
            return False
        if reference_n is None:
            return value_n > f and abs(value_n - fs.coupled_n) <= lift_tolerance_n(fs.coupled_n)
        return reference_n < value_n <= reference_n + (fs.coupled_n - f) + lift_tolerance_n(fs.coupled_n)
    if dev.key in MEASURED_EXCESS:
        ref = f if reference_n is None else reference_n
        return fs.torsion_binds and ref < value_n <= ref + MEASURED_EXCESS[dev.key] * f + lift_tolerance_n(f)
    if dev.key == "off-centre-tilt" and reference_n is None:
        return (fs.moment_needs_force and value_n < f
                and value_n >= fs.moment_free_n - lift_tolerance_n(fs.moment_free_n))
    return False


def _universal(dev: Deviation) -> bool:
    return dev.key in ("off-centre-tilt", "convex-hull-fill")


def explaining(engine: str, case: AnyCase, value_n: float, reference_n: float | None = None) -> tuple[str, ...]:
    """Keys of the documented deviations that account for `engine` measuring MinGF `value_n` (N) on `case`:
    against the analytic force, or (`reference_n` given: the other engines' MinGF) against the other engines, where
    only engine-specific deviations count."""
    return tuple(d.key for d in DEVIATIONS
                 if not (reference_n is not None and _universal(d)) and _applies(d, engine, case, value_n, reference_n))


def explain_lift(rec: Record, case: AnyCase) -> Record:
    """Mark a failing lift record explained when a documented deviation accounts for its simulated value."""
    sim = rec.numbers.get("simulated_n")
    if rec.ok is False and isinstance(sim, (int, float)):
        rec.explained_by = explaining(rec.engine, case, float(sim))
    return rec


def explain_order(rec: Record, first: AnyCase, second: AnyCase) -> Record:
    """A failing order record is explained when a deviation accounts for either grasp's simulated MinGF."""
    if rec.ok is False:
        keys: list[str] = []
        for c, k in ((first, "simulated_a_n"), (second, "simulated_b_n")):
            v = rec.numbers.get(k)
            if isinstance(v, (int, float)):
                keys += [x for x in explaining(rec.engine, c, float(v)) if x not in keys]
        rec.explained_by = tuple(keys)
    return rec
