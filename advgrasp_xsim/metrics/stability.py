"""Grasp stability GS: the epsilon quality (Ferrari-Canny) of the contact wrench primitives.

GS is the distance from the origin to the boundary of the convex hull of the primitives, i.e. the
smallest facet offset of the hull (this equals the per-facet QP that Dex-Net solves, far cheaper). It is
0 when the origin is not strictly inside the hull (no force closure), including when the primitives do
not span the 6D wrench space.

Speed: qhull's premerging of coplanar facets dominates its cost on these inputs (each contact's
primitives lie on an octagonal prism, full of coplanar subsets). The offsets of the nearest hyperplane
do not depend on merging, so qhull runs with `Q0` (no premerge) first, which is 3-4x faster; if qhull
reports a precision problem it is rerun with its default merging.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import _qhull

#: Offsets closer to zero than this (in wrench units) are treated as the origin on the boundary.
CLOSURE_TOL = 1e-9


def _facet_offsets(points: np.ndarray, options: bytes) -> np.ndarray:
    q = _qhull._Qhull(b"i", points, options, required_options=b"")
    try:
        _, equations = q.get_hull_facets()
    finally:
        q.close()
    return np.asarray(equations)[:, -1]


def epsilon_quality(wrenches: np.ndarray) -> float:
    """Distance from the origin to the hull boundary of `wrenches` (k, d); 0 without force closure."""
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
