"""Lift capability LC and the minimal per-finger grip force, as second-order cone programs solved by Clarabel.

Decision variables per contact: (f_n, f_t1, f_t2, tau) in the contact frame; the contact forces must balance
the external wrench (gravity at the CoM: (m g, 0)) inside the exact friction cones ||f_t|| <= mu f_n and the
torsion bounds |tau| <= gamma f_n.

- LC = ||w_ext|| / min ||f_n||_2 (0 when no balancing forces exist).
- min_grip_force_n = min over balancing forces of max_i f_n,i: the smallest F such that forces with every
  f_n <= F hold the object (the analytic counterpart of the simulated minimal grasp force).
- max_disturbance_n: along a direction d, the largest force at the CoM that contacts with f_n <= F can resist
  while also holding gravity (the static counterpart of MaxED).

The problem is assembled once per number of contacts (fixed sparsity, CSC arrays built once) and only its
numeric entries are refreshed per call, so a call costs one Clarabel solve and no modelling overhead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import clarabel
import numpy as np
import scipy.sparse as sp

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.metrics.wrench import contact_maps

Objective = Literal["l2", "max", "disturbance"]


class BalanceSolverError(UserError, RuntimeError):
    """Clarabel neither solved nor proved infeasible a balance problem: one line for the user (UserError);
    the attack treats it as an unscorable shape (RuntimeError), as before."""


_SOLVED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
_INFEASIBLE = {clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible}
#: Relative decrease of mu that tells a stall on the edge of feasibility from a badly scaled problem
#: (`_Template._beyond_reach`).
BOUNDARY_REL_MU = 1e-6


@dataclass(frozen=True)
class ForceSolution:
    """Optimal contact forces: normal forces (n,) in N, local forces (n, 4), objective value; None if infeasible."""

    normal_forces: np.ndarray
    local: np.ndarray
    value: float


class _Template:
    """Fixed sparsity structure of the balance SOCP for n contacts and one objective kind.

    Variables z = (f_n, f_t1, f_t2, tau) per contact, then a scalar t. Clarabel form: A z + s = b, s in cones.
    - "l2": minimise t with (t, f_n) in SOC(n + 1)              -> t = min ||f_n||_2
    - "max": minimise t with t - f_n,i >= 0                      -> t = min max_i f_n,i
    - "disturbance": maximise t with f_n,i <= F and the contacts balancing gravity plus a force t d at the CoM
                                                                 -> t = largest resisted force along d
    Entries are (row, column, kind, index): kind "G" takes G[contact, row, comp], "mu"/"gamma" the contact
    model, "dir" the disturbance direction, "const" a fixed value; only values change between calls.
    """

    def __init__(self, n: int, objective: Objective):
        self.n, self.objective = n, objective
        self.nv = 4 * n + 1
        t = 4 * n
        entries: list[tuple[int, int, str, float]] = []
        for i in range(n):
            for comp in range(4):
                for k in range(6):
                    entries.append((k, 4 * i + comp, "G", (i * 6 + k) * 4 + comp))
        if objective == "disturbance":
            for k in range(6):
                entries.append((k, t, "dir", k))
        cones: list = [clarabel.ZeroConeT(6)]
        r = 6
        self._grip_rows: list[int] = []
        if objective == "l2":
            entries.append((r, t, "const", -1.0))
            entries += [(r + 1 + i, 4 * i, "const", -1.0) for i in range(n)]
            cones.append(clarabel.SecondOrderConeT(n + 1))
            r += n + 1
        elif objective == "max":
            for i in range(n):
                entries += [(r + i, t, "const", -1.0), (r + i, 4 * i, "const", 1.0)]
            cones.append(clarabel.NonnegativeConeT(n))
            r += n
        else:
            for i in range(n):  # F - f_n,i >= 0, F in b
                entries.append((r + i, 4 * i, "const", 1.0))
                self._grip_rows.append(r + i)
            cones.append(clarabel.NonnegativeConeT(n))
            r += n
        for i in range(n):  # (mu f_n, f_t1, f_t2) in SOC(3)
            entries += [(r, 4 * i, "mu", 0), (r + 1, 4 * i + 1, "const", -1.0), (r + 2, 4 * i + 2, "const", -1.0)]
            cones.append(clarabel.SecondOrderConeT(3))
            r += 3
        for i in range(n):  # gamma f_n - tau >= 0, gamma f_n + tau >= 0
            entries += [(r, 4 * i, "gamma", 0), (r, 4 * i + 3, "const", 1.0),
                        (r + 1, 4 * i, "gamma", 0), (r + 1, 4 * i + 3, "const", -1.0)]
            cones.append(clarabel.NonnegativeConeT(2))
            r += 2
        self.m, self.cones = r, cones
        rows = np.array([e[0] for e in entries])
        cols = np.array([e[1] for e in entries])
        kinds = np.array([e[2] for e in entries])
        order = np.lexsort((rows, cols))  # CSC order
        self._indices = rows[order].astype(np.int64)
        self._indptr = np.searchsorted(cols[order], np.arange(self.nv + 1)).astype(np.int64)
        kinds = kinds[order]
        idx = np.array([e[3] for e in entries], dtype=float)[order]
        self._values = np.where(kinds == "const", idx, 0.0)
        self._g_pos = np.flatnonzero(kinds == "G")
        self._g_idx = idx[self._g_pos].astype(np.int64)
        self._mu_pos = np.flatnonzero(kinds == "mu")
        self._gamma_pos = np.flatnonzero(kinds == "gamma")
        self._dir_pos = np.flatnonzero(kinds == "dir")
        self._dir_idx = idx[self._dir_pos].astype(np.int64)
        self.P = sp.csc_matrix((self.nv, self.nv))
        self.q = np.zeros(self.nv)
        self.q[t] = -1.0 if objective == "disturbance" else 1.0
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.presolve_enable = False
        self.settings.tol_gap_abs = 1e-9
        self.settings.tol_gap_rel = 1e-9
        self.settings.tol_feas = 1e-9
        self._fallback_settings = clarabel.DefaultSettings()
        self._fallback_settings.verbose = False
        self._fallback_settings.presolve_enable = False
        self._fallback_settings.max_iter = 1000
        self._fallback_settings.tol_gap_abs = self._fallback_settings.tol_gap_rel = 1e-7
        self._fallback_settings.tol_feas = 1e-7

    def matrix(self, G: np.ndarray, mu: float, gamma: float, direction: np.ndarray | None = None) -> sp.csc_matrix:
        vals = self._values.copy()
        vals[self._g_pos] = G.reshape(-1)[self._g_idx]  # equality rows carry +G: G x = b
        vals[self._mu_pos] = -mu
        vals[self._gamma_pos] = -gamma
        if direction is not None:
            vals[self._dir_pos] = direction[self._dir_idx]
        return sp.csc_matrix((vals, self._indices, self._indptr), shape=(self.m, self.nv))

    def solve(self, G: np.ndarray, mu: float, gamma: float | np.ndarray, w_ext: np.ndarray,
              direction: np.ndarray | None = None, grip_n: float = 0.0) -> ForceSolution | None:
        # Torsion as a fraction of the normal force (tau = gamma * s, |s| <= f_n): the problem stays well scaled
        # for any gamma, including tiny ones where |tau| <= gamma f_n made the interior-point method stall.
        G = G.copy()
        G[:, 3:, 3] *= np.reshape(gamma, (-1, 1))  # a scalar, or one torsional length per contact
        A = self.matrix(G, mu, 1.0, direction)
        b = np.zeros(self.m)
        b[:6] = -w_ext
        b[self._grip_rows] = grip_n
        sol = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, self.settings).solve()
        if sol.status not in _SOLVED and sol.status not in _INFEASIBLE:
            # Rare borderline cases stall at the tight default tolerances: retry once, looser and longer.
            sol = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, self._fallback_settings).solve()
        if sol.status not in _SOLVED and sol.status not in _INFEASIBLE and self._beyond_reach(G, mu, b, direction):
            return None
        if sol.status in _INFEASIBLE:
            return None
        if sol.status not in _SOLVED:
            raise BalanceSolverError(f"the conic solver (Clarabel) could not solve the force-balance problem "
                                     f"({sol.status}); the inputs are probably badly scaled (gravity, mass, "
                                     "mu and gamma far from everyday values)")
        z = np.asarray(sol.x)
        local = z[: 4 * self.n].reshape(self.n, 4).copy()
        local[:, 3] *= gamma  # back to N m
        return ForceSolution(normal_forces=local[:, 0].copy(), local=local, value=float(z[-1]))


    def _beyond_reach(self, G: np.ndarray, mu: float, b: np.ndarray, direction: np.ndarray | None) -> bool:
        """Is a stalled problem on the edge of feasibility? Exactly where the friction cones just stop reaching
        (a normal tilted by the friction angle itself) the forces needed grow without bound, the optimum is not
        attained and the interior-point method fails instead of certifying anything. If the same problem with mu
        smaller by a relative `BOUNDARY_REL_MU` is certified infeasible, the grasp is on that edge and is treated as
        unable to balance (LC 0, no finite grip force), which is the limit of the values from below."""
        A = self.matrix(G, mu * (1.0 - BOUNDARY_REL_MU), 1.0, direction)
        sol = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, self.settings).solve()
        return sol.status in _INFEASIBLE


@lru_cache(maxsize=16)
def _template(n: int, objective: Objective) -> _Template:
    return _Template(n, objective)


def balancing_forces(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    w_ext: np.ndarray,
    mu: float,
    gamma: float | np.ndarray,
    objective: Objective,
) -> ForceSolution | None:
    """Contact forces balancing the external wrench `w_ext` (6,), minimising ||f_n||_2 or max f_n.

    `gamma` is one torsional length (m) for every contact or one per contact (n,)."""
    G = contact_maps(points, normals, com)
    return _template(len(points), objective).solve(G, mu, gamma, np.asarray(w_ext, dtype=float))


def gravity_wrench(mass: float, gravity: np.ndarray) -> np.ndarray:
    """Gravity acting at the CoM as a wrench about the CoM: (m g, 0)."""
    return np.concatenate([mass * np.asarray(gravity, dtype=float), np.zeros(3)])


def lift_capability(points, normals, com, mass, gravity, mu, gamma) -> tuple[float, ForceSolution | None]:
    """LC = ||w_g|| / min ||f_n||_2 over balancing forces; 0 when none exist."""
    w = gravity_wrench(mass, gravity)
    sol = balancing_forces(points, normals, com, w, mu, gamma, "l2")
    if sol is None or sol.value <= 0:
        return 0.0, sol
    return float(np.linalg.norm(w) / sol.value), sol


def min_grip_force(points, normals, com, mass, gravity, mu, gamma) -> tuple[float, ForceSolution | None]:
    """Smallest per-finger normal force F (N) such that forces with every f_n <= F balance gravity; inf if none."""
    sol = balancing_forces(points, normals, com, gravity_wrench(mass, gravity), mu, gamma, "max")
    return (float("inf"), None) if sol is None else (sol.value, sol)


def max_disturbance(points, normals, com, mass, gravity, mu, gamma, grip_n: float,
                    directions: np.ndarray) -> np.ndarray:
    """Per unit direction (k, 3): the largest force (N) at the CoM that forces with every f_n <= grip_n resist
    on top of gravity (static). Negative when gravity alone is not held at that grip force (then minus the
    help needed along d), -inf when no force along d makes it holdable."""
    G = contact_maps(points, normals, com)
    tpl = _template(len(points), "disturbance")
    w = gravity_wrench(mass, gravity)
    out = np.empty(len(directions))
    for k, d in enumerate(np.asarray(directions, dtype=float)):
        sol = tpl.solve(G, mu, gamma, w, direction=np.concatenate([d, np.zeros(3)]), grip_n=grip_n)
        out[k] = -np.inf if sol is None else sol.value
    return out
