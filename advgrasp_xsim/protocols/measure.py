"""One entry point for "measure metric M of a set-up backend", with the analytic predictions next to it.

The `trial` and `xsim` commands (and reports) all go through `measure`, so a metric is always run with
the same defaults, and the analytic counterpart is computed the same way:
- MinGF: the analytic minimal grip force for the held mass (`min_grip_force_n`), also the fast search's guess;
- MaxLM: grip force / (minimal grip force per kg), since the minimal force is linear in the mass;
- MaxED: the smallest static disturbance bound over the same Fibonacci directions (a quasi-static lower
  reference: the simulated 8 ms pulse is judged by slip, so simulated MaxED is normally higher).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.backends.base import Backend
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.metrics.lift import max_disturbance, min_grip_force
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols import maxed, maxlm, mingf
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.protocols.result import Metric, Progress, ProtocolResult
from advgrasp_xsim.protocols.sweep import Mode

UNITS = {"mingf": "N", "maxlm": "kg", "maxed": "N"}


@dataclass(frozen=True)
class MetricOptions:
    """What a metric holds fixed (SI): mass for MinGF/MaxED, grip force for MaxLM/MaxED, search caps."""

    mass_kg: float = mingf.MASS_KG
    grip_force_n: float = maxlm.GRIP_N
    cap_kg: float = maxlm.CAP_KG
    cap_n: float = maxed.CAP_N
    n_directions: int = maxed.N_DIRECTIONS


def analytic_prediction(obj: RigidObject, grasp: Grasp, cm: ContactModel, metric: Metric,
                        opts: MetricOptions, gravity_m_s2: float = 9.81) -> float | None:
    """The analytic counterpart of `metric` (unit as the metric), None where the grasp cannot hold at all."""
    c = resolve_contacts(obj.mesh, grasp)
    g = np.array([0.0, 0.0, -gravity_m_s2])
    per_kg, _ = min_grip_force(c.points, c.normals, obj.com, 1.0, g, cm.mu, cm.gamma)
    if not np.isfinite(per_kg):
        return None
    if metric == "mingf":
        return float(per_kg * opts.mass_kg)
    if metric == "maxlm":
        return float(opts.grip_force_n / per_kg) if per_kg > 0 else None
    bounds = max_disturbance(c.points, c.normals, obj.com, opts.mass_kg, g, cm.mu, cm.gamma, opts.grip_force_n,
                             fibonacci_sphere(opts.n_directions))
    worst = float(bounds.min())
    return worst if worst >= 0 else None


def measure(backend: Backend, metric: Metric, mode: Mode, opts: MetricOptions = MetricOptions(),
            analytic: float | None = None, progress: Progress | None = None) -> ProtocolResult:
    """Run one metric on a set-up backend; `analytic` (same unit) only steers the fast search's first probe."""
    if metric == "mingf":
        res = mingf.min_grasp_force(backend, mode, mass_kg=opts.mass_kg, guess_n=analytic, progress=progress)
    elif metric == "maxlm":
        res = maxlm.max_liftable_mass(backend, mode, grip_force_n=opts.grip_force_n, cap_kg=opts.cap_kg,
                                      guess_kg=analytic, progress=progress)
    else:
        res = maxed.max_external_disturbance(backend, mode, mass_kg=opts.mass_kg, grip_force_n=opts.grip_force_n,
                                             cap_n=opts.cap_n, n_directions=opts.n_directions, progress=progress)
    return res.model_copy(update={"extra": {**res.extra, "analytic": analytic}})
