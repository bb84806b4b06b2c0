"""Mesh files on disk: where the scanned objects live and how a mesh file is read, strictly.

Shared by the object loader and the catalog of named meshes, so neither imports the other to read a file.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from advgrasp_xsim.errors import UserError

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")
MAX_EXTENT_M = 2.0  # larger than any graspable object: the mesh is probably in millimetres
OBJECTS_ENV = "ADVGRASP_OBJECTS"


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
