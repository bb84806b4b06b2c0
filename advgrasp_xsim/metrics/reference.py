"""Straightforward reference implementations of LC, min grip force and GS (a fresh cvxpy problem per call,
scipy's ConvexHull with its default merging). Slow; used as the baseline in benchmarks and as an
independent check of the fast implementations in tests.

The balance problem has all six equations (no geometric pre-check) but is posed in the same units as the fast
one (forces in m g, moments about the first contact in m g L, L the largest distance between two contacts but at
least 1 um; contacts closer than 1e-9 L are one point; torsion in units of gamma m g; the moment rows along
the axes of `torsion_frame` where gamma exceeds the width a million-fold, so that the axis no torsion acts about
is one row; a moment row whose coefficients are
all below 1 divided by its largest), so that the solver's tolerances mean the same thing for a
grasp 5 cm and 1 nm wide, and lever arms of picometres are not lost beside CoM arms of centimetres.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from advgrasp_xsim.metrics.lift import (
    BOUNDARY_REL_MU,
    LINE_RTOL,
    MIN_WIDTH_M,
    MOMENT_RTOL,
    TORSION_FRAME_RATIO,
    gravity_wrench,
    torsion_frame,
)
from advgrasp_xsim.metrics.wrench import contact_maps


def _balance_problem(points, normals, com, mass, gravity, mu, gamma, objective: str) -> float | None:
    points = np.asarray(points, dtype=float)
    p0 = points[0]
    span = max((float(np.linalg.norm(p - q)) for p in points for q in points), default=0.0)
    width = max(span, MIN_WIDTH_M)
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
    if gamma > TORSION_FRAME_RATIO * span:  # moments along axes ordered by the torsion about them
        frame, free = torsion_frame(np.asarray(normals, dtype=float), np.full(n, float(gamma)),
                                    max(span, LINE_RTOL * width))
        G[:, 3:] = np.einsum("rk,ikc->irc", frame, G[:, 3:])
        G[:, 3 + np.flatnonzero(free), 3] = 0.0
        rows[3:] = frame @ rows[3:]
    peak = np.abs(G[:, 3:]).max(axis=(0, 2))  # a moment row only tiny lever arms meet: divided by their size
    small = (peak > LINE_RTOL * max(span / width, LINE_RTOL)) & (peak < 1.0)
    k = np.where(small, 1.0 / np.where(small, peak, 1.0), 1.0)
    G[:, 3:] *= k[None, :, None]
    rows[3:] *= k
    rows[3:][peak == 0] = np.where(np.abs(rows[3:][peak == 0]) > MOMENT_RTOL, rows[3:][peak == 0], 0.0)
    used = np.abs(G).max(axis=(0, 2)) > 0  # a row no contact touches is 0 = 0 (kept out) or cannot be met
    if (rows[~used] != 0).any():
        return None
    obj = cp.norm(x[:, 0]) if objective == "l2" else cp.max(x[:, 0])
    infeasible = ("infeasible", "infeasible_inaccurate")

    def solve(friction: float, second_opinion: bool = False) -> tuple[float, str]:
        cons = [sum(G[i][used] @ x[i] for i in range(n)) == -rows[used]]
        for i in range(n):
            cons.append(cp.norm(x[i, 1:3]) <= friction * x[i, 0])
            cons.append(cp.abs(x[i, 3]) <= x[i, 0])
        prob = cp.Problem(cp.Minimize(obj), cons)
        try:
            if second_opinion:
                prob.solve(solver=cp.SCS, eps=1e-9, max_iters=100000)
            else:
                prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return float("nan"), "failed"
        return (float(prob.value) if prob.value is not None else float("nan")), str(prob.status)

    value, status = solve(mu)
    if status in infeasible:
        return None
    if status not in ("optimal", "optimal_inaccurate"):
        # a stall on the edge of feasibility (forces that diverge): no balance if a hair less friction is certified
        # infeasible, as in the fast path
        if solve(mu * (1.0 - BOUNDARY_REL_MU))[1] in infeasible:
            return None
        value, status = solve(mu, second_opinion=True)  # another conic solver (SCS)
        if status in infeasible:
            return None
    if status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"the reference balance problem could not be solved ({status})")
    return value * force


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
