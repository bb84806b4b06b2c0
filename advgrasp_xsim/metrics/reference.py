"""Straightforward reference implementations of LC, min grip force and GS (a fresh cvxpy problem per call,
scipy's ConvexHull with its default merging). Slow; used as the baseline in benchmarks and as an
independent check of the fast implementations in tests.

The balance problem has all six equations (no geometric pre-check) but is posed in the same units as the fast
one (forces in m g, moments about the first contact in m g L, L the largest distance between two contacts but at
least 1 um; contacts closer than 1e-9 L are one point; torsion in units of gamma m g; a moment row whose
coefficients are all below 1 divided by its largest), so that the solver's tolerances mean the same thing for a
grasp 5 cm and 1 nm wide, and lever arms of picometres are not lost beside CoM arms of centimetres.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from advgrasp_xsim.metrics.lift import LINE_RTOL, MIN_WIDTH_M, gravity_wrench
from advgrasp_xsim.metrics.wrench import contact_maps


def _balance_problem(points, normals, com, mass, gravity, mu, gamma, objective: str) -> float | None:
    points = np.asarray(points, dtype=float)
    p0 = points[0]
    width = max(max((float(np.linalg.norm(p - q)) for p in points for q in points), default=0.0), MIN_WIDTH_M)
    near = np.linalg.norm(points - p0, axis=1) <= LINE_RTOL * width  # one point with the first contact
    G = contact_maps(np.where(near[:, None], p0, points), normals, p0)  # moments about the first contact
    n = len(points)
    x = cp.Variable((n, 4))  # forces in units of m g, torsion in units of gamma m g
    w = gravity_wrench(mass, np.asarray(gravity, dtype=float))
    w[3:] = np.cross(np.asarray(com, dtype=float) - p0, w[:3])
    force = float(np.linalg.norm(w[:3])) or 1.0
    G[:, 3:, :3] /= width  # moments in m g L
    G[:, 3:, 3] *= gamma / width
    rows = np.concatenate([w[:3] / force, w[3:] / (force * width)])
    peak = np.abs(G[:, 3:]).max(axis=(0, 2))  # a moment row only tiny lever arms meet: divided by their size
    k = np.where((peak > 0) & (peak < 1.0), 1.0 / np.where(peak > 0, peak, 1.0), 1.0)
    G[:, 3:] *= k[None, :, None]
    rows[3:] *= k
    cons = [sum(G[i] @ x[i] for i in range(n)) == -rows]
    for i in range(n):
        cons.append(cp.norm(x[i, 1:3]) <= mu * x[i, 0])
        cons.append(cp.abs(x[i, 3]) <= x[i, 0])
    obj = cp.norm(x[:, 0]) if objective == "l2" else cp.max(x[:, 0])
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return None
    return float(prob.value) * force


def reference_lift_capability(points, normals, com, mass, gravity, mu, gamma) -> float:
    """LC with a freshly built cvxpy problem."""
    v = _balance_problem(points, normals, com, mass, gravity, mu, gamma, "l2")
    return 0.0 if v is None or v <= 0 else float(mass * np.linalg.norm(gravity) / v)


def reference_min_grip_force(points, normals, com, mass, gravity, mu, gamma) -> float:
    """Minimal max normal force with a freshly built cvxpy problem; inf if infeasible."""
    v = _balance_problem(points, normals, com, mass, gravity, mu, gamma, "max")
    return float("inf") if v is None else v


def reference_epsilon_quality(wrenches: np.ndarray) -> float:
    """Epsilon quality from scipy's ConvexHull with default options; 0 without force closure."""
    try:
        hull = ConvexHull(wrenches)
    except QhullError:
        return 0.0
    eps = float(-hull.equations[:, -1].max())
    return eps if eps > 1e-9 else 0.0
