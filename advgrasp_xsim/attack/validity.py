"""Mesh checks too costly to run per proposal: self-intersection (exact predicates) and watertightness.

Self-intersection uses libigl's AABB-tree search with exact orientation predicates
(`igl.predicates.find_self_intersections`), about 10 ms for 5,000 faces; triangles that only share a
vertex or an edge do not count.
"""

from __future__ import annotations

import numpy as np
import trimesh


def self_intersects(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """True if two non-adjacent triangles of the mesh intersect."""
    import igl.predicates

    found, _, _ = igl.predicates.find_self_intersections(
        np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64), True)
    return bool(found)


def self_intersection_pairs(vertices: np.ndarray, faces: np.ndarray) -> set[tuple[int, int]]:
    """All intersecting pairs of non-adjacent triangles, as sorted face-index pairs.

    Some scanned meshes already self-intersect; the attack then only refuses to add new pairs.
    """
    import igl.predicates

    _, pairs, _ = igl.predicates.find_self_intersections(
        np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64), False)
    return {(int(min(a, b)), int(max(a, b))) for a, b in np.asarray(pairs).reshape(-1, 2)}


def is_watertight(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Every edge shared by exactly two consistently wound faces (trimesh's test)."""
    return bool(trimesh.Trimesh(vertices, faces, process=False).is_watertight)
