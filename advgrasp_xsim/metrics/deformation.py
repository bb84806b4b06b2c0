"""How far an adversarial mesh is from its original: chamfer, Hausdorff and L2 on the mesh vertices.

All three are measured on vertex sets (the attack moves vertices and keeps the topology, so vertex i of
the adversarial mesh is the image of vertex i of the original) and are reported both in metres and
normalised by the original's bounding-box diagonal D (dimensionless, so objects of any size compare):

- chamfer: symmetric mean nearest-neighbour distance, (mean_a min_b |a - b| + mean_b min_a |a - b|) / 2,
  between the two vertex sets (no correspondence used), divided by D.
- hausdorff: symmetric Hausdorff distance between the two vertex sets, max(max_a min_b, max_b min_a), / D.
- l2: root-mean-square displacement of corresponding vertices, sqrt(mean_i |a_i - b_i|^2), / D.

`max_displacement_m` is the largest corresponding-vertex displacement in metres.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict
from scipy.spatial import cKDTree


class Deformation(BaseModel):
    """Deformation measures; the unsuffixed ones are divided by the original's bounding-box diagonal."""

    model_config = ConfigDict(frozen=True)

    chamfer: float
    hausdorff: float
    l2: float
    chamfer_m: float
    hausdorff_m: float
    l2_m: float
    max_displacement_m: float
    bbox_diagonal_m: float


def deformation(original: np.ndarray, deformed: np.ndarray) -> Deformation:
    """Chamfer, Hausdorff and L2 between corresponding vertex arrays (n, 3) in metres."""
    a = np.asarray(original, dtype=float)
    b = np.asarray(deformed, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"deformation needs two (n, 3) vertex arrays of the same shape, got {a.shape}, {b.shape}")
    diag = float(np.linalg.norm(a.max(axis=0) - a.min(axis=0)))
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    chamfer = 0.5 * (float(d_ab.mean()) + float(d_ba.mean()))
    hausdorff = max(float(d_ab.max()), float(d_ba.max()))
    disp = np.linalg.norm(b - a, axis=1)
    l2 = float(np.sqrt(np.mean(disp * disp)))
    return Deformation(chamfer=chamfer / diag, hausdorff=hausdorff / diag, l2=l2 / diag, chamfer_m=chamfer,
                       hausdorff_m=hausdorff, l2_m=l2, max_displacement_m=float(disp.max()), bbox_diagonal_m=diag)
