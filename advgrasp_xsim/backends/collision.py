"""Collision geometry of a deformed object that keeps what the deformation changed where the fingers touch.

A fresh convex decomposition of every adversarial mesh costs seconds to a minute and, at CoACD's concavity
0.05, its hulls can fill in the very dents the attack made (the attack moves the surface by at most 2 % of the
diagonal); a deformed box, still convex to 0.2 % of its volume, would even be taken as its own hull.
`contact-exact` builds the pieces from two parts instead:

- around each finger's closing line, a column over the fingertip's footprint plus `ZONE_MARGIN_M` (the slip
  distance and a margin: a valid trial never slides the pad out of it), made of the deformed mesh's own
  triangles, each swept along the closing direction down to a floor `FLOOR_M` behind the deepest point the
  footprint's closing rays first meet, grouped into convex pieces on a 3 x 3 grid of cells whose centre
  cell is the footprint. A flat pad touches the hull of the surface under it, so for a pad each cell is that
  hull, cut to the cell: its first touch is exact, and one piece lies under the pad (seams between pieces
  under a pad change what PyBullet and SAPIEN measure on an unchanged mesh, docs/PERFORMANCE.md). A point
  tip can reach into a concavity, so its centre cell (its radius and `POINT_CORE_MARGIN_M`) is split (a k-d
  split over the cross-section, down to single triangles) until every vertex and edge midpoint of a group
  lies within `SURFACE_TOL_M` of its hull's boundary;
- everywhere else, the original's convex pieces (cached by mesh hash, made once per object) carried through the
  deformation and re-hulled; where they reach into a column in front of its floor they are cut at the
  column's sides and at the floor's depth, so no mapped hull stands in front of the exact surface there.

The deformation map comes from the vertex correspondence of the two meshes (the attack moves vertices and
keeps the faces): a point moves as the closest point of the original surface does (barycentric in its
triangle). Meshes without that correspondence get a fresh decomposition (`coacd`). Mass, CoM and inertia
still come from the watertight mesh; these pieces are collision geometry only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from advgrasp_xsim.backends.decomposition import ConvexPieces, convex_pieces
from advgrasp_xsim.backends.grippers import PAD_2F85_M, PAD_3F_M, POINT_RADIUS_M, finger_axes
from advgrasp_xsim.contacts import first_hits, resolve_contacts
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

CollisionMethod = Literal["contact-exact", "coacd"]
COLLISION_METHODS: tuple[str, ...] = ("contact-exact", "coacd")
DEFAULT_COLLISION: CollisionMethod = "contact-exact"

#: the column beyond the fingertip's footprint: the slip rule's 20 mm (farther, the trial has failed) and 6 mm
#: for pads that tilt and the articulated hands' pads, which land near the closing line, not on it
ZONE_MARGIN_M = 0.026
SEAM_M = 0.003  # exact triangles reach this far past the column's sides, over the cut of the mapped hulls
DEPTH_WINDOW_M = 0.015  # first touches this far behind the nearest one are a far surface, not the footprint's
FACING_MAX = 0.1  # a face the finger sees: normal . closing <= this (slightly past side-on)
SWEEP_START_M = 1e-5  # a swept point's ray starts this far inside the surface it lies on
FLOOR_M = 0.002  # the exact pieces reach this far behind the footprint's deepest first touch (the mapped pieces
# start there): fingertip penetrations stay well below it
RAYS_PER_SIDE = 11  # closing rays per side across a footprint: its deepest first touch, and the built-pieces check
MIN_PIECE_VOLUME_M3 = 1e-12
CHECK_TOL_M = 1e-4  # the built pieces' first touch must agree with the mesh's this well, else a fresh decomposition
POINT_CORE_MARGIN_M = 0.002  # a point tip's exact core: its radius and this margin around the closing line
SURFACE_TOL_M = 5e-5  # how far inside a group's hull its own surface may lie (the hull bridges a concavity)


def collision_pieces(obj: RigidObject, grasp: Grasp | None = None, fingertip: str = "pad") -> ConvexPieces:
    """The pieces an engine collides with: contact-exact for a deformed object that carries its origin
    (`RigidObject.deformed_from`) and a grasp; otherwise its convex decomposition.

    A deformed mesh is never taken as its own hull, however nearly convex: a 2 mm dent under a finger changes
    the volume of a box by far less than `decomposition.CONVEX_TOL`, and the hull would fill it."""
    origin = obj.deformed_from
    if origin is None or grasp is None or not corresponds(origin.mesh, obj.mesh):
        return convex_pieces(obj)
    pieces = contact_exact_pieces(obj.mesh, grasp, origin.mesh, convex_pieces(origin), fingertip)
    if not first_touch_agrees(obj.mesh, pieces, grasp, fingertip):
        return convex_pieces(obj)  # a shape the construction does not serve (e.g. a thin wall at a rim)
    return pieces


def first_touch_agrees(mesh: trimesh.Trimesh, pieces: ConvexPieces, grasp: Grasp, fingertip: str,
                       tol_m: float = CHECK_TOL_M) -> bool:
    """Whether a fingertip first meets `pieces` where it meets the mesh, within `tol_m`: a point tip's closing
    ray, a pad's nearest first touch over a grid of closing rays across its footprint (on both, the same
    grid)."""
    contacts = resolve_contacts(mesh, grasp)
    pad = PAD_2F85_M if grasp.gripper == "two_finger" else PAD_3F_M
    tri_mesh, tri_pieces = np.asarray(mesh.triangles), pieces.all_triangles()
    back = 1.0
    for c, d in zip(contacts.points, grasp.closing_array()):
        if fingertip == "point":
            origins = (c - back * d)[None, :]
        else:
            wa, la = finger_axes(d, grasp.approach_array())
            origins = _footprint_rays(c, d, wa, la, (pad[0] / 2, pad[1] / 2), back)
        dirs = np.broadcast_to(d, origins.shape).copy()
        t_mesh, _ = first_hits(tri_mesh, origins, dirs)
        t_pieces, _ = first_hits(tri_pieces, origins, dirs)
        if not np.isfinite(t_mesh.min()) or abs(float(t_pieces.min() - t_mesh.min())) > tol_m:
            return False
    return True


def _footprint_rays(c: np.ndarray, d: np.ndarray, wa: np.ndarray, la: np.ndarray, half: tuple[float, float],
                    back: float) -> np.ndarray:
    """Origins (RAYS_PER_SIDE^2, 3) of closing rays across a footprint (half sizes along `wa`, `la`, m) centred
    on `c`, `back` metres before it along the closing direction `d`."""
    a, b = np.meshgrid(np.linspace(-half[0], half[0], RAYS_PER_SIDE), np.linspace(-half[1], half[1], RAYS_PER_SIDE))
    return c + a.reshape(-1, 1) * wa + b.reshape(-1, 1) * la - back * d


def corresponds(original: trimesh.Trimesh, deformed: trimesh.Trimesh) -> bool:
    """True when `deformed` is `original` with moved vertices (same vertex count, same faces)."""
    return (len(original.vertices) == len(deformed.vertices)
            and np.array_equal(np.asarray(original.faces), np.asarray(deformed.faces)))


def deformation_map(original: trimesh.Trimesh, deformed: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Where `points` (n, 3; m) go: each moves as its closest point on the original surface does."""
    points = np.asarray(points, dtype=float)
    closest, _, tri = trimesh.proximity.closest_point(original, points)
    faces = np.asarray(original.faces)[tri]
    bary = trimesh.triangles.points_to_barycentric(np.asarray(original.vertices)[faces], closest)
    moved = np.asarray(deformed.vertices)[faces] - np.asarray(original.vertices)[faces]  # (n, 3, 3)
    return points + np.einsum("nk,nkd->nd", bary, moved)


