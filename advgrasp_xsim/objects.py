"""Rigid objects: a validated watertight mesh in metres with mass properties scaled to a given mass.

Mass properties always come from the watertight mesh at uniform density (or a given CoM), never from
collision hulls, so every engine and the analytic metrics see the same body.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import MAX_COORD_M, ObjectSpec

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")
MAX_EXTENT_M = 2.0  # larger than any graspable object: the mesh is probably in millimetres
MIN_EXTENT_M = 0.002
#: The thinnest object accepted: below a millimetre no engine resolves the contact (the engines' collision
#: margins and the 5 mm fingertip are of that order or larger) and no real gripper holds it, so an analytic
#: answer could be neither executed nor checked; a refusal naming the limit says more than a number would.
MIN_THICKNESS_M = 0.001
OBJECTS_ENV = "ADVGRASP_OBJECTS"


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

    @property
    def mesh_hash(self) -> str:
        """Content hash of the geometry, used as the key of the convex-decomposition cache."""
        if self._hash is None:
            h = hashlib.sha256()
            h.update(np.ascontiguousarray(self.mesh.vertices, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(self.mesh.faces, dtype=np.int64).tobytes())
            self._hash = h.hexdigest()[:32]
        return self._hash

    def with_mesh(self, mesh: trimesh.Trimesh, name: str | None = None) -> RigidObject:
        """The same mass on a new shape (e.g. an adversarial deformation), CoM and inertia recomputed."""
        return from_mesh(mesh, mass=self.mass, name=name or self.name, source=self.source)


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


def objects_dir(explicit: str | Path | None = None) -> Path | None:
    """The scanned-objects directory: the explicit path, else $ADVGRASP_OBJECTS, else None."""
    d = explicit if explicit is not None else os.environ.get(OBJECTS_ENV)
    return Path(d) if d else None


def check_obj_text(text: str, label: str) -> None:
    """Strict OBJ records: every `v` line has three finite numbers, every `f` index names an existing vertex.

    trimesh drops a vertex it cannot use (NaN, inf, garbage) and the hole is later filled, which moves the
    CoM silently; here the first bad line is an error naming its line number instead. Vectorised: the
    per-line loop runs only to locate an error already detected.
    """
    lines = text.splitlines()
    v_rows = [i for i, ln in enumerate(lines) if ln.startswith("v ") or ln.startswith("v\t")]
    f_rows = [i for i, ln in enumerate(lines) if ln.startswith("f ") or ln.startswith("f\t")]

    def bad(i: int, why: str) -> UserError:
        shown = lines[i].strip()
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        return UserError(f"{label}: line {i + 1} ({shown!r}): {why}")

    coords: list[str] = []
    for i in v_rows:
        toks = lines[i].split()
        if len(toks) < 4:
            raise bad(i, "a vertex needs three coordinates")
        coords.extend(toks[1:4])
    try:
        xyz = np.array(coords, dtype=float).reshape(-1, 3)
    except ValueError:
        for i in v_rows:
            try:
                [float(t) for t in lines[i].split()[1:4]]
            except ValueError:
                raise bad(i, "vertex coordinates are not numbers") from None
        raise
    finite = np.isfinite(xyz).all(axis=1)
    if not finite.all():
        raise bad(v_rows[int(np.flatnonzero(~finite)[0])], "vertex coordinates must be finite (no nan or inf)")
    n = len(v_rows)
    for i in f_rows:
        toks = lines[i].split()[1:]
        if len(toks) < 3:
            raise bad(i, "a face needs at least three vertices")
        for t in toks:
            head = t.split("/")[0]
            try:
                k = int(head)
            except ValueError:
                raise bad(i, f"face index {head!r} is not an integer") from None
            if k == 0 or k > n or k < -n:
                raise bad(i, f"face index {k} does not name one of the {n} vertices")


def read_mesh_file(path: Path) -> trimesh.Trimesh:
    """Load a mesh file as one triangle mesh, strictly: malformed or non-finite vertices are UserErrors,
    never repaired (an OBJ error names its line, other formats the vertex index)."""
    if not path.is_file():
        raise UserError(f"mesh file not found: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise UserError(f"{path}: unsupported mesh format {path.suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    try:  # a real read, not os.access: the loaders below would otherwise raise it as a traceback
        with open(path, "rb") as fh:
            fh.read(1)
    except OSError as err:
        raise UserError(f"{path}: cannot read the mesh file ({err.strerror or type(err).__name__})") from None
    if path.suffix.lower() == ".obj":
        try:
            check_obj_text(path.read_text(encoding="utf-8"), str(path))
        except OSError as err:
            raise UserError(f"{path}: cannot read the mesh file ({err.strerror or type(err).__name__})") from None
        except UnicodeDecodeError:
            raise UserError(f"{path}: not a text OBJ file (it holds bytes that are not UTF-8)") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as err:  # noqa: BLE001 - loaders raise many types for corrupt files
        raise UserError(f"{path}: could not read mesh ({type(err).__name__}: {one_line(err)})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise UserError(f"{path}: file holds no triangles")
    v = np.asarray(mesh.vertices)
    if v.ndim != 2 or v.shape[1] != 3:
        raise UserError(f"{path}: vertices need three coordinates each")
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        raise UserError(f"{path}: vertex {int(np.flatnonzero(~finite)[0])} has a non-finite coordinate "
                        "(nan or inf)")
    f = np.asarray(mesh.faces)
    if f.min() < 0 or f.max() >= len(v):
        raise UserError(f"{path}: a face refers to a vertex that does not exist")
    return trimesh.Trimesh(v, f, process=True)


def one_line(err: object) -> str:
    """An exception's text on one line, at most 200 characters."""
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."


def load_object(spec: ObjectSpec | str, objects_root: str | Path | None = None) -> RigidObject:
    """Resolve a spec (file path or built-in name) to a validated RigidObject with scaled mass properties."""
    from advgrasp_xsim import catalog

    if isinstance(spec, str):
        spec = ObjectSpec(source=spec)
    mesh, name = catalog.resolve_mesh(spec.source, objects_root)
    com = None if spec.com is None else np.asarray(spec.com, dtype=float)
    obj = from_mesh(mesh, mass=spec.mass, com=com, name=name, source=spec.source)
    if com is not None and not obj.mesh.contains(com[None, :])[0]:
        raise UserError(f"{name}: the CoM override {list(spec.com)} lies outside the object")
    return obj
