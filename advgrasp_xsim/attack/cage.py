"""The deformation cage: an axis-aligned box around the object, each face a square grid of control points.

The box is the object's bounding box grown by a margin and then rounded up, per axis, to a whole number of
cells of the cage size, so every grid cell is an exact square of side `cage_size` metres and every object
vertex lies strictly inside. Each square is split into two triangles wound outward: the subdivided box is a
closed triangle cage, and its grid vertices are the control points.

Because the cage's surface is the plain box whatever the grid, the total unnormalised mean value weight of a
point, the integral of 1/r over the directions seen from it, has a closed form (`mean_value_total`). That
lets `mvc` compute exact normalised weights for a subset of the control points from the triangles around
that subset alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from advgrasp_xsim.errors import UserError

#: Default upper bound on the control points of one cage (grid vertices over the six faces).
MAX_CAGE_POINTS = 250_000


@dataclass(frozen=True)
class BoxCage:
    """A subdivided box cage: corners `lo`, `hi` (m), square cell side `cell` (m), `counts` cells per axis.

    `vertices` (C, 3) are the control points in metres, `faces` (T, 3) the outward-wound cage triangles.
    """

    lo: np.ndarray
    hi: np.ndarray
    cell: float
    counts: tuple[int, int, int]
    vertices: np.ndarray
    faces: np.ndarray
    _adjacency: sp.csr_matrix | None = field(default=None, repr=False, compare=False)

    @property
    def n_points(self) -> int:
        return len(self.vertices)

    def adjacency(self) -> sp.csr_matrix:
        """Control-point adjacency along cage triangle edges (C, C), boolean CSR."""
        if self._adjacency is None:
            f = self.faces
            rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
            cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
            adj = sp.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)), shape=(self.n_points,) * 2)
            object.__setattr__(self, "_adjacency", adj)
        return self._adjacency

    def strictly_inside(self, points: np.ndarray, tol: float = 0.0) -> bool:
        """True if every point is inside the box by more than `tol` metres."""
        return bool(np.all(points > self.lo + tol) and np.all(points < self.hi - tol))


def surface_point_count(counts: tuple[int, int, int] | np.ndarray) -> int:
    """Number of grid vertices on the surface of a box with `counts` cells per axis."""
    nx, ny, nz = (int(c) for c in counts)
    return (nx + 1) * (ny + 1) * (nz + 1) - max(nx - 1, 0) * max(ny - 1, 0) * max(nz - 1, 0)


def cage_counts(lo: np.ndarray, hi: np.ndarray, cage_size: float,
                margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Box corners and cells per axis for points spanning [lo, hi], grown by `margin` and rounded to whole cells."""
    ext = (hi - lo) + 2 * margin
    counts = np.maximum(1, np.ceil(ext / cage_size - 1e-9)).astype(int)
    centre = (lo + hi) / 2
    half = counts * cage_size / 2
    return centre - half, centre + half, counts