Sweep = Callable[[np.ndarray], np.ndarray]


def _sweeper(triangles: np.ndarray, d: np.ndarray, wa: np.ndarray, la: np.ndarray, floor: float) -> Sweep:
    """Where surface points go when swept along the closing direction `d`: to d . x = `floor` (m), but never
    through the object's far side (the first surface a ray from the point meets along `d`, among `triangles`):
    a thin wall or a rim stays as thick as it is. Each call tests only the triangles over its points' box in
    the cross-section (`wa`, `la`)."""
    ta, tb = triangles @ wa, triangles @ la
    lo_a, hi_a, lo_b, hi_b = ta.min(axis=1), ta.max(axis=1), tb.min(axis=1), tb.max(axis=1)

    def sweep(pts: np.ndarray) -> np.ndarray:
        pa, pb = pts @ wa, pts @ la
        over = (hi_a >= pa.min()) & (lo_a <= pa.max()) & (hi_b >= pb.min()) & (lo_b <= pb.max())
        start = pts + SWEEP_START_M * d
        t, _ = first_hits(triangles[over], start, np.broadcast_to(d, start.shape).copy())
        reach = np.minimum(floor - pts @ d, t + SWEEP_START_M)
        return pts + np.maximum(reach, 0.0)[:, None] * d
    return sweep


