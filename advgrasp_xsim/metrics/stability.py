"""Grasp stability GS: the epsilon quality (Ferrari-Canny) of the contact wrench primitives.

GS is the distance from the origin to the boundary of the convex hull of the primitives, i.e. the
smallest facet offset of the hull (this equals the per-facet QP that Dex-Net solves, far cheaper). It is
0 when the origin is not strictly inside the hull (no force closure), including when the primitives do
not span the 6D wrench space.

Two exact ways to the same number:

- Two contacts (the `wrench_primitives` of a two-finger grasp, recognised from the points themselves): each
  contact's 2 m primitives are the vertices of a prism c_i + B_i Q, one affine image of the standard prism
  Q = conv{(cos a_k, sin a_k, +-1)} (B_i's columns are mu T1, mu T2 and the torsion wrench gamma n). The two
  prisms' 3-flats always share exactly one direction B_1 k1 = -B_2 k2 (forces along n1 x n2 plus the torsions
  that balance their moments; found as the null vector of [B_1 B_2]), so in the coordinates
  (q, beta, tau) of x = c_1 + B_1 q + B_2 P beta + tau (c_2 - c_1), P spanning the plane normal to k2, prism 1
  is Q at tau = 0 and prism 2 an affine image of Q at tau = 1 (a Cayley polytope). Its facets are known in
  closed form: a facet N_f of prism 1 with a facet N_g of prism 2 where lam = -(N_f . k1) / (N_g . k2) > 0
  (the two normals agree on the shared direction), and an edge e of one prism with all of the other (normal
  +-k x e). That is (m + 2)^2 + 12 m candidate hyperplanes from Q's m + 2 facets and 3 m edges, every one of them
  supporting, and among them every facet of the hull: the epsilon quality is their smallest offset, computed
  with 6x6 algebra. No hull is built; qhull's 780 simplicial facets (m = 8) are never enumerated.
- Anything else (three or more contacts, points that are not two prisms, or coordinates too ill conditioned
  for 1e-9: `MAX_CONDITION`): qhull, the facet offsets of the hull (`hull_epsilon_quality`, the method before
  the closed form existed). qhull's premerging of coplanar facets dominates its cost on these inputs, and the
  offsets of the nearest hyperplane do not depend on merging, so qhull runs with `Q0` (no premerge) first; if
  qhull reports a precision problem it is rerun with its default merging.

tests/test_metrics_gs_exact.py compares the two, value for value (1e-9 relative), on a hypothesis sample and on
all 300 suite grasps; docs/METRICS.md has the derivation.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import lapack
from scipy.spatial import _qhull

from advgrasp_xsim.vecmath import cross

#: Offsets closer to zero than this (in wrench units) are treated as the origin on the boundary.
CLOSURE_TOL = 1e-9
#: The closed form is used only where its coordinates are this well conditioned (||K||_F ||K^-1||_F for the basis K,
#: and the gap of [B_1 B_2]'s fifth singular value): its rounding error grows with them, and above this it could
#: exceed 1e-9 relative; qhull takes over.
MAX_CONDITION = 1e6
#: Relative tolerance of the structure check (the points are the two prisms) and of the edge planes' support test.
STRUCTURE_RTOL = 1e-12
_EYE6 = np.eye(6)


def _facet_offsets(points: np.ndarray, options: bytes) -> np.ndarray:
    q = _qhull._Qhull(b"i", points, options, required_options=b"")
    try:
        _, equations = q.get_hull_facets()
    finally:
        q.close()
    return np.asarray(equations)[:, -1]


def hull_epsilon_quality(wrenches: np.ndarray) -> float:
    """Epsilon quality from qhull's facets of the hull of `wrenches` (k, d); 0 without force closure."""
    pts = np.ascontiguousarray(wrenches, dtype=np.float64)
    d = pts.shape[1]
    if len(pts) <= d or np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-10) < d:
        return 0.0
    try:
        offsets = _facet_offsets(pts, b"Q0")
    except _qhull.QhullError:
        try:
            offsets = _facet_offsets(pts, b"")
        except _qhull.QhullError:
            return 0.0  # flat within qhull's precision: no 6D interior
    eps = float(-offsets.max())  # qhull facets: normal . x + offset <= 0 inside, unit normals
    return eps if eps > CLOSURE_TOL else 0.0


