"""Mean value coordinates for closed triangle meshes (Ju, Schaefer and Warren, SIGGRAPH 2005).

A point x inside a closed triangle cage gets one weight per cage vertex; deformed points are W @ cage
vertices. The unnormalised weight of vertex i is the integral over the unit sphere of phi_i / r (1/m),
phi_i the piecewise-linear hat function of vertex i on the cage and r the distance to the cage along each
direction. Per triangle with unit vectors u_k = (p_k - x) / d_k, spherical sides theta_k (opposite u_k),
half-perimeter h and spherical angles phi_k, the paper's closed form is

    w_k = (theta_k - cos(phi_{k+1}) theta_{k-1} - cos(phi_{k-1}) theta_{k+1}) / (2 d_k sin(theta_{k+1}) sin(phi_{k-1}))
    cos(phi_k) = 2 sin(h) sin(h - theta_k) / (sin(theta_{k+1}) sin(theta_{k-1})) - 1

Numerical robustness (the degenerate positions):
- sin(phi_k) is taken from the triple product, det[u1, u2, u3] = sin(theta_{k+1}) sin(theta_{k-1})
  sin(phi_k) (law of sines), instead of the paper's sign * sqrt(1 - cos^2): the latter loses all digits
  when phi ~ pi, i.e. for a point close to a face. With it w_k = num_k sin(theta_k) d_{k+1} d_{k-1} / (6 V),
  6 V = (p_1 - x) . ((p_2 - p_1) x (p_3 - p_1)), and the weights stay exact as a point approaches a face
  (the paper's `pi - h < eps` test is not needed).
- theta = 2 atan2(|u_a - u_b|, |u_a + u_b|), with sin and cos from the same two norms: exact near 0 and pi
  (2 arcsin(|u_a - u_b| / 2) loses half the digits near pi, a point close to an edge).
- A point at a cage vertex takes weight 1 there. A point (nearly) in a triangle's plane
  (|sin(phi)| <= PLANE_EPS) takes that triangle's barycentric coordinates if it projects inside it, and
  otherwise the triangle contributes nothing (the paper's coplanar case).

Vectorisation: points are processed in chunks against all triangles at once, in column-wise (n, T)
arithmetic. Quantities of an edge (theta, sin, cos) are computed once per unique cage edge and gathered
per triangle; sin(h - theta) comes from the angle-difference identity, so a (point, triangle) pair costs
two sines plus 1.5 arctangents.

`columns` restricts the output to some cage vertices: then only the triangles touching them are evaluated,
and the normalising total must be supplied (for a box cage `cage.mean_value_total` gives it exactly).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

#: A point closer than this to a cage vertex (relative to the cage's size) takes that vertex's weight.
VERTEX_EPS = 1e-12
#: |sin(phi)| below this: the point lies in the triangle's plane; on the triangle if it projects inside it
#: (barycentric weights), else the triangle contributes nothing.
PLANE_EPS = 1e-9
#: Barycentric slack for "projects inside the triangle".
BARY_TOL = 1e-9
#: The temporaries of one chunk stay below this (MB) whatever the budget: larger chunks leave the cache and
#: run up to twice slower (measured 1.6 s at 64 MB, 0.78 s at 16-24 MB for 1,500 active points of a 2,000-vertex
#: scan; docs/PERFORMANCE.md). Every weight is computed element by element, so the chunking never changes it.
CACHE_CHUNK_MB = 16.0


class _Topology:
    """Triangles, their unique edges and the scatter from corner contributions to output columns."""

    def __init__(self, n_vertices: int, faces: np.ndarray, columns: np.ndarray | None):
        faces = np.asarray(faces, dtype=np.int64)
        n_cols = n_vertices if columns is None else len(columns)
        col_of = np.arange(n_vertices) if columns is None else np.full(n_vertices, -1)
        if columns is not None:
            col_of[columns] = np.arange(len(columns))
            faces = faces[np.any(col_of[faces] >= 0, axis=1)]
        # Local vertex set: the corners of the kept triangles.
        used, local = np.unique(faces, return_inverse=True)
        self.used = used
        self.faces = local.reshape(faces.shape)
        self.global_faces = faces
        # Edge opposite corner k of each triangle: (corner k+1, corner k+2), as an index into unique edges.
        opp = np.stack([self.faces[:, [1, 2]], self.faces[:, [2, 0]], self.faces[:, [0, 1]]], axis=1)
        opp = np.sort(opp, axis=2).reshape(-1, 2)
        edges, inv = np.unique(opp, axis=0, return_inverse=True)
        self.edges = edges
        self.tri_edge = inv.reshape(-1, 3)
        self.tri_edge_cols = [np.ascontiguousarray(self.tri_edge[:, k]) for k in range(3)]
        self.face_cols = [np.ascontiguousarray(self.faces[:, k]) for k in range(3)]
        # Corner contribution (triangle t, corner k) goes to column col_of[faces[t, k]] when that is >= 0.
        cols = col_of[faces]  # (T, 3)
        t_idx = np.arange(len(faces))
        rows_list, cols_list = [], []
        for k in range(3):
            keep = cols[:, k] >= 0
            rows_list.append(k * len(faces) + t_idx[keep])
            cols_list.append(cols[keep, k])
        r = np.concatenate(rows_list)
        c = np.concatenate(cols_list)
        self.scatter = sp.csr_matrix((np.ones(len(r)), (c, r)), shape=(n_cols, 3 * len(faces)))
        self.col_of_local = col_of[used]
        self.n_cols = n_cols


def _chunk(x: np.ndarray, verts: np.ndarray, top: _Topology, normals: np.ndarray,
           vertex_eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unnormalised weights (n, n_cols) of a chunk of points, plus exact weights of its degenerate rows.

    Returns (weights, special_rows, special_weights); special rows are points at a cage vertex or on a cage
    triangle, whose normalised weights are given directly.
    """
    n = len(x)
    dx = verts[:, 0][None, :] - x[:, [0]]
    dy = verts[:, 1][None, :] - x[:, [1]]
    dz = verts[:, 2][None, :] - x[:, [2]]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    at_vertex = d < vertex_eps
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_d = 1.0 / d
        ux, uy, uz = dx * inv_d, dy * inv_d, dz * inv_d
        # Per unique edge (a, b): m = |u_a - u_b| = 2 sin(theta/2) and p = |u_a + u_b| = 2 cos(theta/2), so
        # theta, sin(theta) and cos(theta) stay accurate near 0 and near pi (arcsin(m/2) would not near pi).
        a, b = top.edges[:, 0], top.edges[:, 1]
        uxa, uya, uza = (np.take(u, a, axis=1) for u in (ux, uy, uz))  # np.take: the same values, faster
        uxb, uyb, uzb = (np.take(u, b, axis=1) for u in (ux, uy, uz))
        m = np.sqrt((uxa - uxb) ** 2 + (uya - uyb) ** 2 + (uza - uzb) ** 2)
        p = np.sqrt((uxa + uxb) ** 2 + (uya + uyb) ** 2 + (uza + uzb) ** 2)
        del uxa, uya, uza, uxb, uyb, uzb
        theta_e = 2.0 * np.arctan2(m, p)
        sin_e = 0.5 * m * p
        cos_e = 0.25 * (p * p - m * m)
        th = [np.take(theta_e, top.tri_edge_cols[k], axis=1) for k in range(3)]
        st = [np.take(sin_e, top.tri_edge_cols[k], axis=1) for k in range(3)]
        ct = [np.take(cos_e, top.tri_edge_cols[k], axis=1) for k in range(3)]
        del theta_e, sin_e, cos_e
        h = th[0] + th[1] + th[2]
        h *= 0.5
        sh, ch = np.sin(h), np.cos(h)
        del h
        # 6 x signed volume of (x, p1, p2, p3) = det[p1 - x, p2 - x, p3 - x], from corner-0 differences.
        f0 = top.face_cols[0]
        vol6 = np.take(dx, f0, axis=1) * normals[:, 0]
        vol6 += np.take(dy, f0, axis=1) * normals[:, 1]
        vol6 += np.take(dz, f0, axis=1) * normals[:, 2]
        il = [np.take(inv_d, top.face_cols[k], axis=1) for k in range(3)]
        det = vol6 * il[0]
        det *= il[1]
        det *= il[2]  # det[u1, u2, u3]
        # sin(phi_k) = det / (sin(theta_k+1) sin(theta_k-1)) (law of sines): exact near phi = pi, where
        # sqrt(1 - cos^2) is not. The point is (nearly) in the triangle's plane when the smallest is ~0.
        pair = [st[1] * st[2], st[2] * st[0], st[0] * st[1]]
        near = np.abs(det) <= PLANE_EPS * np.maximum(np.maximum(pair[0], pair[1]), pair[2])
        near |= ~np.isfinite(det)
        sh2 = 2.0 * sh
        c = []
        for k in range(3):
            ck = sh * ct[k]
            ck -= ch * st[k]
            ck *= sh2
            ck /= pair[k]
            ck -= 1.0
            c.append(ck)
        del pair, sh, ch, sh2, ct
        # num_k / (2 d_k sin(theta_kp) sin(phi_km)) = num_k sin(theta_k) / (2 det d_k); zero where skipped.
        scale = np.where(near, 0.0, 0.5 / det)
        w = np.empty((3, n, len(top.faces)))
        for k in range(3):
            kp, km = (k + 1) % 3, (k + 2) % 3
            wk = w[k]
            np.multiply(c[kp], th[km], out=wk)
            wk += c[km] * th[kp]
            np.subtract(th[k], wk, out=wk)
            wk *= st[k]
            wk *= il[k]
            wk *= scale
    weights = _scatter(top, w)
    # Points on a triangle: nearly coplanar with it and projecting inside it.
    rows, tris = np.nonzero(near)
    best: dict[int, tuple[float, np.ndarray, int]] = {}
    if len(rows):
        bary, dist = _projected_barycentric(x[rows], verts[top.faces[tris]])
        inside = bary.min(axis=1) >= -BARY_TOL
        for r, t, bc, dd in zip(rows[inside], tris[inside], bary[inside], dist[inside]):
            if r not in best or dd < best[r][0]:
                best[int(r)] = (float(dd), bc, int(t))
    special = np.flatnonzero(np.any(at_vertex, axis=1) | np.isin(np.arange(n), list(best)))
    special_w = np.zeros((len(special), top.n_cols))
    for r_i, r in enumerate(special):
        if np.any(at_vertex[r]):
            col = top.col_of_local[int(np.argmin(d[r]))]
            if col >= 0:
                special_w[r_i, col] = 1.0
            continue
        _, bc, t = best[int(r)]
        bc = np.clip(bc, 0.0, None)
        bc /= bc.sum()
        for k in range(3):
            col = top.col_of_local[top.faces[t, k]]
            if col >= 0:
                special_w[r_i, col] += bc[k]
    return weights, special, special_w