def _hull_of(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The convex hull (vertices, outward faces), or None for a set with no volume."""
    if len(points) < 4:
        return None
    try:
        h = ConvexHull(points)
    except QhullError:
        return None
    if h.volume < MIN_PIECE_VOLUME_M3:
        return None
    used = np.unique(h.simplices)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[h.simplices]
    verts = points[used]
    # qhull does not orient simplices: make each face's normal point away from the centroid
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri[:, 0] - verts.mean(axis=0)) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces


def clip_hull(verts: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of a convex hull with normal . x <= offset (m), or None when nothing with volume is left."""
    h = verts @ normal - offset
    inside = h <= 0.0
    if inside.all():
        return verts, faces
    if not inside.any():
        return None
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1),
                      axis=0)
    cross = inside[edges[:, 0]] != inside[edges[:, 1]]
    i, j = edges[cross, 0], edges[cross, 1]
    t = h[i] / (h[i] - h[j])
    cut = verts[i] + t[:, None] * (verts[j] - verts[i])
    return _hull_of(np.vstack([verts[inside], cut]))


def _column_parts(hull: tuple[np.ndarray, np.ndarray], centre: np.ndarray, wa: np.ndarray, la: np.ndarray,
                  d: np.ndarray, half: tuple[float, float], depth: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """A hull cut at a column's four sides: the parts outside it unchanged, the part inside only behind `depth`
    (along the closing direction `d`, relative to `centre`)."""
    out: list[tuple[np.ndarray, np.ndarray]] = []
    rest: tuple[np.ndarray, np.ndarray] | None = hull
    for axis, h in ((wa, half[0]), (la, half[1])):
        for sign in (1.0, -1.0):
            if rest is None:
                return out
            n, off = sign * axis, h + sign * float(axis @ centre)
            outside = clip_hull(rest[0], rest[1], -n, -off)  # sign * axis . x >= h: beyond this side
            if outside is not None:
                out.append(outside)
            rest = clip_hull(rest[0], rest[1], n, off)
    if rest is not None:
        behind = clip_hull(rest[0], rest[1], -d, -(depth + float(d @ centre)))  # d . (x - centre) >= depth
        if behind is not None:
            out.append(behind)
    return out


def _clip_triangles(corners: np.ndarray, wa: np.ndarray, la: np.ndarray, a_range: tuple[float, float],
                    b_range: tuple[float, float]) -> np.ndarray:
    """The corners of triangles `corners` (k, 3, 3) cut to the box a = wa . x in a_range, b = la . x in
    b_range (m): the vertices of every cut polygon (the surface inside the box, exactly)."""
    a, b = corners @ wa, corners @ la
    inside = (a >= a_range[0]) & (a <= a_range[1]) & (b >= b_range[0]) & (b <= b_range[1])
    whole = inside.all(axis=1)
    out = [corners[whole].reshape(-1, 3)]
    planes = [(wa, a_range[1]), (-wa, -a_range[0]), (la, b_range[1]), (-la, -b_range[0])]
    for poly in corners[~whole]:
        pts = list(poly)
        for n, off in planes:  # Sutherland-Hodgman, one side of the box at a time
            if not pts:
                break
            h = [float(p @ n) - off for p in pts]
            cut = []
            for k in range(len(pts)):
                p, q, hp, hq = pts[k], pts[(k + 1) % len(pts)], h[k], h[(k + 1) % len(pts)]
                if hp <= 0.0:
                    cut.append(p)
                if (hp <= 0.0) != (hq <= 0.0):
                    cut.append(p + (hp / (hp - hq)) * (q - p))
            pts = cut
        if pts:
            out.append(np.array(pts))
    return np.vstack(out)


def _finger_patches(mesh: trimesh.Trimesh, tri: np.ndarray, centre: np.ndarray, wa: np.ndarray, la: np.ndarray,
                    sweep: Sweep, half: tuple[float, float], core: tuple[float, float],
                    exact_core: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces covering the triangles `tri` of one column (half sizes `half`, m, around `centre`), each
    surface point swept by `sweep`, on a 3 x 3 grid of cells around the core (half sizes `core`); see the
    module docstring for what a cell and the core are."""
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[tri]] - centre  # (k, 3, 3)
    a, b = corners @ wa, corners @ la
    a_lo, a_hi, b_lo, b_hi = a.min(axis=1), a.max(axis=1), b.min(axis=1), b.max(axis=1)
    edges_a = (-half[0] - SEAM_M, -core[0], core[0], half[0] + SEAM_M)
    edges_b = (-half[1] - SEAM_M, -core[1], core[1], half[1] + SEAM_M)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    for i in range(3):
        for j in range(3):
            (lo_a, hi_a), (lo_b, hi_b) = edges_a[i:i + 2], edges_b[j:j + 2]
            here = tri[(a_hi >= lo_a) & (a_lo <= hi_a) & (b_hi >= lo_b) & (b_lo <= hi_b)]
            if len(here) == 0:
                continue
            if i == 1 and j == 1 and exact_core:
                out.extend(surface_groups(mesh, here, wa, la, sweep))
                continue
            # the surface cut to the cell, with a seam over the neighbouring cells but none over the core: the
            # core's pieces cover its triangles whole, and a hull bridging a concavity must not reach into it
            seam = [0.0 if (i, j) == (1, 1) or e in (-core[0], core[0]) else SEAM_M for e in (lo_a, hi_a)]
            seam += [0.0 if (i, j) == (1, 1) or e in (-core[1], core[1]) else SEAM_M for e in (lo_b, hi_b)]
            pts = _clip_triangles(corners[np.searchsorted(tri, here)], wa, la,
                                  (lo_a - seam[0], hi_a + seam[1]), (lo_b - seam[2], hi_b + seam[3])) + centre
            if len(pts):
                piece = _hull_of(np.vstack([pts, sweep(pts)]))
                if piece is not None:
                    out.append(piece)
    return out


def _in_front(hull: tuple[np.ndarray, np.ndarray], centre: np.ndarray, wa: np.ndarray, la: np.ndarray,
              d: np.ndarray, half: tuple[float, float], depth: float) -> bool:
    """Whether a hull may reach in front of `depth` inside the column (then it is cut; else kept whole)."""
    rel = hull[0] - centre
    s, a, b = rel @ d, rel @ wa, rel @ la
    lateral = (a.max() >= -half[0]) & (a.min() <= half[0]) & (b.max() >= -half[1]) & (b.min() <= half[1])
    return bool(lateral and s.min() < depth)


def contact_exact_pieces(mesh: trimesh.Trimesh, grasp: Grasp, original: trimesh.Trimesh,
                         original_pieces: ConvexPieces, fingertip: str = "pad") -> ConvexPieces:
    """See the module docstring. `mesh` is `original` with moved vertices; `original_pieces` its pieces;
    `fingertip` (pad or point) sets the exact core of each column."""
    hulls: list[tuple[np.ndarray, np.ndarray]] = []
    for v, _ in original_pieces.hulls:
        mapped = _hull_of(deformation_map(original, mesh, v))
        if mapped is not None:
            hulls.append(mapped)
    contacts = resolve_contacts(mesh, grasp)
    closing, approach = grasp.closing_array(), grasp.approach_array()
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    triangles = vertices[faces]
    pad = PAD_2F85_M if grasp.gripper == "two_finger" else PAD_3F_M
    exact_core = fingertip == "point"
    r = POINT_RADIUS_M + POINT_CORE_MARGIN_M
    core = (r, r) if exact_core else (pad[0] / 2, pad[1] / 2)
    half = (core[0] + ZONE_MARGIN_M, core[1] + ZONE_MARGIN_M)
    claimed = np.zeros(len(faces), dtype=bool)
    patches: list[tuple[np.ndarray, np.ndarray]] = []
    back = 1.0  # rays start well outside any graspable object
    for c, d in zip(contacts.points, closing):
        wa, la = finger_axes(d, approach)
        # the deepest first touch over the footprint (not the column: beyond an object's edge the column's rays
        # meet its sides, and a floor there would leave nothing of the mapped pieces)
        origins = _footprint_rays(c, d, wa, la, core, back)
        t, f = first_hits(triangles, origins, np.broadcast_to(d, origins.shape).copy())
        hits = t[f >= 0] - back
        # a ray past an edge (a bowl's rim) meets far surfaces: those are left to the mapped pieces
        depth = float(np.max(hits[hits <= min(hits.min(), 0.0) + DEPTH_WINDOW_M])) if len(hits) else 0.0
        floor = depth + FLOOR_M
        rel = triangles - c  # (t, 3, 3)
        ta, tb, ts = rel @ wa, rel @ la, rel @ d
        # every triangle reaching into the column (its box in the cross-section overlaps it; the cut is exact)
        near = ((ta.max(axis=1) >= -half[0] - SEAM_M) & (ta.min(axis=1) <= half[0] + SEAM_M)
                & (tb.max(axis=1) >= -half[1] - SEAM_M) & (tb.min(axis=1) <= half[1] + SEAM_M))
        # only faces the finger can see: sweeping a face that looks away (the far side of a thin wall, another
        # finger's) along the closing direction would carry it out of the object
        facing = np.asarray(mesh.face_normals) @ d <= FACING_MAX
        mine = near & facing & (ts.min(axis=1) <= floor) & ~claimed
        claimed |= mine
        sweep = _sweeper(triangles[near], d, wa, la, floor + float(d @ c))
        patches.extend(_finger_patches(mesh, np.flatnonzero(mine), c, wa, la, sweep, half, core, exact_core))
        cut: list[tuple[np.ndarray, np.ndarray]] = []
        for h in hulls:
            cut.extend(_column_parts(h, c, wa, la, d, half, floor) if _in_front(h, c, wa, la, d, half, floor)
                       else [h])
        hulls = cut
    return ConvexPieces(hulls=tuple(hulls + patches), method="contact-exact", cache_file=None)


def _shell(mesh: trimesh.Trimesh, tri: np.ndarray, sweep: Sweep
           ) -> tuple[tuple[np.ndarray, np.ndarray] | None, float]:
    """The hull of triangles `tri` and their corners swept by `sweep`, and how far (m) the deepest of their
    vertices and edge midpoints lies inside it (0 when the triangles are all on its boundary)."""
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[tri]]  # (k, 3, 3)
    pts = np.vstack([corners.reshape(-1, 3), sweep(corners.reshape(-1, 3))])
    try:
        h = ConvexHull(pts)
    except QhullError:
        return None, np.inf
    probes = np.vstack([corners.reshape(-1, 3), 0.5 * (corners + np.roll(corners, 1, axis=1)).reshape(-1, 3)])
    depth = float(np.max(-np.max(probes @ h.equations[:, :3].T + h.equations[:, 3], axis=1)))
    return _hull_of(pts), max(depth, 0.0)


def surface_groups(mesh: trimesh.Trimesh, tri: np.ndarray, wa: np.ndarray, la: np.ndarray, sweep: Sweep
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces covering triangles `tri` exactly (within `SURFACE_TOL_M`), swept by `sweep`: a k-d split
    over the plane of `wa` and `la` halves a group until its hull keeps its surface on its boundary."""
    centres = np.asarray(mesh.triangles_center)[tri]
    uv = np.stack([centres @ wa, centres @ la], axis=1)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    stack = [np.arange(len(tri))]
    while stack:
        idx = stack.pop()
        piece, depth = _shell(mesh, tri[idx], sweep)
        if depth <= SURFACE_TOL_M or len(idx) == 1:
            if piece is not None:
                out.append(piece)
            continue
        lo, hi = uv[idx].min(axis=0), uv[idx].max(axis=0)
        k = int(np.argmax(hi - lo))  # halve the longer side
        left = uv[idx, k] <= 0.5 * (lo[k] + hi[k])
        if left.all() or not left.any():
            left = np.arange(len(idx)) < len(idx) // 2
        stack.extend([idx[left], idx[~left]])
    return out
