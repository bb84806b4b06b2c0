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

Before any SOCP is built, geometry decides what geometry decides (`axis_structure`): when every contact lies on
one line and no contact's torsion has a component along it (no torsion, or normals all perpendicular to the line),
no contact force can exert a moment about that line. An external moment about it larger than `MOMENT_RTOL` m g L
(m g the external force, L the grasp width) then means no balance at any mu (LC 0, no grip force); a smaller one is
taken as zero and the row is dropped, so the solver never sees an equation it can only meet to its tolerance.
The SOCP is scaled (`Units`): forces in units of the external force (m g), lengths in units of the grasp width,
so its tolerances mean the same for a 5 cm and a 50 cm object. Moments are taken about the first contact, not the
CoM, so the contacts' lever arms enter as themselves and not as the difference of two CoM arms (contacts 1 pm apart
31 mm above the CoM: 3e-11 of the coefficients, below any solver tolerance); a moment row whose coefficients are
all below 1 (lever arms shorter than the grasp width, as for two contacts beside each other) is divided by its
largest, so the solver resolves the equation those arms must meet. Every solution is checked against the unscaled
constraints (`VERIFY_TOL`); a solve that stalls, or returns forces that fail the check, is retried looser and
longer, then decided by `_beyond_reach` (the edge of feasibility reads as no balance), else it raises
BalanceSolverError with one line that says why. No value leaves here unchecked.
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
#: The length unit is the grasp width, but never below this (m): contacts closer than MIN_WIDTH_M LINE_RTOL (1e-15 m)
#: are one point, and a 1e-38 m wide grasp does not blow its torsion and gravity moments up to 1e37. The line tests
#: and the rows' own scaling are relative to the width itself, so a grasp picometres wide is decided as its enlargement.
MIN_WIDTH_M = 1e-6
#: Contacts within LINE_RTOL W of one line are collinear, and a torsion whose moment arm along the line (gamma |n . a|)
#: is below LINE_RTOL W has no component along it (W: the grasp width, the largest distance between two contacts).
LINE_RTOL = 1e-9
#: An external moment about that line above MOMENT_RTOL m g L (N m) cannot be balanced; below it, it is taken as 0.
#: For a 1 kg object held across 6 cm: 5.9e-10 N m, the moment of the weight 60 pm off the line.
MOMENT_RTOL = 1e-9
#: Where a torsional length exceeds the grasp width this many times (contacts picometres apart with gamma 0.25 m),
#: the moments are taken in the frame of `torsion_frame`: in world axes the lever arms would be below the rounding of
#: the torsion terms they sit beside.
TORSION_FRAME_RATIO = 1e6
#: A solution is accepted when the balance residual is below VERIFY_TOL (in units of m g and m g L, or of the largest
#: contact force where that is larger) and the cones and torsion bounds hold to VERIFY_TOL relative to the normal force.
VERIFY_TOL = 1e-7
_EYE6 = np.eye(6)


@dataclass(frozen=True)
class ForceSolution:
    """Optimal contact forces: normal forces (n,) in N, local forces (n, 4), objective value; None if infeasible."""

    normal_forces: np.ndarray
    local: np.ndarray
    value: float


