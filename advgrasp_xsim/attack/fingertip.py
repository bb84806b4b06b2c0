"""Fingertip-aware contacts for the attack: where a flat pad touches a candidate shape, and perturbed hand poses.

Why (docs/ATTACK.md, "Why attacks did not transfer"): the paper's objective sees one contact per finger, the
face its closing line meets. A flat pad closing along that line first touches whatever reaches farthest toward
it inside its footprint, often millimetres ahead of the line's contact and several millimetres beside it, and
the engines report the contact normal of that touch, not of the face on the line. So for a `pad` fingertip:

- **Contact set.** Sweep the pad's footprint rectangle (width x length, centred on the closing line) along the
  closing direction; its first touch is the smallest travel s of any surface vertex inside the footprint; the
  touching points are the footprint's vertices within `tol_m` of it.
- **Contact point.** The pressure centre: the centroid of the touching points, on the first-touch plane.
- **Contact normal.** The flat pad's: when the touching points span an area (both principal spreads at least
  `flat_spread_m`), the pad rests flat on them and the normal is the closing direction. When they do not (a
  single point or one line of points, usually at the footprint's edge on a curved or tilted surface) the pad
  touches an edge or a vertex and the normal is the surface's there (the area-weighted normal of the touching
  vertices), which is what the engines report in that case (measured in PyBullet, docs/ATTACK.md). The default
  tolerance, 1 mm, is about how far the pads sink into the hulls under load in the engines.
- **Torsion from the patch.** The patch adds mu x (mean distance of the touching points from the centre) to the
  torsional length of the contact model (a uniformly loaded patch twists against that friction torque).

The convex pieces (CoACD) that the engines collide with fill dents but keep the extreme points, and the first
touch of a flat pad depends only on extreme points in the footprint, so this model sees the same thing as an
engine colliding with the hulls; a point contact on a dent's face does not.

**Robustness.** The hand's pose in a trial is not exact (force control, the object turning up to the slip
limit): the objective is the expectation (or the worst case) over the nominal grasp and `n` rigidly perturbed
ones (rotation about the grasp centre with a normal angle of `sigma_rot_deg`, translation with per-axis
sigma `sigma_m`), drawn once from their own seeded generator, so the annealing's random stream is untouched.

Everything is vectorised over (lines x vertices); a mesh whose vertices miss a footprint (very coarse meshes)
falls back to the closing line's own contact for that finger.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from advgrasp_xsim.models import Grasp


def pad_axes(closing: np.ndarray, approach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Width and length axes (n, 3) of each finger's pad, as `backends.grippers.build_gripper` orients them."""
    widths, lengths = [], []
    for c in closing:
        v = -approach - c * float(c @ -approach)
        if np.linalg.norm(v) < 1e-6:
            helper = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            v = helper - c * float(c @ helper)
        length = v / np.linalg.norm(v)
        lengths.append(length)
        widths.append(np.cross(length, c))
    return np.array(widths), np.array(lengths)


@dataclass(frozen=True)
class PadLines:
    """Closing lines of the nominal grasp and its perturbations: arrays (k, n, 3), k = 0 the nominal grasp."""

    origins: np.ndarray
    closing: np.ndarray
    width: np.ndarray
    length: np.ndarray

    @property
    def n_poses(self) -> int:
        return self.origins.shape[0]


def perturbed_lines(grasp: Grasp, n_perturb: int, sigma_m: float, sigma_rot_deg: float, seed: int) -> PadLines:
    """The nominal grasp's lines plus `n_perturb` rigid perturbations of the whole hand (seeded, reproducible).

    Each perturbation rotates every line about the grasp centre (mean of the line points) by an angle drawn
    from N(0, sigma_rot_deg) about a uniformly random axis, then translates it by N(0, sigma_m^2) per axis.
    """
    pts = grasp.contact_array()
    closing = grasp.closing_array()
    w, ln = pad_axes(closing, grasp.approach_array())
    centre = pts.mean(axis=0)
    rng = np.random.default_rng([int(seed), 13])
    origins, cls, ws, ls = [pts], [closing], [w], [ln]
    for _ in range(int(n_perturb)):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rot = Rotation.from_rotvec(axis * np.radians(rng.normal(0.0, sigma_rot_deg))).as_matrix()
        t = rng.normal(0.0, sigma_m, size=3)
        origins.append((pts - centre) @ rot.T + centre + t)
        cls.append(closing @ rot.T)
        ws.append(w @ rot.T)
        ls.append(ln @ rot.T)
    return PadLines(np.array(origins), np.array(cls), np.array(ws), np.array(ls))


