"""Collision geometry: convex pieces of an object's mesh, by CoACD, cached on disk by mesh hash.

Engines collide robustly only with convex shapes, so a non-convex mesh is split into convex hulls once
(seconds per shape) and the pieces are reused by every engine and every trial. A convex mesh (its hull
encloses at most `CONVEX_TOL` more volume) is its own single piece and needs no decomposition. The pieces
are collision geometry only: mass, CoM and inertia always come from the original watertight mesh.

Cache: `$ADVGRASP_CACHE/coacd/` (default `~/.cache/advgrasp_xsim/coacd/`), one `.npz` per mesh hash and
parameter set, written atomically, so concurrent runs at worst decompose the same shape twice. A cache that
cannot be written (read-only, full) costs only time: the pieces are used uncached (`cache_file` None).
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import RigidObject

CACHE_ENV = "ADVGRASP_CACHE"
CONVEX_TOL = 0.002  # relative volume excess of the hull over the mesh below which the mesh is treated as convex
COACD_THRESHOLD = 0.05  # CoACD concavity threshold (its default; the notes' measurements used it)
COACD_SEED = 0  # CoACD's search is randomised; a fixed seed keeps the pieces, and hence every trial, deterministic


@dataclass(frozen=True)
class ConvexPieces:
    """Convex hulls (vertices (k, 3), faces (f, 3)) in the object frame, metres, and how they were made."""

    hulls: tuple[tuple[np.ndarray, np.ndarray], ...]
    method: str  # "convex" (the mesh itself) or "coacd"
    cache_file: str | None

    def all_vertices(self) -> np.ndarray:
        return np.vstack([v for v, _ in self.hulls])

    def all_triangles(self) -> np.ndarray:
        """Triangles (t, 3, 3) of every hull."""
        return np.concatenate([v[f] for v, f in self.hulls], axis=0)


def cache_dir() -> Path:
    """Where decompositions are stored: $ADVGRASP_CACHE/coacd or ~/.cache/advgrasp_xsim/coacd."""
    root = os.environ.get(CACHE_ENV)
    base = Path(root) if root else Path.home() / ".cache" / "advgrasp_xsim"
    return base / "coacd"


def is_convex(mesh: trimesh.Trimesh, tol: float = CONVEX_TOL) -> bool:
    """True when the mesh's convex hull encloses at most `tol` (relative) more volume than the mesh."""
    return float(mesh.convex_hull.volume) <= (1.0 + tol) * float(mesh.volume)


def _hull(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = trimesh.convex.convex_hull(np.asarray(vertices, dtype=float))
    return np.asarray(h.vertices, dtype=float), np.asarray(h.faces, dtype=np.int64)


def _run_coacd(mesh: trimesh.Trimesh, threshold: float) -> list[tuple[np.ndarray, np.ndarray]]:
    try:
        import coacd
    except ImportError:
        raise UserError("convex decomposition of a non-convex mesh needs the 'coacd' package: "
                        "pip install coacd") from None
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                            threshold=threshold, seed=COACD_SEED)
    return [_hull(v) for v, _ in parts]


def _save(path: Path, hulls: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    """Cache the pieces; False when the cache cannot be written (nothing half-written is left)."""
    arrays: dict[str, np.ndarray] = {"n": np.array(len(hulls))}
    for i, (v, f) in enumerate(hulls):
        arrays[f"v{i}"], arrays[f"f{i}"] = v, f
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
        os.close(fd)
        np.savez(tmp, **arrays)  # type: ignore[arg-type]  # numpy's stub reads ** as its own keyword flags
        os.replace(tmp, path)
        return True
    except OSError:
        return False
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _load(path: Path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    try:
        with np.load(path) as z:
            return [(z[f"v{i}"], z[f"f{i}"]) for i in range(int(z["n"]))]
    except (OSError, KeyError, ValueError):
        return None  # missing or corrupt: decompose again


def convex_pieces(obj: RigidObject, threshold: float = COACD_THRESHOLD, use_cache: bool = True) -> ConvexPieces:
    """The object's collision pieces: its hull if convex, else CoACD hulls (from the cache when present)."""
    if is_convex(obj.mesh):
        return ConvexPieces(hulls=(_hull(obj.mesh.vertices),), method="convex", cache_file=None)
    path = cache_dir() / f"{obj.mesh_hash}_t{threshold:g}_s{COACD_SEED}.npz"
    hulls = _load(path) if use_cache and path.is_file() else None
    if hulls is None:
        hulls = _run_coacd(obj.mesh, threshold)
        if not hulls:
            raise UserError(f"{obj.name}: convex decomposition produced no pieces")
        if use_cache:
            use_cache = _save(path, hulls)
    return ConvexPieces(hulls=tuple(hulls), method="coacd", cache_file=str(path) if use_cache else None)