class _Template:
    """Fixed sparsity structure of the (scaled) balance SOCP for n contacts, one objective kind and `rows` balance
    equations (6, or 5 when geometry has removed the moment about the contact line).

    Variables z = (f_n, f_t1, f_t2, s) per contact (torsion tau = gamma s, |s| <= f_n), then a scalar t.
    Clarabel form: A z + s = b, s in cones.
    - "l2": minimise t with (t, f_n) in SOC(n + 1)              -> t = min ||f_n||_2
    - "max": minimise t with t - f_n,i >= 0                      -> t = min max_i f_n,i
    - "disturbance": maximise t with f_n,i <= F and the contacts balancing gravity plus a force t d at the CoM
                                                                 -> t = largest resisted force along d
    Entries are (row, column, kind, index): kind "G" takes G[contact, row, comp], "mu" the friction coefficient,
    "dir" the disturbance direction, "const" a fixed value; only values change between calls.
    """

    def __init__(self, n: int, objective: Objective, rows: int = 6):
        self.n, self.objective, self.rows = n, objective, rows
        self.nv = 4 * n + 1
        t = 4 * n
        entries: list[tuple[int, int, str, float]] = []
        for i in range(n):
            for comp in range(4):
                for k in range(rows):
                    entries.append((k, 4 * i + comp, "G", (i * rows + k) * 4 + comp))
        if objective == "disturbance":
            for k in range(rows):
                entries.append((k, t, "dir", k))
        cones: list = [clarabel.ZeroConeT(rows)]
        r = rows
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
        for i in range(n):  # f_n - s >= 0, f_n + s >= 0
            entries += [(r, 4 * i, "const", -1.0), (r, 4 * i + 3, "const", 1.0),
                        (r + 1, 4 * i, "const", -1.0), (r + 1, 4 * i + 3, "const", -1.0)]
            cones.append(clarabel.NonnegativeConeT(2))
            r += 2
        self.m, self.cones = r, cones
        rows_ = np.array([e[0] for e in entries])
        cols = np.array([e[1] for e in entries])
        kinds = np.array([e[2] for e in entries])
        order = np.lexsort((rows_, cols))  # CSC order
        self._indices = rows_[order].astype(np.int64)
        self._indptr = np.searchsorted(cols[order], np.arange(self.nv + 1)).astype(np.int64)
        kinds = kinds[order]
        idx = np.array([e[3] for e in entries], dtype=float)[order]
        values = np.where(kinds == "const", idx, 0.0)
        self._A = sp.csc_matrix((values, self._indices, self._indptr), shape=(self.m, self.nv))
        assert self._A.has_canonical_format and len(self._A.data) == len(values)
        self._g_pos = np.flatnonzero(kinds == "G")
        self._g_idx = idx[self._g_pos].astype(np.int64)
        self._mu_pos = np.flatnonzero(kinds == "mu")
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

    def matrix(self, G: np.ndarray, mu: float, direction: np.ndarray | None = None) -> sp.csc_matrix:
        """A with these numbers, written into the template's one CSC matrix (Clarabel copies it on construction)."""
        vals = self._A.data
        vals[self._g_pos] = G.reshape(-1)[self._g_idx]  # equality rows carry +G: G x = b
        vals[self._mu_pos] = -mu
        if direction is not None:
            vals[self._dir_pos] = direction[self._dir_idx]
        return self._A

    def solve(self, G: np.ndarray, mu: float, w_ext: np.ndarray, direction: np.ndarray | None = None,
              grip: float = 0.0) -> np.ndarray | None:
        """The optimal z (scaled units) of the problem with maps G (n, rows, 4) (torsion column already times
        gamma), or None when no forces balance `w_ext` (rows,). Raises BalanceSolverError when Clarabel neither
        solves it (to `VERIFY_TOL`) nor proves it infeasible."""
        A = self.matrix(G, mu, direction)
        b = np.zeros(self.m)
        b[: self.rows] = -w_ext
        b[self._grip_rows] = grip
        status = None
        for settings in (self.settings, self._fallback_settings):
            # Rare borderline cases stall at the tight default tolerances: retry once, looser and longer.
            sol = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, settings).solve()
            status = sol.status
            if status in _INFEASIBLE:
                return None
            if status in _SOLVED:
                z = np.asarray(sol.x)
                if self._verified(G, mu, w_ext, z, direction, grip):
                    return z
                status = "a solution that does not balance the load to 1e-7"
        if self._beyond_reach(G, mu, b, direction):
            return None
        raise BalanceSolverError(f"the conic solver (Clarabel) could not solve the force-balance problem "
                                 f"({status}); the inputs are probably badly scaled (gravity, mass, "
                                 "mu and gamma far from everyday values)")

    def _verified(self, G: np.ndarray, mu: float, w_ext: np.ndarray, z: np.ndarray, direction: np.ndarray | None,
                  grip: float) -> bool:
        """Do the forces z balance the load and keep inside the cones, to `VERIFY_TOL`?"""
        local = z[: 4 * self.n].reshape(self.n, 4)
        residual = np.einsum("irc,ic->r", G, local) + w_ext
        if direction is not None:
            residual = residual + z[-1] * direction
        fn = local[:, 0]
        slack = VERIFY_TOL * np.maximum(1.0, np.abs(fn))
        cones_ok = (np.hypot(local[:, 1], local[:, 2]) <= mu * fn + slack).all() and \
            (np.abs(local[:, 3]) <= fn + slack).all()
        grip_ok = direction is None or bool((fn <= grip + slack).all())
        scale = max(1.0, float(np.abs(local).max()))  # huge forces (a tiny torsional length) round to their size
        return bool(np.abs(residual).max() <= VERIFY_TOL * scale and cones_ok and grip_ok and np.isfinite(z).all())

    def _beyond_reach(self, G: np.ndarray, mu: float, b: np.ndarray, direction: np.ndarray | None) -> bool:
        """Is a stalled problem on the edge of feasibility? Exactly where the friction cones just stop reaching
        (a normal tilted by the friction angle itself) the forces needed grow without bound, the optimum is not
        attained and the interior-point method fails instead of certifying anything. If the same problem with mu
        smaller by a relative `BOUNDARY_REL_MU` is certified infeasible, the grasp is on that edge and is treated as
        unable to balance (LC 0, no finite grip force), which is the limit of the values from below."""
        A = self.matrix(G, mu * (1.0 - BOUNDARY_REL_MU), direction)
        sol = clarabel.DefaultSolver(self.P, self.q, A, b, self.cones, self.settings).solve()
        return sol.status in _INFEASIBLE