def _projected_barycentric(x: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric coordinates (k, 3) of points projected on their triangles' planes, and distances to them."""
    e0, e1, v = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], x - tri[:, 0]
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ij,ij->i", v, e0)
    d21 = np.einsum("ij,ij->i", v, e1)
    den = d00 * d11 - d01 * d01
    beta = (d11 * d20 - d01 * d21) / den
    gamma = (d00 * d21 - d01 * d20) / den
    nrm = np.cross(e0, e1)
    dist = np.abs(np.einsum("ij,ij->i", v, nrm)) / np.linalg.norm(nrm, axis=1)
    return np.stack([1.0 - beta - gamma, beta, gamma], axis=1), dist


def _scatter(top: _Topology, w: np.ndarray) -> np.ndarray:
    """Sum corner contributions w (3, n, T) into columns: (n, n_cols)."""
    n = w.shape[1]
    stacked = w.transpose(0, 2, 1).reshape(-1, n)  # rows k * T + t
    return np.asarray(top.scatter @ stacked).T


def mean_value_coordinates(
    points: np.ndarray,
    cage_vertices: np.ndarray,
    cage_faces: np.ndarray,
    *,
    columns: np.ndarray | None = None,
    totals: np.ndarray | None = None,
    dtype: type = np.float64,
    memory_mb: float = 64.0,
    transposed: bool = False,
) -> np.ndarray:
    """Mean value coordinates (n_points, n_columns) of points w.r.t. a closed, consistently wound cage.

    Without `columns` all cage vertices are returned and each row is normalised by its own sum. With
    `columns` only those cage vertices are returned, computed from the triangles touching them, and
    `totals` (n_points,) must give each point's sum of unnormalised weights over the whole cage. The work
    is chunked over points so that temporaries stay near `memory_mb` (at most `CACHE_CHUNK_MB`); the result
    is stored as `dtype` (computation is always float64), as (n_columns, n_points) if `transposed`.
    """
    x = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cv = np.asarray(cage_vertices, dtype=np.float64)
    cf = np.asarray(cage_faces, dtype=np.int64)
    if columns is not None:
        columns = np.asarray(columns, dtype=np.int64)
        if totals is None:
            raise ValueError("mean_value_coordinates: `columns` needs the per-point `totals`")
    top = _Topology(len(cv), cf, columns)
    verts = cv[top.used]
    tri = verts[top.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    scale = float(np.linalg.norm(cv.max(axis=0) - cv.min(axis=0))) if len(cv) else 1.0
    vertex_eps = VERTEX_EPS * max(scale, 1e-30)
    n_t = max(len(top.faces), 1)
    # About 40 float64 temporaries of (chunk, T) and 12 of (chunk, E) per chunk.
    per_point = 8.0 * (40 * n_t + 12 * len(top.edges) + 8 * len(verts))
    chunk = int(max(1, min(len(x), min(memory_mb, CACHE_CHUNK_MB) * 2**20 // per_point)))
    out: np.ndarray = np.empty((top.n_cols, len(x)) if transposed else (len(x), top.n_cols), dtype=dtype)
    for start in range(0, len(x), chunk):
        sl = slice(start, min(start + chunk, len(x)))
        w, special, special_w = _chunk(x[sl], verts, top, normals, vertex_eps)
        norm = w.sum(axis=1) if columns is None else np.asarray(totals, dtype=np.float64)[sl]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = w / norm[:, None]
        if len(special):
            w[special] = special_w
        if transposed:
            out[:, sl] = w.T
        else:
            out[sl] = w
    return out
