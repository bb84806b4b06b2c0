"""Contact resolution: where each finger's closing line first meets the surface, coming from outside.

The grasp fixes lines (a point and a closing direction per finger), not surface points, so the same
gripper motion can be replayed on a deformed object. Ray casting is a vectorised Moller-Trumbore test
over all triangles: one call costs tens of microseconds for a few thousand faces, with no acceleration
structure to rebuild when the vertices move (the attack moves them thousands of times).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.vecmath import cross, unit_rows

_EPS = 1e-12


@dataclass(frozen=True)
class Contacts:
    """Resolved contacts: points (n, 3) in metres, inward unit normals (n, 3), hit triangle per finger."""

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray


class FingerMissError(UserError):
    """A finger's closing line does not meet the object."""

    def __init__(self, finger: int, message: str):
        super().__init__(message)
        self.finger = finger


def first_hits(
    triangles: np.ndarray, origins: np.ndarray, directions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of each ray: (ray parameter t, triangle index), t = inf and -1 for a miss.

    triangles (F, 3, 3), origins (R, 3), unit directions (R, 3); all rays against all triangles in one
    pass. Hits on an edge shared by two triangles are accepted by both (a small tolerance on
    the barycentric test), so no ray slips between faces.
    """
    # Column-wise arithmetic on (F,) arrays: broadcasting over (F, 3, 3) blocks is several times slower.
    ax, ay, az = (triangles[:, 0, k] for k in range(3))
    e1x, e1y, e1z = (triangles[:, 1, k] - triangles[:, 0, k] for k in range(3))
    e2x, e2y, e2z = (triangles[:, 2, k] - triangles[:, 0, k] for k in range(3))
    t_out = np.full(len(origins), np.inf)
    f_out = np.full(len(origins), -1, dtype=np.int64)
    tol = 1e-9
    for r, ((ox, oy, oz), (dx, dy, dz)) in enumerate(zip(origins, directions)):
        px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x  # d x e2
        det = e1x * px + e1y * py + e1z * pz
        ok = np.abs(det) > _EPS
        inv = 1.0 / np.where(ok, det, 1.0)
        sx, sy, sz = ox - ax, oy - ay, oz - az
        u = (sx * px + sy * py + sz * pz) * inv
        qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x  # s x e1
        v = (qx * dx + qy * dy + qz * dz) * inv
        t = (e2x * qx + e2y * qy + e2z * qz) * inv
        hit = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol) & (t > 0)
        if np.any(hit):
            t = np.where(hit, t, np.inf)
            k = int(np.argmin(t))
            t_out[r], f_out[r] = t[k], k
    return t_out, f_out


def resolve_lines(
    mesh: trimesh.Trimesh, points: np.ndarray, closing: np.ndarray, triangles: np.ndarray | None = None
) -> Contacts:
    """Contacts of closing lines (through `points`, along unit `closing`) with a closed mesh.

    Each finger starts outside the bounding sphere of the mesh on its line and moves along its closing
    direction; the first surface hit is the contact and the inward normal is minus the hit face's
    outward normal. `triangles` may be passed to avoid re-gathering vertices in a hot loop.
    """
    tris = mesh.triangles if triangles is None else triangles
    flat = tris.reshape(-1, 3)
    lo, hi = (mesh.bounds if triangles is None else (flat.min(axis=0), flat.max(axis=0)))
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2 + 1e-3
    # Start each finger on its line, behind the point of the line nearest the centre, outside the sphere.
    along = np.einsum("ij,ij->i", centre - points, closing)
    foot = points + along[:, None] * closing
    origins = foot - (radius + 1e-3) * closing
    t, faces = first_hits(tris, origins, closing)
    for i, f in enumerate(faces):
        if f < 0:
            raise FingerMissError(i, f"finger {i}: its closing line through {np.round(points[i], 4).tolist()} "
                                     f"along {np.round(closing[i], 3).tolist()} misses the object")
    hit_pts = origins + t[:, None] * closing
    e1 = tris[faces, 1] - tris[faces, 0]
    e2 = tris[faces, 2] - tris[faces, 0]
    outward = unit_rows(cross(e1, e2))
    facing = np.einsum("ij,ij->i", outward, closing)
    for i in np.flatnonzero(facing >= 0).tolist():
        raise FingerMissError(int(i), f"finger {i}: first surface met from outside faces away from the finger "
                                      "(mesh winding is inconsistent)")
    return Contacts(points=hit_pts, normals=-outward, faces=faces)


def resolve_contacts(mesh: trimesh.Trimesh, grasp: Grasp) -> Contacts:
    """Contacts of a grasp on a mesh: each finger's closing line against the surface."""
    return resolve_lines(mesh, grasp.contact_array(), grasp.closing_array())