@lru_cache(maxsize=32)
def _template(n: int, objective: Objective, rows: int = 6) -> _Template:
    return _Template(n, objective, rows)


@dataclass(frozen=True)
class Units:
    """The SOCP's units: forces in `force_n` (the external force, m g), lengths in `length_m` (the grasp width, at
    least MIN_WIDTH_M); `width_m` is the grasp width itself, to which the line tests are relative."""

    force_n: float
    length_m: float
    width_m: float


def grasp_units(points: np.ndarray, w_ext: np.ndarray, grip_n: float = 0.0) -> Units:
    """m g (else the grip force, else 1 N) and the largest distance between two contacts, at least MIN_WIDTH_M
    (a single contact: 1 m)."""
    f = float(np.linalg.norm(w_ext[:3]))
    if not f > 0:
        f = float(grip_n) if grip_n > 0 else 1.0
    if len(points) == 2:
        d = points[1] - points[0]
        width = float(np.sqrt(d @ d))
    else:
        d = points[:, None, :] - points[None, :, :]
        width = float(np.sqrt(np.einsum("ijk,ijk->ij", d, d).max())) if len(points) > 1 else 0.0
    if len(points) < 2:
        width = 1.0
    return Units(force_n=f, length_m=max(width, MIN_WIDTH_M), width_m=width)


