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

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import objects_dir, read_mesh_file

DEFAULT_EDGE_M = 0.01


def _floats(text: str, n: int, key: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"parameter {key}={text!r} is not a number list") from None
    if len(vals) == 1 and n > 1:
        vals = vals * n
    if len(vals) != n or not all(math.isfinite(v) and v > 0 for v in vals):
        raise UserError(f"parameter {key} needs {n} positive numbers, got {text!r}")
    return vals


def _subdivided(mesh: trimesh.Trimesh, edge: float) -> trimesh.Trimesh:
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
        raise UserError(f"builtin:{kind} has no parameter {sorted(unknown)[0]!r}; it takes {', '.join(sorted(allowed | {'edge'}))}")
    return _subdivided(PRIMITIVES[kind](params), edge), f"builtin:{rest}"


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
        raise UserError(f"unknown pybullet_data object {rest!r}; choose from {', '.join(PYBULLET_MESHES)} or random/0..999")
    mesh = read_mesh_file(root / rel)
    mesh.apply_scale(scale)
    return (_voxel_closed(mesh) if is_open else mesh), f"pybullet_data:{rest}"


def scanned_manifest(root: Path) -> list[dict]:
    """The MANIFEST.json entries of a scanned-objects directory."""
    manifest = root / "MANIFEST.json"
    if not manifest.is_file():
        raise UserError(f"objects directory {root} has no MANIFEST.json")
    try:
        return json.loads(manifest.read_text())
    except json.JSONDecodeError as err:
        raise UserError(f"{manifest} is not valid JSON: {err.msg}") from None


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