def vertex_face_incidence(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(V, F) 0/1 matrix: summing face normals (twice the area long) per vertex gives area-weighted vertex normals."""
    f = np.asarray(faces, dtype=np.int64)
    rows = f.reshape(-1)
    cols = np.repeat(np.arange(len(f)), 3)
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, len(f)))


@dataclass(frozen=True)
class PadContacts:
    """One pad contact per line (L = poses x fingers, flattened pose-major): SI units.

    `points` (L, 3) pressure centres; `normals` (L, 3) inward unit normals; `first_m` (L,) travel of the first
    touch relative to the line origin along closing; `count` (L,) touching vertices (0 = none in the footprint);
    `flat` (L,) whether the pad rests flat; `radius_m` (L,) mean distance of the touching points from the centre;
    `touching` (L, V) which vertices touch.
    """

    points: np.ndarray
    normals: np.ndarray
    first_m: np.ndarray
    count: np.ndarray
    flat: np.ndarray
    radius_m: np.ndarray
    touching: np.ndarray


def pad_contacts(
    xt: np.ndarray,
    vertex_normals: np.ndarray | None,
    origins: np.ndarray,
    closing: np.ndarray,
    width: np.ndarray,
    length: np.ndarray,
    half_w: float,
    half_l: float,
    tol_m: float,
    flat_spread_m: float,
) -> PadContacts:
    """Pad contacts of L lines (origins, closing, width, length: (L, 3)) on vertices `xt` (3, V).

    `vertex_normals` (3, V) are outward, any length (area-weighted sums); None means every normal is the pad's.
    """
    ox = np.einsum("lk,lk->l", origins, closing)
    s = closing @ xt - ox[:, None]  # (L, V) travel along closing, relative to the line origin
    a = width @ xt - np.einsum("lk,lk->l", origins, width)[:, None]
    b = length @ xt - np.einsum("lk,lk->l", origins, length)[:, None]
    inside = (np.abs(a) <= half_w) & (np.abs(b) <= half_l)
    s_in = np.where(inside, s, np.inf)
    first = s_in.min(axis=1)
    sel = s_in <= (first + tol_m)[:, None]  # inf rows select nothing
    wsel = sel.astype(float)
    count = wsel.sum(axis=1)
    denom = np.maximum(count, 1.0)
    am = (wsel * a).sum(axis=1) / denom
    bm = (wsel * b).sum(axis=1) / denom
    da, db = a - am[:, None], b - bm[:, None]
    caa = (wsel * da * da).sum(axis=1) / denom
    cbb = (wsel * db * db).sum(axis=1) / denom
    cab = (wsel * da * db).sum(axis=1) / denom
    # smaller principal variance of the touching points in the pad plane
    half_tr, det = (caa + cbb) / 2, caa * cbb - cab * cab
    lam_min = half_tr - np.sqrt(np.maximum(half_tr * half_tr - det, 0.0))
    flat = (count >= 3) & (lam_min >= flat_spread_m * flat_spread_m)
    radius = (wsel * np.sqrt(da * da + db * db)).sum(axis=1) / denom
    first_f = np.where(np.isfinite(first), first, 0.0)
    points = origins + first_f[:, None] * closing + am[:, None] * width + bm[:, None] * length
    normals = closing.copy()
    if vertex_normals is not None:
        edge = ~flat & (count > 0)
        if np.any(edge):
            outward = wsel[edge] @ vertex_normals.T  # (l, 3) sum of the touching vertices' normals
            inward = -outward
            norm = np.linalg.norm(inward, axis=1)
            ok = (norm > 0) & (np.einsum("lk,lk->l", inward, closing[edge]) > 0)
            inward[ok] /= norm[ok, None]
            inward[~ok] = closing[edge][~ok]
            normals[edge] = inward
    return PadContacts(points=points, normals=normals, first_m=first_f, count=count.astype(np.int64), flat=flat,
                       radius_m=radius, touching=sel)


__all__ = ["PadContacts", "PadLines", "pad_axes", "pad_contacts", "perturbed_lines", "vertex_face_incidence"]