def axis_structure(points: np.ndarray, normals: np.ndarray, gamma: np.ndarray, units: Units
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """(a point on the line, its unit direction) when every contact lies on one line (to LINE_RTOL W) and no
    torsion acts along it (gamma_i |n_i . a| <= LINE_RTOL W): then no contact force has a moment about that line.
    W is the grasp width itself, so a grasp a picometre wide is decided as its 6 cm enlargement; contacts within
    LINE_RTOL L (L at least MIN_WIDTH_M) are one point. None otherwise (or for a single contact)."""
    if len(points) < 2:
        return None
    d = points - points[0]
    far = 1 if len(points) == 2 else int(np.argmax(np.einsum("ij,ij->i", d, d)))
    span = float(np.sqrt(d[far] @ d[far]))
    if not span > LINE_RTOL * units.length_m:
        return None  # coincident contacts: no line
    tol = LINE_RTOL * units.width_m
    a = d[far] / span
    if len(points) > 2:  # two contacts are always on one line
        off = d - np.outer(d @ a, a)
        if np.sqrt(np.einsum("ij,ij->i", off, off)).max() > tol:
            return None
    if (np.abs(gamma * (normals @ a)) > tol).any():
        return None
    return points[0], a


def torsion_frame(normals: np.ndarray, gamma: np.ndarray, width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) rows: an orthonormal frame of moment space ordered by how much torsion acts along each axis (the right
    singular vectors of the torsion axes gamma_i n_i), and (3,) which axes no torsion acts along (to LINE_RTOL W, and
    1e-12 of the strongest).
    Two contacts twist only in the plane of their normals: about its normal only lever arms balance a moment, and
    in this frame that is one equation, not a difference of torsion terms a million times larger."""
    _, sv, vt = np.linalg.svd(normals * gamma[:, None], full_matrices=True)
    strength = np.zeros(3)
    strength[: len(sv)] = sv
    return vt, strength <= max(LINE_RTOL * width_m, 1e-12 * strength[0])  # (and the SVD's rounding)


def _line_frame(a: np.ndarray) -> np.ndarray:
    """(3, 3): rows a, b1, b2, an orthonormal frame whose first axis is a."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    b1 = np.cross(a, helper)
    b1 /= np.linalg.norm(b1)
    return np.stack([a, b1, np.cross(a, b1)])


@dataclass(frozen=True)
class _Scaled:
    """A balance problem in SOCP units: maps G (n, rows, 4) from contact forces in units of m g, external wrench w
    (rows,), and the rows' transform T (rows, 6) from a wrench about the CoM in N, N m to them (a disturbance
    direction goes through it too)."""

    G: np.ndarray
    w: np.ndarray
    T: np.ndarray
    units: Units
    on_line: bool  # the contacts are on one line without torsion along it: row 3 (if kept) is the moment about it
    unbalanceable: bool  # geometry has decided: the external moment about the contact line cannot be balanced


def _scaled_problem(points: np.ndarray, normals: np.ndarray, com: np.ndarray, w_ext: np.ndarray,
                    gamma: float | np.ndarray, grip_n: float = 0.0, keep_axis_row: bool = False) -> _Scaled:
    """Scale the problem (`Units`), with moments about the first contact (not the CoM), so that the contacts' lever
    arms enter as their differences, not as differences of two CoM arms that can be 1e10 times longer. Where the
    contacts are on one line without torsion along it, the moments are taken in the frame (a, b1, b2) and the a row
    is dropped (or, with `keep_axis_row`, kept with its contact coefficients exactly zero). Lever arms below
    LINE_RTOL L are zero (such contacts are one point), and each moment row is divided by its largest contact
    coefficient where that is below 1, so that a row only tiny lever arms can meet (contacts a picometre apart) is
    an equation the solver resolves, not one it meets to its tolerance whatever the forces."""
    n = len(points)
    gam = np.full(n, gamma, dtype=float) if np.ndim(gamma) == 0 else np.asarray(gamma, dtype=float)
    units = grasp_units(points, w_ext, grip_n)
    p0 = points[0]
    pts = points
    if n > 2 or units.width_m <= LINE_RTOL * units.length_m:  # (two contacts: their distance is the width)
        lever = points - p0
        near = np.einsum("ij,ij->i", lever, lever) <= (LINE_RTOL * units.length_m) ** 2
        pts = np.where(near[:, None], p0, points)
    G = contact_maps(pts, normals, p0)
    G[:, 3:, 3] *= gam[:, None]  # torsion tau = gamma s
    line = axis_structure(points, normals, gam, units)
    inv_f, inv_m = 1.0 / units.force_n, 1.0 / (units.force_n * units.length_m)
    rx, ry, rz = (com - p0).tolist()
    # wrench about the CoM (N, N m) -> rows: moments about p0 in the frame R, R (M + (com - p0) x F)
    T = np.diag([inv_f] * 3 + [inv_m] * 3)
    frame = None
    if line is not None:
        frame, free = _line_frame(line[1]), np.array([True, False, False])
    elif gam.max() > TORSION_FRAME_RATIO * units.width_m:
        frame, free = torsion_frame(normals, gam, max(units.width_m, LINE_RTOL * units.length_m))
    if frame is None:
        T[3:, :3] = [[0.0, -rz * inv_m, ry * inv_m], [rz * inv_m, 0.0, -rx * inv_m], [-ry * inv_m, rx * inv_m, 0.0]]
        G[:, 3:] /= units.length_m  # the forces z are in units of m g too
        Gs = G
    else:
        T[3:, :3] = inv_m * (frame @ np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]]))
        T[3:, 3:] = inv_m * frame
        Gs = np.empty_like(G)
        Gs[:, :3] = G[:, :3]
        Gs[:, 3:] = np.einsum("rk,ikc->irc", frame, G[:, 3:]) / units.length_m
        if line is not None:
            Gs[:, 3, :] = 0.0  # exactly: forces through points of the line have no moment about it
        else:
            Gs[:, 3 + np.flatnonzero(free), 3] = 0.0  # exactly: no torsion about these axes
    peak = np.abs(Gs[:, 3:]).max(axis=(0, 2))
    if peak.min() < 1.0:  # rows only small coefficients meet: in units of their largest (not below LINE_RTOL W)
        small = (peak > LINE_RTOL * max(units.width_m / units.length_m, LINE_RTOL)) & (peak < 1.0)
        row = np.ones(6)
        row[3:][small] = 1.0 / peak[small]
        Gs *= row[None, :, None]
        T = row[:, None] * T
    ws = T @ w_ext
    unbalanceable = line is not None and bool(abs(ws[3]) > MOMENT_RTOL)
    if line is None:  # a moment no contact can exert (contacts at one point, torsion about one axis) and the load has
        unbalanceable = bool(((peak == 0) & (np.abs(ws[3:]) > MOMENT_RTOL)).any())
    if line is not None and not keep_axis_row:
        keep = [0, 1, 2, 4, 5]
        Gs, ws, T = Gs[:, keep], ws[keep], T[keep]
    return _Scaled(np.ascontiguousarray(Gs), ws, T, units, line is not None, unbalanceable)


