"""Where object meshes come from: procedural primitives, pybullet_data meshes, the scanned-objects directory, files.

Names: `builtin:box?size=0.06,0.1,0.06`, `builtin:cylinder?radius=0.03&height=0.12`, `pybullet_data:duck`,
`pybullet_data:random/123`, `objects:banana` (from --objects-dir or $ADVGRASP_OBJECTS), or a file path.
Primitives are subdivided to a maximum edge length (`edge`, default 0.01 m) so that cage deformations
have vertices to move. All sizes are metres.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from urllib.parse import parse_qsl

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.meshfiles import MAX_EXTENT_M, objects_dir, read_mesh_file

DEFAULT_EDGE_M = 0.01
#: The most faces a built-in object may have after subdivision (the defaults have 1,300 to 5,800); the cost
#: is estimated from the sizes and `edge` before anything is built, so `edge=1e-6` is refused, not attempted.
MAX_BUILTIN_FACES = 200_000
#: Upper bounds of the non-length parameters (lengths are bounded by meshfiles.MAX_EXTENT_M).
PARAM_MAX = {"angle": 360.0, "e1": 5.0, "e2": 5.0}
PARAM_MIN = {"e1": 0.05, "e2": 0.05}


def _floats(text: str, n: int, key: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"parameter {key}={text!r} is not a number list") from None
    if len(vals) == 1 and n > 1:
        vals = vals * n
    if len(vals) != n or not all(math.isfinite(v) and v > 0 for v in vals):
        raise UserError(f"parameter {key} needs {n} positive numbers, got {text!r}")
    hi = PARAM_MAX.get(key, MAX_EXTENT_M)
    lo = PARAM_MIN.get(key, 0.0)
    if any(v > hi or v < lo for v in vals):
        unit = "" if key in PARAM_MAX else " m"
        rng = f"from {lo:g} to {hi:g}{unit}" if lo > 0 else f"at most {hi:g}{unit}"
        raise UserError(f"parameter {key}={text!r} is out of range: it takes values {rng}")
    return vals


def estimated_faces(mesh: trimesh.Trimesh, edge: float) -> int:
    """Upper estimate of the faces after subdividing every edge to at most `edge` (m), before doing it.

    Each pass splits a face with a too-long edge into four; a face whose longest edge is L needs
    ceil(log2(L / edge)) passes, so it ends as at most 4**passes faces.
    """
    tri = np.asarray(mesh.triangles, dtype=float)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    passes = np.ceil(np.log2(np.maximum(longest / edge, 1.0)))
    return int(np.sum(np.power(4.0, np.minimum(passes, 40))))


def _subdivided(mesh: trimesh.Trimesh, edge: float, label: str = "builtin") -> trimesh.Trimesh:
    n = estimated_faces(mesh, edge)
    if n > MAX_BUILTIN_FACES:
        raise UserError(f"{label}: edge={edge:g} m would give about {n:,} faces, above the limit "
                        f"{MAX_BUILTIN_FACES:,}; use a larger edge (the default is {DEFAULT_EDGE_M} m)")
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=edge, max_iter=12)
    out = trimesh.Trimesh(v, f, process=True)
    out.merge_vertices()
    return out


def _box(p: dict[str, str]) -> trimesh.Trimesh:
    size = _floats(p.get("size", "0.06,0.10,0.06"), 3, "size")
    return trimesh.creation.box(extents=size)


def _cylinder(p: dict[str, str]) -> trimesh.Trimesh:
    r = _floats(p.get("radius", "0.03"), 1, "radius")[0]
    h = _floats(p.get("height", "0.12"), 1, "height")[0]
    return trimesh.creation.cylinder(radius=r, height=h, sections=32)


def _sphere(p: dict[str, str]) -> trimesh.Trimesh:
    r = _floats(p.get("radius", "0.035"), 1, "radius")[0]
    return trimesh.creation.icosphere(subdivisions=3, radius=r)


def _capsule(p: dict[str, str]) -> trimesh.Trimesh:
    r = _floats(p.get("radius", "0.025"), 1, "radius")[0]
    h = _floats(p.get("height", "0.08"), 1, "height")[0]
    return trimesh.creation.capsule(height=h, radius=r, count=[24, 24])


def _banana(p: dict[str, str]) -> trimesh.Trimesh:
    """A tube of radius `radius` swept along a circular arc of radius `bend` and angle `angle` (degrees)."""
    r = _floats(p.get("radius", "0.018"), 1, "radius")[0]
    bend = _floats(p.get("bend", "0.12"), 1, "bend")[0]
    angle = math.radians(_floats(p.get("angle", "80"), 1, "angle")[0])
    if r >= bend:
        raise UserError("banana: radius must be smaller than bend")
    t = np.linspace(-angle / 2, angle / 2, 40)
    centre = np.stack([bend * np.sin(t), np.zeros_like(t), bend * (1 - np.cos(t))], axis=1)
    tangent = np.stack([np.cos(t), np.zeros_like(t), np.sin(t)], axis=1)
    side = np.array([0.0, 1.0, 0.0])
    normal = np.cross(side, tangent)
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.cos(theta)[None, :, None] * normal[:, None, :] + np.sin(theta)[None, :, None] * side
    verts = (centre[:, None, :] + r * ring).reshape(-1, 3)
    n_ring, n_t = len(theta), len(t)
    faces = []
    for k in range(n_t - 1):
        for j in range(n_ring):
            a, b = k * n_ring + j, k * n_ring + (j + 1) % n_ring
            c, d = a + n_ring, b + n_ring
            faces += [[a, b, d], [a, d, c]]
    start_c, end_c = len(verts), len(verts) + 1
    verts = np.vstack([verts, centre[0], centre[-1]])
    last = (n_t - 1) * n_ring
    for j in range(n_ring):
        faces.append([start_c, (j + 1) % n_ring, j])
        faces.append([end_c, last + j, last + (j + 1) % n_ring])
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def _superquadric(p: dict[str, str]) -> trimesh.Trimesh:
    """Superellipsoid with semi-axes `size` (m) and shape exponents e1 (vertical) and e2 (horizontal)."""
    a = _floats(p.get("size", "0.03,0.04,0.035"), 3, "size")
    e1 = _floats(p.get("e1", "0.5"), 1, "e1")[0]
    e2 = _floats(p.get("e2", "0.5"), 1, "e2")[0]
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    u = sphere.vertices
    # Radial map of the unit sphere onto the superellipsoid surface: scale each direction to the implicit level 1.
    x, y, z = (np.abs(u[:, i]) / a[i] + 1e-12 for i in range(3))
    f = (x ** (2 / e2) + y ** (2 / e2)) ** (e2 / e1) + z ** (2 / e1)
    scale = f ** (-e1 / 2)
    return trimesh.Trimesh(u * scale[:, None], sphere.faces, process=True)


PRIMITIVES: dict[str, Callable[[dict[str, str]], trimesh.Trimesh]] = {
    "box": _box,
    "cylinder": _cylinder,
    "sphere": _sphere,
    "capsule": _capsule,
    "banana": _banana,
    "superquadric": _superquadric,
}

# pybullet_data meshes: file inside the package, the scale its URDF applies, and whether it is an open
# surface that must be closed (the duck and the mug are visual meshes with holes).
PYBULLET_MESHES: dict[str, tuple[str, float, bool]] = {
    "duck": ("duck.obj", 0.05, True),
    "teddy": ("teddy2_VHACD_CHs.obj", 0.1, False),
    "mug": ("objects/mug.obj", 1.0, True),
}
CLOSE_PITCH_M = 0.0015
CLOSE_FACES = 4000


def _voxel_closed(mesh: trimesh.Trimesh, pitch: float = CLOSE_PITCH_M) -> trimesh.Trimesh:
    """Close an open surface: voxelise at `pitch` (m), fill, marching cubes, light smoothing, decimate.

    Used only for the catalogue meshes known to be open; the surface moves by about one pitch.
    """
    vox = mesh.voxelized(pitch).fill()
    closed = vox.marching_cubes
    closed.apply_transform(vox.transform)
    closed = trimesh.smoothing.filter_taubin(closed, iterations=10)
    if len(closed.faces) > CLOSE_FACES:
        closed = closed.simplify_quadric_decimation(face_count=CLOSE_FACES)
    return closed
_RANDOM_URDF = re.compile(r"^random/(\d+)$")


def _builtin(rest: str) -> tuple[trimesh.Trimesh, str]:
    kind, _, query = rest.partition("?")
    if kind not in PRIMITIVES:
        raise UserError(f"unknown built-in object {kind!r}; choose from {', '.join(PRIMITIVES)}")
    params = dict(parse_qsl(query, keep_blank_values=True, strict_parsing=False)) if query else {}
    edge = _floats(params.pop("edge", str(DEFAULT_EDGE_M)), 1, "edge")[0]
    allowed = {"box": {"size"}, "cylinder": {"radius", "height"}, "sphere": {"radius"},
               "capsule": {"radius", "height"}, "banana": {"radius", "bend", "angle"},
               "superquadric": {"size", "e1", "e2"}}[kind]
    unknown = set(params) - allowed
    if unknown:
        raise UserError(f"builtin:{kind} has no parameter {sorted(unknown)[0]!r}; it takes "
                        f"{', '.join(sorted(allowed | {'edge'}))}")
    with np.errstate(all="raise"):
        try:
            base = PRIMITIVES[kind](params)
        except FloatingPointError:
            raise UserError(f"builtin:{rest}: these parameters overflow the shape's formula") from None
    return _subdivided(base, edge, f"builtin:{kind}"), f"builtin:{rest}"


def _pybullet_data(rest: str) -> tuple[trimesh.Trimesh, str]:
    try:
        import pybullet_data
    except ImportError:
        raise UserError("pybullet_data objects need the 'pybullet' package: pip install pybullet") from None
    root = Path(pybullet_data.getDataPath())
    m = _RANDOM_URDF.match(rest)
    if m:
        idx = int(m.group(1))
        if idx > 999:
            raise UserError("pybullet_data:random/N takes N from 0 to 999")
        rel, scale, is_open = f"random_urdfs/{idx:03d}/{idx:03d}.obj", 0.015, False
    elif rest in PYBULLET_MESHES:
        rel, scale, is_open = PYBULLET_MESHES[rest]
    else:
        raise UserError(f"unknown pybullet_data object {rest!r}; choose from {', '.join(PYBULLET_MESHES)} "
                        "or random/0..999")
    mesh = read_mesh_file(root / rel)
    mesh.apply_scale(scale)
    return (_voxel_closed(mesh) if is_open else mesh), f"pybullet_data:{rest}"


class ManifestEntry(BaseModel):
    """One MANIFEST.json entry: at least a name and a mesh path relative to the folder; other keys are kept."""

    model_config = ConfigDict(extra="allow", strict=True)

    name: str = Field(..., min_length=1, description="the NAME of objects:NAME")
    mesh: str = Field(..., min_length=1, description="mesh file, relative to the objects directory")


_MANIFEST = TypeAdapter(list[ManifestEntry])


def scanned_manifest(root: Path) -> list[dict]:
    """The validated MANIFEST.json entries of a scanned-objects directory (a list of objects with name, mesh)."""
    manifest = root / "MANIFEST.json"
    if not manifest.is_file():
        raise UserError(f"objects directory {root} has no MANIFEST.json")
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise UserError(f"{manifest} is not valid JSON: {err.msg} at line {err.lineno} column {err.colno}") from None
    except UnicodeDecodeError:
        raise UserError(f"{manifest} is not a UTF-8 text file") from None
    except RecursionError:
        raise UserError(f"{manifest} is nested too deeply to be a manifest") from None
    if not isinstance(data, list):
        kind = "null" if data is None else type(data).__name__
        raise UserError(f"{manifest} must hold a JSON list of objects, got {kind}")
    try:
        entries = _MANIFEST.validate_python(data)
    except ValidationError as err:
        e = err.errors()[0]
        where = "entry " + ".".join(str(x) for x in e["loc"])
        raise UserError(f"{manifest}: {where}: {e['msg']} (each entry needs a 'name' and a 'mesh' string)") from None
    seen: set[str] = set()
    for entry in entries:
        if entry.name in seen:
            raise UserError(f"{manifest}: the name {entry.name!r} appears twice")
        seen.add(entry.name)
        if Path(entry.mesh).is_absolute() or ".." in Path(entry.mesh).parts:
            raise UserError(f"{manifest}: entry {entry.name!r}: mesh {entry.mesh!r} must be a path inside the folder")
    return [e.model_dump() for e in entries]


def _scanned(rest: str, root_arg: str | Path | None) -> tuple[trimesh.Trimesh, str]:
    root = objects_dir(root_arg)
    if root is None:
        raise UserError("objects:NAME needs the scanned-objects directory: pass --objects-dir or set ADVGRASP_OBJECTS")
    if not root.is_dir():
        raise UserError(f"objects directory not found: {root}")
    entries = {e["name"]: e for e in scanned_manifest(root)}
    if rest not in entries:
        raise UserError(f"no object {rest!r} in {root}; it has {', '.join(sorted(entries))}")
    return read_mesh_file(root / entries[rest]["mesh"]), f"objects:{rest}"


def resolve_mesh(source: str, objects_root: str | Path | None = None) -> tuple[trimesh.Trimesh, str]:
    """The raw mesh (metres, unvalidated) and a display name for an object source string."""
    prefix, sep, rest = source.partition(":")
    if sep and prefix == "builtin":
        return _builtin(rest)
    if sep and prefix == "pybullet_data":
        return _pybullet_data(rest)
    if sep and prefix == "objects":
        return _scanned(rest, objects_root)
    path = Path(source)
    return read_mesh_file(path), path.stem
