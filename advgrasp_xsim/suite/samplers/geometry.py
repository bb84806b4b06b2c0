"""Geometry shared by the samplers: surface samples, both-sided line casts, and GS of resolved contacts.

A grasp's fingers each travel along their closing line from outside the object and stop at the first
surface they meet (advgrasp_xsim.contacts); the samplers resolve candidate lines the same way, so every
candidate's contacts are the ones the metrics and the engines will see.
"""

from __future__ import annotations

import numpy as np
import trimesh

from advgrasp_xsim.contacts import Contacts, first_hits
from advgrasp_xsim.metrics.evaluate import grasp_stability
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.vecmath import unit_rows


class MeshCache:
    """Triangles, inward face normals and the bounding sphere of an object, computed once per sampler call."""

    def __init__(self, obj: RigidObject):
        self.obj = obj
        self.triangles = np.asarray(obj.mesh.triangles, dtype=float)
        self.inward = -np.asarray(obj.mesh.face_normals, dtype=float)
        self.vertices = np.asarray(obj.mesh.vertices, dtype=float)
        self.vertex_inward = -np.asarray(obj.mesh.vertex_normals, dtype=float)
        lo, hi = obj.mesh.bounds
        self.centre = (lo + hi) / 2
        self.radius = float(np.linalg.norm(hi - lo)) / 2 + 2e-3

    def surface_points(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """n area-uniform surface points and their inward normals, drawn from `rng`."""
        seed = int(rng.integers(0, 2**31 - 1))
        pts, faces = trimesh.sample.sample_surface(self.obj.mesh, n, seed=seed)
        return np.asarray(pts, dtype=float), self.inward[faces]

    def cast(self, points: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First surface hit of lines (point, unit dir) travelled along `dir` from outside the object.

        Returns hit points (k, 3), inward normals (k, 3) and a hit mask (k,); a line can miss.
        """
        along = np.einsum("ij,ij->i", self.centre - points, dirs)
        origins = points + along[:, None] * dirs - self.radius * dirs
        t, f = first_hits(self.triangles, origins, dirs)
        hit = f >= 0
        pts = origins + np.where(hit, t, 0.0)[:, None] * dirs
        normals = np.where(hit[:, None], self.inward[np.maximum(f, 0)], 0.0)
        # a face met from behind (inconsistent winding) is not a contact
        hit &= np.einsum("ij,ij->i", normals, dirs) > 0
        return pts, normals, hit

    def cast_pairs(self, points: np.ndarray, axes: np.ndarray):
        """Parallel-jaw lines: finger 0 travels along +axis, finger 1 along -axis; contacts, normals, both-hit mask."""
        n = len(points)
        p, nr, h = self.cast(np.vstack([points, points]), np.vstack([axes, -axes]))
        return p[:n], p[n:], nr[:n], nr[n:], h[:n] & h[n:]


def random_unit(rng: np.random.Generator, n: int) -> np.ndarray:
    """n isotropic unit vectors."""
    return unit_rows(rng.normal(size=(n, 3)))


def perpendicular_basis(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors normal to each row of `axes` (k, 3), forming right-handed (u, v, axis)."""
    helper = np.where(np.abs(axes[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = unit_rows(np.cross(axes, helper))
    v = np.cross(axes, u)
    return u, v


def rotate_about(v: np.ndarray, axis: np.ndarray, angle_rad: float | np.ndarray) -> np.ndarray:
    """Rodrigues rotation of rows of v about unit rows of axis."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    c = np.asarray(c)[..., None] if np.ndim(c) else c
    s = np.asarray(s)[..., None] if np.ndim(s) else s
    dot = np.einsum("...i,...i->...", axis, v)[..., None]
    return v * c + np.cross(axis, v) * s + axis * dot * (1 - c)


def gs_of(obj: RigidObject, points: np.ndarray, normals: np.ndarray, approach: np.ndarray, cm: ContactModel) -> float:
    """Grasp stability of resolved contacts (the toolkit's metric)."""
    return grasp_stability(Contacts(points=points, normals=normals, faces=np.zeros(len(points), int)),
                           obj.com, cm, approach)