def _solution(z: np.ndarray, n: int, sc: _Scaled, gamma: float | np.ndarray, value_scale: float) -> ForceSolution:
    local = z[: 4 * n].reshape(n, 4) * sc.units.force_n
    local[:, 3] *= gamma  # back to N m (gamma a scalar or one per contact)
    return ForceSolution(normal_forces=local[:, 0].copy(), local=local, value=float(z[-1]) * value_scale)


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

    `gamma` is one torsional length (m) for every contact or one per contact (n,). None when no forces balance
    it (decided by geometry where it can be, else by the solver)."""
    sc = _scaled_problem(points, normals, com, np.asarray(w_ext, dtype=float), gamma)
    if sc.unbalanceable:
        return None
    n = len(points)
    z = _template(n, objective, len(sc.w)).solve(sc.G, mu, sc.w)
    return None if z is None else _solution(z, n, sc, gamma, sc.units.force_n)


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
    w = gravity_wrench(mass, gravity)
    sc = _scaled_problem(points, normals, com, w, gamma, grip_n, keep_axis_row=True)
    n = len(points)
    grip = grip_n / sc.units.force_n
    out = np.empty(len(directions))
    for k, d in enumerate(np.asarray(directions, dtype=float)):
        dvec = sc.T @ np.concatenate([d, np.zeros(3)]) * sc.units.force_n  # t in units of m g
        G, wv, dv = sc.G, sc.w, dvec
        if sc.on_line and abs(dvec[3]) <= MOMENT_RTOL:  # d has no moment about the line either: geometry decides
            if sc.unbalanceable:
                out[k] = -np.inf
                continue
            keep = [0, 1, 2, 4, 5]
            G, wv, dv = np.ascontiguousarray(G[:, keep]), wv[keep], dv[keep]
        z = _template(n, "disturbance", len(wv)).solve(G, mu, wv, direction=dv, grip=grip)
        out[k] = -np.inf if z is None else float(z[-1]) * sc.units.force_n
    return out
