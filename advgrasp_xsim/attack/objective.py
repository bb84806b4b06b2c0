"""The attack objectives (ALC, AGS, AdvGrasp) and their per-proposal evaluation on a moved vertex array.

    ALC      = LC + lambda2 Lap
    AGS      = lambda1 GS + lambda2 Lap
    AdvGrasp = LC + lambda1 GS + lambda2 Lap

Lap(O) = sum_v |(1/|N(v)|) sum_{v' in N(v)} (v' - v)|^2 (m^2), the uniform Laplacian over mesh edges.

The grasp is executed on every candidate shape: each finger's closing line is cast again against the
moved surface (contact point and inward normal of the first face hit from outside), the centre of mass is
that of the moved solid at uniform density, then LC and GS are computed. A shape is rejected (not scored)
when a finger misses or meets a face turned away, when a face has flipped or collapsed relative to the
original mesh, or when the enclosed volume is not positive; the topology never changes, so the surface
stays closed.

Cost per evaluation (V vertices, F faces): the vertex array is updated by the caller from the perturbed
control points only. Face normals, the signed tetrahedron volumes and the CoM are recomputed for all faces
in column-wise (F,) arithmetic (~0.2 ms for 4,000 faces; the CoM of a closed mesh is the sum of per-face
terms), the Laplacian is one sparse product, and ray casting only visits the faces that can meet a closing
line: faces whose centroid is within (face radius + slack) of a line, rebuilt when a vertex has moved by
more than a third of the slack since the last build (so no face outside the set can have reached a line).
A displacement budget rejects shapes with a vertex farther than `max_displacement_m` from its original
position (not part of the paper's method; the driver sets it to 2% of the bounding-box diagonal by
default, None here turns it off).
LC reuses the compiled Clarabel problem of `metrics.lift`; GS is only computed when the objective uses it.

`fingertip="pad"` (not in the paper; `attack.fingertip`) replaces the closing lines' point contacts by the
contacts a flat pad makes on the candidate shape, and LC and GS by their expectation (or worst case) over the
nominal grasp and a few perturbed hand poses. `fingertip="point"` (the default) is the paper's objective and
runs exactly the code path it always ran.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
import trimesh

from advgrasp_xsim.attack.fingertip import PadLines, pad_contacts, perturbed_lines, vertex_face_incidence
from advgrasp_xsim.contacts import Contacts, FingerMissError, resolve_lines
from advgrasp_xsim.metrics.evaluate import grasp_stability
from advgrasp_xsim.metrics.lift import lift_capability
from advgrasp_xsim.models import ContactModel, Grasp

Method = Literal["alc", "ags", "advgrasp"]
METHODS: tuple[str, ...] = ("alc", "ags", "advgrasp")
AttackFingertip = Literal["point", "pad"]
ATTACK_FINGERTIPS: tuple[str, ...] = ("point", "pad")
Robust = Literal["mean", "worst"]
ROBUST_MODES: tuple[str, ...] = ("mean", "worst")


@dataclass(frozen=True)
class PadModel:
    """How the `pad` objective models the fingertip (metres, degrees); see `attack.fingertip`.

    `half_w`, `half_l`: half the pad's width and length; `tol_m`: touching points lie within this of the first
    touch; `flat_spread_m`: the pad rests flat when the touching points spread at least this much both ways;
    `n_perturb` perturbed hand poses besides the nominal one (`sigma_m` translation per axis, `sigma_rot_deg`
    rotation), combined by `robust` ("mean": the expectation; "worst": the largest LC / GS, the attack must
    defeat every pose); `seed` draws the perturbations.
    """

    half_w: float
    half_l: float
    tol_m: float = 0.001
    flat_spread_m: float = 0.002
    n_perturb: int = 4
    sigma_m: float = 0.002
    sigma_rot_deg: float = 3.0
    robust: Robust = "mean"
    seed: int = 0


@dataclass(frozen=True)
class Evaluation:
    """Scores of one valid shape: objective, LC and GS (None when not needed), Lap (m^2), CoM (m), volume (m^3)."""

    objective: float
    lc: float | None
    gs: float | None
    lap: float
    com: np.ndarray
    volume: float
    contacts: Contacts


def uniform_laplacian(n_vertices: int, edges: np.ndarray) -> sp.csr_matrix:
    """L = D^-1 A - I over undirected mesh edges: (L X)_v = mean of the neighbours minus v."""
    e = np.asarray(edges, dtype=np.int64)
    rows = np.concatenate([e[:, 0], e[:, 1]])
    cols = np.concatenate([e[:, 1], e[:, 0]])
    adj = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    inv = np.where(deg > 0, 1.0 / np.maximum(deg, 1), 0.0)
    return (sp.diags(inv) @ adj - sp.eye(n_vertices)).tocsr()


def laplacian_energy(lap: sp.csr_matrix, xt: np.ndarray) -> float:
    """Lap(O) for vertices given as (3, V) rows x, y, z."""
    total = 0.0
    for k in range(3):
        lk = lap @ xt[k]
        total += float(lk @ lk)
    return total


class ShapeEvaluator:
    """Scores vertex arrays (3, V) of one mesh topology under one grasp, contact model and objective."""

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        grasp: Grasp,
        mass: float,
        contact_model: ContactModel,
        gravity: np.ndarray,
        method: Method,
        lambda1: float,
        lambda2: float,
        com_offset: np.ndarray | None = None,
        min_area_ratio: float = 0.1,
        max_displacement_m: float | None = None,
        pad: PadModel | None = None,
    ):
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}")
        self.pad = pad
        self.pad_lines: PadLines | None = None
        if pad is not None:
            self.pad_lines = perturbed_lines(grasp, pad.n_perturb, pad.sigma_m, pad.sigma_rot_deg, pad.seed)
            self._incidence = vertex_face_incidence(mesh.faces, len(mesh.vertices))
        self.mesh = mesh
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.f0, self.f1, self.f2 = (np.ascontiguousarray(self.faces[:, k]) for k in range(3))
        self.mass = float(mass)
        self.cm = contact_model
        self.gravity = np.asarray(gravity, dtype=float)
        self.method = method
        self.lambda1 = float(lambda1)
        self.lambda2 = float(lambda2)
        self.com_offset = np.zeros(3) if com_offset is None else np.asarray(com_offset, dtype=float)
        self.points = grasp.contact_array()
        self.closing = grasp.closing_array()
        self.approach = grasp.approach_array()  # orients the linearised friction cones of GS
        self.laplacian = uniform_laplacian(len(mesh.vertices), mesh.edges_unique)
        xt0 = np.ascontiguousarray(np.asarray(mesh.vertices, dtype=float).T)
        self.xt0 = xt0
        self.max_disp2 = None if max_displacement_m is None else float(max_displacement_m) ** 2
        n = self._normals(xt0)
        area2 = np.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
        self.n0 = n / area2  # original unit normals (3, F)
        self.min_area2 = min_area_ratio * area2  # a face may not shrink below this fraction of its area
        self._cand: np.ndarray | None = None
        self._cand_ref: np.ndarray | None = None
        e = mesh.edges_unique
        self._slack = float(np.linalg.norm(xt0[:, e[:, 0]] - xt0[:, e[:, 1]], axis=0).mean())
        self.rebuilds = 0

    # -- geometry -------------------------------------------------------------------------------------
    def _normals(self, xt: np.ndarray) -> np.ndarray:
        """Unnormalised face normals (3, F), twice the face areas in length."""
        return np.stack(self._geometry(xt)[1])

    def _geometry(self, xt: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """Face corners a (x, y, z columns, each (F,)) and unnormalised normals (b - a) x (c - a)."""
        x, y, z = xt
        f0, f1, f2 = self.f0, self.f1, self.f2
        ax, ay, az = x[f0], y[f0], z[f0]
        bx, by, bz = x[f1], y[f1], z[f1]
        cx, cy, cz = x[f2], y[f2], z[f2]
        e1x, e1y, e1z = bx - ax, by - ay, bz - az
        e2x, e2y, e2z = cx - ax, cy - ay, cz - az
        n = (e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x)
        return (ax, ay, az, bx + cx, by + cy, bz + cz), n

    def mass_properties(self, xt: np.ndarray) -> tuple[float, np.ndarray, tuple[np.ndarray, ...]]:
        """Volume (m^3), uniform-density CoM (m) and face normals (x, y, z columns) of vertices (3, V)."""
        (ax, ay, az, bcx, bcy, bcz), n = self._geometry(xt)
        vol6 = ax * n[0] + ay * n[1] + az * n[2]  # a . ((b - a) x (c - a)) = a . (b x c)
        volume = float(vol6.sum()) / 6.0
        if not volume > 0:
            return volume, np.full(3, np.nan), n
        com = np.array([vol6 @ (ax + bcx), vol6 @ (ay + bcy), vol6 @ (az + bcz)]) / (24.0 * volume)
        return volume, com, n

    def _candidate_faces(self, xt: np.ndarray) -> np.ndarray:
        """Faces whose centroid lies within (its distance to its farthest corner + slack) of a closing line.

        A face that meets a line has its centroid within that radius of it; after the vertices move by at most
        m the centroid moves by m and the radius grows by at most 2 m, so the set stays complete while
        3 m <= slack.
        """
        x, y, z = xt
        cx = (x[self.f0] + x[self.f1] + x[self.f2]) / 3.0
        cy = (y[self.f0] + y[self.f1] + y[self.f2]) / 3.0
        cz = (z[self.f0] + z[self.f1] + z[self.f2]) / 3.0
        r2 = np.zeros(len(cx))
        for fk in (self.f0, self.f1, self.f2):
            r2 = np.maximum(r2, (x[fk] - cx) ** 2 + (y[fk] - cy) ** 2 + (z[fk] - cz) ** 2)
        radius = np.sqrt(r2) + self._slack
        near = np.zeros(len(cx), dtype=bool)
        for o, d in zip(self.points, self.closing):
            rx, ry, rz = cx - o[0], cy - o[1], cz - o[2]
            along = rx * d[0] + ry * d[1] + rz * d[2]
            px, py, pz = rx - along * d[0], ry - along * d[1], rz - along * d[2]
            near |= px * px + py * py + pz * pz <= radius * radius
        return np.flatnonzero(near)

    def contacts(self, xt: np.ndarray) -> Contacts:
        """Cast the grasp's closing lines on vertices (3, V); FingerMissError if a finger misses."""
        if self._cand_ref is None:
            self._rebuild(xt)
        else:
            moved = float(np.abs(xt - self._cand_ref).max()) * 1.7320508075688772  # >= max |v - v_ref|
            if 3.0 * moved > self._slack:
                self._rebuild(xt)
        cand = self._cand
        assert cand is not None  # set by _rebuild
        if len(cand) == 0:
            raise FingerMissError(0, "no face near the closing lines")
        tris = np.empty((len(cand), 3, 3))
        for k, fk in enumerate((self.f0, self.f1, self.f2)):
            idx = fk[cand]
            tris[:, k, 0], tris[:, k, 1], tris[:, k, 2] = xt[0][idx], xt[1][idx], xt[2][idx]
        c = resolve_lines(self.mesh, self.points, self.closing, triangles=tris)
        return Contacts(points=c.points, normals=c.normals, faces=cand[c.faces])

    def _rebuild(self, xt: np.ndarray) -> None:
        self._cand = self._candidate_faces(xt)
        self._cand_ref = xt.copy()
        self.rebuilds += 1

    # -- scoring --------------------------------------------------------------------------------------
    def terms_needed(self) -> tuple[bool, bool]:
        """(LC needed, GS needed) by the objective."""
        return self.method in ("alc", "advgrasp"), self.method in ("ags", "advgrasp")

    def evaluate(self, xt: np.ndarray, full: bool = False) -> Evaluation | str:
        """Score vertices (3, V); returns the reason ('miss', 'flip', 'volume', 'budget',
        'solver') if the shape is rejected.

        `full` computes LC and GS whatever the objective needs (for reports).
        """
        if self.max_disp2 is not None:
            dxt = xt - self.xt0
            if float((dxt[0] ** 2 + dxt[1] ** 2 + dxt[2] ** 2).max()) > self.max_disp2:
                return "budget"
        volume, com, n = self.mass_properties(xt)
        if not volume > 0:
            return "volume"
        dots = n[0] * self.n0[0] + n[1] * self.n0[1] + n[2] * self.n0[2]
        if np.any(dots <= self.min_area2):  # flipped, or collapsed below the area fraction
            return "flip"
        try:
            contacts = self.contacts(xt)
        except FingerMissError:
            return "miss"
        com = com + self.com_offset
        if self.pad is not None:
            return self._evaluate_pad(xt, n, com, volume, contacts, full)
        need_lc, need_gs = self.terms_needed()
        lc = gs = None
        if need_lc or full:
            try:
                lc, _ = lift_capability(contacts.points, contacts.normals, com, self.mass, self.gravity,
                                        self.cm.mu, self.cm.gamma)
            except RuntimeError:  # the conic solver did not converge on this shape: do not score it
                return "solver"
        if need_gs or full:
            gs = grasp_stability(contacts, com, self.cm, self.approach)
        obj, lap = self._objective(xt, lc, gs)
        return Evaluation(objective=obj, lc=lc, gs=gs, lap=lap, com=com, volume=volume, contacts=contacts)

    def _objective(self, xt: np.ndarray, lc: float | None, gs: float | None) -> tuple[float, float]:
        """lambda2 * Lap plus the terms the method uses (LC for ALC, lambda1 * GS for AGS, both for AdvGrasp),
        and the Laplacian energy itself; the same sum, in the same order, for point and pad contacts."""
        need_lc, need_gs = self.terms_needed()
        lap = laplacian_energy(self.laplacian, xt)
        obj = self.lambda2 * lap
        if need_lc:
            obj += lc  # type: ignore[operator]
        if need_gs:
            obj += self.lambda1 * gs  # type: ignore[operator]
        return float(obj), lap

    def pad_contact_sets(self, xt: np.ndarray, n: tuple[np.ndarray, ...], line_contacts: Contacts
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pad contacts per pose: points (k, n, 3), inward normals (k, n, 3), torsional lengths (k, n) in m.

        A finger whose footprint holds no vertex falls back to its closing line's contact (point model)."""
        assert self.pad is not None and self.pad_lines is not None
        p, lines = self.pad, self.pad_lines
        k, nf = lines.n_poses, lines.origins.shape[1]
        vn = np.stack([self._incidence @ n[0], self._incidence @ n[1], self._incidence @ n[2]])
        pc = pad_contacts(xt, vn, lines.origins.reshape(-1, 3), lines.closing.reshape(-1, 3),
                          lines.width.reshape(-1, 3), lines.length.reshape(-1, 3), p.half_w, p.half_l, p.tol_m,
                          p.flat_spread_m)
        pts, nrm = pc.points.reshape(k, nf, 3), pc.normals.reshape(k, nf, 3)
        gam = (self.cm.gamma + self.cm.mu * pc.radius_m).reshape(k, nf)
        empty = (pc.count == 0).reshape(k, nf)
        if np.any(empty):
            for kk, i in zip(*np.nonzero(empty)):
                pts[kk, i], nrm[kk, i], gam[kk, i] = line_contacts.points[i], line_contacts.normals[i], self.cm.gamma
        return pts, nrm, gam

    def _evaluate_pad(self, xt: np.ndarray, n: tuple[np.ndarray, ...], com: np.ndarray, volume: float,
                      contacts: Contacts, full: bool) -> Evaluation | str:
        """LC and GS over the pad contacts of the nominal and perturbed poses, combined by `PadModel.robust`."""
        assert self.pad is not None
        pts, nrm, gam = self.pad_contact_sets(xt, n, contacts)
        need_lc, need_gs = self.terms_needed()
        pick = np.mean if self.pad.robust == "mean" else np.max
        lc = gs = None
        if need_lc or full:
            vals = []
            for kk in range(len(pts)):
                try:
                    v, _ = lift_capability(pts[kk], nrm[kk], com, self.mass, self.gravity, self.cm.mu, gam[kk])
                except RuntimeError:
                    return "solver"
                vals.append(v)
            lc = float(pick(vals))
        if need_gs or full:
            gs = float(pick([grasp_stability(Contacts(points=pts[kk], normals=nrm[kk], faces=contacts.faces), com,
                                             self.cm, self.approach) for kk in range(len(pts))]))
        obj, lap = self._objective(xt, lc, gs)
        nominal = Contacts(points=pts[0].copy(), normals=nrm[0].copy(), faces=contacts.faces)
        return Evaluation(objective=obj, lc=lc, gs=gs, lap=lap, com=com, volume=volume, contacts=nominal)