def box_cage(points: np.ndarray, cage_size: float, margin: float, max_points: int = MAX_CAGE_POINTS) -> BoxCage:
    """The subdivided bounding-box cage of `points` (m): square cells of side `cage_size`, gap >= `margin`.

    Raises UserError when the grid would have more than `max_points` control points (object too large for
    the cage size), before allocating anything of that size.
    """
    if not (cage_size > 0 and np.isfinite(cage_size)):
        raise UserError(f"cage size must be a positive length in metres, got {cage_size}")
    if not (margin > 0 and np.isfinite(margin)):
        raise UserError(f"cage margin must be a positive length in metres, got {margin}")
    p_lo, p_hi = points.min(axis=0), points.max(axis=0)
    lo, hi, counts = cage_counts(p_lo, p_hi, cage_size, margin)
    n_pts = surface_point_count(counts)
    if n_pts > max_points:
        raise UserError(
            f"object too large for the cage settings: a {cage_size * 1000:.2f} mm cage around its "
            f"{np.round((p_hi - p_lo) * 100, 1).tolist()} cm bounding box has {n_pts} control points, more than "
            f"the limit {max_points}; use a larger cage size, fewer cycles or a higher control-point limit"
        )
    ijk_parts: list[np.ndarray] = []
    tri_parts: list[np.ndarray] = []
    offset = 0
    for axis in range(3):
        p, q = (axis + 1) % 3, (axis + 2) % 3  # (e_p, e_q, e_axis) is right-handed
        gp, gq = np.meshgrid(np.arange(counts[p] + 1), np.arange(counts[q] + 1), indexing="ij")
        npq = gp.size
        cell = np.arange(npq).reshape(gp.shape)
        v00, v10 = cell[:-1, :-1].ravel(), cell[1:, :-1].ravel()
        v11, v01 = cell[1:, 1:].ravel(), cell[:-1, 1:].ravel()
        quad_tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
        for side, outward in ((0, -1), (counts[axis], 1)):
            ijk = np.empty((npq, 3), dtype=np.int64)
            ijk[:, axis] = side
            ijk[:, p] = gp.ravel()
            ijk[:, q] = gq.ravel()
            tris = quad_tris + offset
            if outward < 0:  # counter-clockwise in (p, q) faces +axis: reverse on the low side
                tris = tris[:, ::-1]
            ijk_parts.append(ijk)
            tri_parts.append(tris)
            offset += npq
    ijk = np.concatenate(ijk_parts)
    keys = ijk[:, 0] + (counts[0] + 1) * (ijk[:, 1] + (counts[1] + 1) * ijk[:, 2])
    uniq, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    vertices = lo + ijk[first] * cage_size
    faces = inverse.ravel()[np.concatenate(tri_parts)]
    assert len(uniq) == n_pts
    return BoxCage(lo=lo, hi=hi, cell=float(cage_size), counts=(int(counts[0]), int(counts[1]), int(counts[2])),
                   vertices=vertices, faces=faces.astype(np.int64))


def _rect_integral(a: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Antiderivative in (s, t) of a / (a^2 + s^2 + t^2)^2, a > 0: the plane part of the integral of 1/r."""
    rs = np.sqrt(a * a + s * s)
    rt = np.sqrt(a * a + t * t)
    return (s / rs * np.arctan(t / rs) + t / rt * np.arctan(s / rt)) / (2 * a)


def mean_value_total(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Integral over the unit sphere of 1 / r(u), r the distance from each point to the box surface along u (1/m).

    This is the sum of all unnormalised mean value weights of a point for any triangulation of the box,
    because the piecewise-linear hat functions sum to one on the surface. Points must be strictly inside.
    """
    x = np.asarray(points, dtype=float)
    total = np.zeros(len(x))
    for axis in range(3):
        p, q = (axis + 1) % 3, (axis + 2) % 3
        s0, s1 = lo[p] - x[:, p], hi[p] - x[:, p]
        t0, t1 = lo[q] - x[:, q], hi[q] - x[:, q]
        for a in (hi[axis] - x[:, axis], x[:, axis] - lo[axis]):
            total += (_rect_integral(a, s1, t1) - _rect_integral(a, s0, t1)
                      - _rect_integral(a, s1, t0) + _rect_integral(a, s0, t0))
    return total


def rings(adjacency: sp.csr_matrix, seeds: np.ndarray, n_rings: int) -> np.ndarray:
    """Indices of the control points within `n_rings` edges of the seeds (sorted, seeds included)."""
    mask = np.zeros(adjacency.shape[0], dtype=bool)
    mask[seeds] = True
    frontier = np.asarray(seeds)
    for _ in range(n_rings):
        nb = adjacency[frontier].indices
        new = nb[~mask[nb]]
        if len(new) == 0:
            break
        mask[new] = True
        frontier = np.unique(new)
    return np.flatnonzero(mask)