@lru_cache(maxsize=8)
def _prism(m: int) -> tuple[np.ndarray, ...]:
    """Constants of the standard prism Q for m cone edges, vertices in `wrench_primitives` order (edge k, then the
    +/- torsion sign): `read` (4, 2m) takes a contact's primitives to (c_i, B_i's three columns); `homog` (2m, 4)
    rebuilds them; facet normals (m + 2, 3) and offsets; per edge e (3m of them) the matrix of k -> k x e (3, 3)
    and the products e x v with every vertex v (3m, 2m, 3), so that (k x e) . v = k . (e x v)."""
    a = 2 * np.pi * np.arange(m) / m
    verts = np.stack([np.repeat(np.cos(a), 2), np.repeat(np.sin(a), 2), np.tile([1.0, -1.0], m)], axis=1)
    mid = a + np.pi / m
    normals = np.concatenate([[[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
                              np.stack([np.cos(mid), np.sin(mid), np.zeros(m)], axis=1)])
    offsets = np.concatenate([[1.0, 1.0], np.full(m, np.cos(np.pi / m))])
    read = np.stack([np.full(2 * m, 0.5 / m), np.repeat(np.cos(a), 2) / m, np.repeat(np.sin(a), 2) / m,
                     np.tile([0.5, -0.5], m) / m])
    homog = np.concatenate([np.ones((2 * m, 1)), verts], axis=1)
    k = np.arange(m)
    top = np.stack([2 * k, 2 * ((k + 1) % m)], axis=1)
    edges = np.concatenate([top, top + 1, np.stack([2 * k, 2 * k + 1], axis=1)])
    e = verts[edges[:, 1]] - verts[edges[:, 0]]
    # k x e = -[e]_x k: rows of the (3, 3) matrix per edge
    skew = np.zeros((len(e), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2] = e[:, 2], -e[:, 1]
    skew[:, 1, 0], skew[:, 1, 2] = -e[:, 2], e[:, 0]
    skew[:, 2, 0], skew[:, 2, 1] = e[:, 1], -e[:, 0]
    ev = cross(e[:, None, :], verts[None, :, :])
    out = (read, homog, normals, offsets, skew, ev)
    for arr in out:
        arr.setflags(write=False)
    return out


def _complement(k: np.ndarray) -> np.ndarray:
    """(3, 2): an orthonormal basis of the plane normal to the 3-vector `k`."""
    x, y, z = k / np.sqrt(k @ k)
    if abs(x) < 0.9:  # k x (1, 0, 0), then k x that
        p1 = np.array([0.0, z, -y]) / np.sqrt(y * y + z * z)
    else:  # k x (0, 1, 0)
        p1 = np.array([-z, 0.0, x]) / np.sqrt(x * x + z * z)
    p2 = np.array([y * p1[2] - z * p1[1], z * p1[0] - x * p1[2], x * p1[1] - y * p1[0]])
    return np.stack([p1, p2], axis=1)


def two_prism_epsilon(wrenches: np.ndarray) -> float | None:
    """Epsilon quality of two contacts' primitives in closed form (module docstring), or None where it does not
    apply: the points are not two contacts' `wrench_primitives`, or the coordinates are ill conditioned."""
    k = len(wrenches)
    if wrenches.ndim != 2 or wrenches.shape[1] != 6 or k % 4 or k < 12:
        return None
    m = k // 4
    read, homog, normals, offsets, skew, ev = _prism(m)
    w = wrenches.reshape(2, 2 * m, 6)
    cb = read @ w  # (2, 4, 6): c_i, then B_i's columns as rows
    scale = float(np.abs(wrenches).max())
    if not scale > 0 or np.abs(homog @ cb - w).max() > 10 * STRUCTURE_RTOL * scale:
        return None  # not two contacts' primitive prisms
    c1 = cb[0, 0]
    B1, B2 = cb[0, 1:].T, cb[1, 1:].T  # (6, 3)
    _, sv, vt, info = lapack.dgesvd(np.concatenate([B1, B2], axis=1))
    if info != 0:
        return None
    if not (sv[5] <= 10 * STRUCTURE_RTOL * sv[0] and sv[4] * MAX_CONDITION > sv[0]):
        return None  # not the single shared direction of the two prisms' 3-flats
    k1, k2 = vt[5, :3], vt[5, 3:]
    if not (k1 @ k1 > 1e-12 and k2 @ k2 > 1e-12):
        return None
    P = _complement(k2)
    K = np.concatenate([B1, B2 @ P, (cb[1, 0] - c1)[:, None]], axis=1)
    _, _, Kinv, info = lapack.dgesv(K, _EYE6)
    G = Kinv.T  # x-space normal of (phi, beta, theta): G[:, :3] phi + G[:, 3:5] beta + G[:, 5] theta
    with np.errstate(over="ignore", invalid="ignore"):
        if info != 0 or not np.isfinite(G).all() or not np.sqrt((K * K).sum() * (G * G).sum()) <= MAX_CONDITION:
            return None
    Gphi, gth = G[:, :3].T, G[:, 5]
    Gpsi = P @ G[:, 3:5].T  # psi (in prism 2's frame, normal to k2) -> x-space
    # facet f of prism 1 with facet g of prism 2: phi = N_f, psi = lam N_g, lam = -(N_f . k1) / (N_g . k2) > 0
    s2 = normals @ k2
    ok2 = np.abs(s2) > STRUCTURE_RTOL
    lam = -(normals @ k1)[:, None] / np.where(ok2, s2, 1.0)[None, :]
    theta = offsets[:, None] - lam * offsets[None, :]
    U = (normals @ Gphi)[:, None, :] + lam[..., None] * (normals @ Gpsi)[None, :, :] + theta[..., None] * gth
    pairs = np.where((lam > 0) & ok2[None, :], (offsets[:, None] + U @ c1) / np.sqrt((U * U).sum(axis=2)), np.inf)
    # an edge of one prism with all of the other: phi = +-k1 x e (psi 0) or psi = +-k2 x e (phi 0)
    phi, psi = skew @ k1, skew @ k2  # (3m, 3)
    hp, hq = ev @ k1, ev @ k2  # (3m, 2m): (k x e) . v
    eta = np.concatenate([hp.max(axis=1), -hp.min(axis=1)])  # support of +phi, -phi
    ups, uqs = phi @ Gphi, psi @ Gpsi
    Ue = np.concatenate([ups, -ups, uqs, -uqs])
    Ue[: len(eta)] += eta[:, None] * gth
    Ue[len(eta):] -= np.concatenate([hq.max(axis=1), -hq.min(axis=1)])[:, None] * gth
    num = Ue @ c1
    num[: len(eta)] += eta
    norm = np.sqrt((Ue * Ue).sum(axis=1))
    edges = np.where(norm > 0, num / np.where(norm > 0, norm, 1.0), np.inf)
    return float(min(pairs.min(), edges.min()))


def epsilon_quality(wrenches: np.ndarray) -> float:
    """Distance from the origin to the hull boundary of `wrenches` (k, d); 0 without force closure."""
    pts = np.ascontiguousarray(wrenches, dtype=np.float64)
    eps = two_prism_epsilon(pts) if pts.ndim == 2 and pts.shape[1] == 6 else None
    if eps is None:
        return hull_epsilon_quality(pts)
    return eps if eps > CLOSURE_TOL else 0.0
