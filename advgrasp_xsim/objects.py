"""Rigid objects: a validated watertight mesh in metres with mass properties scaled to a given mass.

Mass properties always come from the watertight mesh at uniform density (or a given CoM), never from
collision hulls, so every engine and the analytic metrics see the same body.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from advgrasp_xsim import catalog
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.meshfiles import MAX_EXTENT_M, objects_dir, read_mesh_file
from advgrasp_xsim.models import MAX_COORD_M, ObjectSpec

__all__ = ["RigidObject", "from_mesh", "load_object", "mass_properties", "objects_dir", "read_mesh_file",
           "validate_mesh"]

MIN_EXTENT_M = 0.002
#: The thinnest object accepted: below a millimetre no engine resolves the contact (the engines' collision
#: margins and the 5 mm fingertip are of that order or larger) and no real gripper holds it, so an analytic
#: answer could be neither executed nor checked; a refusal naming the limit says more than a number would.
MIN_THICKNESS_M = 0.001


@dataclass
class RigidObject:
    """A rigid body: watertight mesh (object frame, metres), mass (kg), CoM (m) and inertia about the CoM (kg m^2)."""

    name: str
    mesh: trimesh.Trimesh
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    source: str = ""
    _hash: str | None = field(default=None, repr=False)
    #: the object this one is a deformation of (same faces, moved vertices), when known: lets the engines build
    #: collision geometry that is exact where the fingers touch (backends/collision.py)
    deformed_from: RigidObject | None = field(default=None, repr=False, compare=False)

    @property
    def mesh_hash(self) -> str:
        """Content hash of the geometry, used as the key of the convex-decomposition cache."""
        if self._hash is None:
            h = hashlib.sha256()
            h.update(np.ascontiguousarray(self.mesh.vertices, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(self.mesh.faces, dtype=np.int64).tobytes())
            self._hash = h.hexdigest()[:32]
        return self._hash

    def with_mesh(self, mesh: trimesh.Trimesh, name: str | None = None, deformed: bool = False) -> RigidObject:
        """The same mass on a new shape, CoM and inertia recomputed. `deformed`: the shape is this object's
        mesh with moved vertices (an attack's output), and the new object remembers where it came from."""
        new = from_mesh(mesh, mass=self.mass, name=name or self.name, source=self.source)
        if deformed:
            new.deformed_from = self.deformed_from or self
        return new


def _repair(mesh: trimesh.Trimesh, label: str) -> trimesh.Trimesh:
    """Make a closed, consistently wound surface, or say why it cannot be done."""
    mesh = mesh.copy()
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    if mesh.is_watertight and mesh.body_count > 1:
        # Several closed pieces (e.g. overlapping convex parts): merge them into one solid.
        try:
            mesh = trimesh.boolean.union(mesh.split(only_watertight=True), engine="manifold")
        except Exception as err:  # noqa: BLE001 - the boolean engine raises several types
            raise UserError(f"{label}: could not merge its {mesh.body_count} closed pieces ({err})") from None
    if not mesh.is_watertight:
        raise UserError(f"{label}: mesh is not watertight and could not be repaired (holes or non-manifold edges)")
    trimesh.repair.fix_normals(mesh)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def validate_mesh(mesh: trimesh.Trimesh, label: str) -> trimesh.Trimesh:
    """Check finiteness, size and closedness; return a repaired copy. Raises UserError with the reason."""
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise UserError(f"{label}: no triangles in the mesh")
    if not np.all(np.isfinite(mesh.vertices)):
        raise UserError(f"{label}: mesh has non-finite vertex coordinates")
    ext = mesh.extents
    if float(ext.max()) > MAX_EXTENT_M:
        raise UserError(
            f"{label}: extents {np.round(ext, 3).tolist()} m exceed {MAX_EXTENT_M} m; "
            "the mesh looks like millimetres: scale it to metres"
        )
    reach = float(np.abs(mesh.vertices).max())
    if reach > MAX_COORD_M:
        raise UserError(f"{label}: vertices lie up to {reach:.3g} m from the origin, outside the physical range "
                        f"(+-{MAX_COORD_M:g} m); centre the mesh on its object frame")
    if float(ext.max()) < MIN_EXTENT_M:
        raise UserError(f"{label}: extents {ext.tolist()} m are below {MIN_EXTENT_M} m; check its units")
    if float(ext.min()) < MIN_THICKNESS_M:
        raise UserError(f"{label}: {float(ext.min()) * 1000:.3g} mm thick at its thinnest, below the "
                        f"{MIN_THICKNESS_M * 1000:g} mm minimum: too thin for any engine's contact or a real "
                        "gripper")
    mesh = _repair(mesh, label)
    if mesh.volume < 1e-3 * float(np.prod(ext)) or mesh.volume <= 1e-12:
        raise UserError(f"{label}: mesh encloses (almost) no volume; it is degenerate")
    return mesh


def mass_properties(mesh: trimesh.Trimesh, mass: float, com: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """CoM (m) and inertia about the CoM (kg m^2) of the solid at uniform density, scaled to `mass`.

    With a CoM override the uniform-density inertia is moved to that point by the parallel-axis theorem.
    """
    props = trimesh.triangles.mass_properties(mesh.triangles, density=1.0)
    volume = float(props.volume)
    c0 = np.asarray(props.center_mass, dtype=float)
    inertia = np.asarray(props.inertia, dtype=float) * (mass / volume)
    if com is None:
        return c0, inertia
    d = np.asarray(com, dtype=float) - c0
    inertia = inertia + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return np.asarray(com, dtype=float), inertia


def from_mesh(
    mesh: trimesh.Trimesh,
    mass: float = 1.0,
    com: np.ndarray | None = None,
    name: str = "object",
    source: str = "",
    validate: bool = True,
) -> RigidObject:
    """A RigidObject from a mesh in metres."""
    if validate:
        mesh = validate_mesh(mesh, name)
    c, inertia = mass_properties(mesh, mass, com)
    return RigidObject(name=name, mesh=mesh, mass=float(mass), com=c, inertia=inertia, source=source)


def load_object(spec: ObjectSpec | str, objects_root: str | Path | None = None) -> RigidObject:
    """Resolve a spec (file path or built-in name) to a validated RigidObject with scaled mass properties."""
    if isinstance(spec, str):
        spec = ObjectSpec(source=spec)
    mesh, name = catalog.resolve_mesh(spec.source, objects_root)
    com = None if spec.com is None else np.asarray(spec.com, dtype=float)
    obj = from_mesh(mesh, mass=spec.mass, com=com, name=name, source=spec.source)
    if com is not None and not obj.mesh.contains(com[None, :])[0]:
        raise UserError(f"{name}: the CoM override {list(spec.com or ())} lies outside the object")
    return obj
