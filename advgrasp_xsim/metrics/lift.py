"""Lift capability LC and the minimal per-finger grip force, as second-order cone programs solved by Clarabel.

Decision variables per contact: (f_n, f_t1, f_t2, tau) in the contact frame; the contact forces must balance
the external wrench (gravity at the CoM: (m g, 0)) inside the exact friction cones ||f_t|| <= mu f_n and the
torsion bounds |tau| <= gamma f_n.

- LC = ||w_ext|| / min ||f_n||_2 (0 when no balancing forces exist).
- min_grip_force_n = min over balancing forces of max_i f_n,i: the smallest F such that forces with every
  f_n <= F hold the object (the analytic counterpart of the simulated minimal grasp force).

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

from advgrasp_xsim.metrics.wrench import contact_maps

Objective = Literal["l2", "max"]
_SOLVED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
_INFEASIBLE = {clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible}


@dataclass(frozen=True)
class ForceSolution:
    """Optimal contact forces: normal forces (n,) in N, local forces (n, 4), objective value; None if infeasible."""

    normal_forces: np.ndarray
    local: np.ndarray
    value: float


class _Template:
    """Fixed sparsity structure of the balance SOCP for n contacts and one objective kind."""

    def __init__(self, n: int, objective: Objective):
        self.n = n
        self.objective = objective
        nv = 4 * n + 1  # four local components per contact, then t
        t = 4 * n
        rows: list[int] = []
        cols: list[int] = []
        # slot kinds let numeric values be filled in vectorised form later
        self._eq_slots: list[tuple[int, int, int, int]] = []  # (row, col, contact, local comp) for G entries
        r = 0
        for i in range(n):
            for comp in range(4):
                for k in range(6):
                    rows.append(k)
                    cols.append(4 * i + comp)
                    self._eq_slots.append((k, 4 * i + comp, i, comp))
        n_eq_entries = len(rows)
        r = 6
        cones: list = [clarabel.ZeroConeT(6)]
        fixed_vals: list[float] = []  # values of non-G entries, some depending on mu/gamma (marked below)
        self._mu_slots: list[int] = []
        self._gamma_slots: list[int] = []
        if objective == "l2":
            # (t, f_n1..f_nn) in SOC(n + 1)
            rows.append(r); cols.append(t); fixed_vals.append(-1.0)
            for i in range(n):
                rows.append(r + 1 + i); cols.append(4 * i); fixed_vals.append(-1.0)
            cones.append(clarabel.SecondOrderConeT(n + 1))
            r += n + 1
        else:
            # t - f_ni >= 0
            for i in range(n):
                rows.append(r + i); cols.append(t); fixed_vals.append(-1.0)
                rows.append(r + i); cols.append(4 * i); fixed_vals.append(1.0)
            cones.append(clarabel.NonnegativeConeT(n))
            r += n
        for i in range(n):
            # (mu f_n, f_t1, f_t2) in SOC(3)
            self._mu_slots.append(len(rows)); rows.append(r); cols.append(4 * i); fixed_vals.append(0.0)
            rows.append(r + 1); cols.append(4 * i + 1); fixed_vals.append(-1.0)
            rows.append(r + 2); cols.append(4 * i + 2); fixed_vals.append(-1.0)
            cones.append(clarabel.SecondOrderConeT(3))
            r += 3
        for i in range(n):
            # gamma f_n - tau >= 0 and gamma f_n + tau >= 0
            self._gamma_slots.append(len(rows)); rows.append(r); cols.append(4 * i); fixed_vals.append(0.0)
            rows.append(r); cols.append(4 * i + 3); fixed_vals.append(1.0)
            self._gamma_slots.append(len(rows)); rows.append(r + 1); cols.append(4 * i); fixed_vals.append(0.0)
            rows.append(r + 1); cols.append(4 * i + 3); fixed_vals.append(-1.0)
            cones.append(clarabel.NonnegativeConeT(2))
            r += 2
        self.m = r
        self.nv = nv
        self.cones = cones
        rows_a = np.asarray(rows)
        cols_a = np.asarray(cols)
        # CSC order: sort by (col, row); keep the permutation to place values.
        order = np.lexsort((rows_a, cols_a))
        self._perm = order
        self._indices = rows_a[order].astype(np.int64)
        self._indptr = np.searchsorted(cols_a[order], np.arange(nv + 1)).astype(np.int64)
        self._n_eq = n_eq_entries
        self._fixed = np.asarray(fixed_vals)
        slots = np.asarray(self._eq_slots)
        self._g_contact = slots[:, 2]
        self._g_row = slots[:, 0]
        self._g_comp = slots[:, 3]
        self._mu_slots_a = np.asarray(self._mu_slots) - n_eq_entries
        self._gamma_slots_a = np.asarray(self._gamma_slots) - n_eq_entries
        self.P = sp.csc_matrix((nv, nv))
        self.q = np.zeros(nv)
        self.q[t] = 1.0
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.presolve_enable = False
        self.settings.tol_gap_abs = 1e-9
        self.settings.tol_gap_rel = 1e-9
        self.settings.tol_feas = 1e-9

    def matrix(self, G: np.ndarray, mu: float, gamma: float) -> sp.csc_matrix:
        # Equality rows carry +G (A z + s = b with s = 0 means G x = b).
        vals_eq = G[self._g_contact, self._g_row, self._g_comp]
        rest = self._fixed.copy()
        rest[self._mu_slots_a] = -mu
        rest[self._gamma_slots_a] = -gamma
        vals = np.concatenate([vals_eq, rest])[self._perm]
        return sp.csc_matrix((vals, self._indices, self._indptr), shape=(self.m, self.nv))

    def solve(self, G: np.ndarray, mu: float, gamma: float, w_ext: np.ndarray) -> ForceSolution | None:
        A = self.matrix(G, mu, gamma)
        b = np.zeros(self.m)
        b[:6] = -w_ext
        solver = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, self.settings)
        sol = solver.solve()
        if sol.status in _INFEASIBLE:
            return None
        if sol.status not in _SOLVED:
            raise RuntimeError(f"Clarabel failed on the balance problem: {sol.status}")
        z = np.asarray(sol.x)
        local = z[: 4 * self.n].reshape(self.n, 4)
        return ForceSolution(normal_forces=local[:, 0].copy(), local=local, value=float(z[-1]))


@lru_cache(maxsize=16)
def _template(n: int, objective: Objective) -> _Template:
    return _Template(n, objective)


def balancing_forces(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    w_ext: np.ndarray,
    mu: float,
    gamma: float,
    objective: Objective,
) -> ForceSolution | None:
    """Contact forces balancing the external wrench `w_ext` (6,), minimising ||f_n||_2 or max f_n."""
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
