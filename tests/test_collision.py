"""Contact-exact collision geometry: exact where a fingertip meets the deformed surface, the original's pieces
carried through the deformation elsewhere, and a fresh decomposition when there is no correspondence."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from advgrasp_xsim.backends.collision import (POINT_CORE_MARGIN_M, SURFACE_TOL_M, clip_hull, collision_pieces,
                                              contact_exact_pieces, corresponds, deformation_map)
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import POINT_RADIUS_M
from advgrasp_xsim.contacts import first_hits
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject, from_mesh

SIZE = (0.06, 0.05, 0.08)  # box extents, m; the fingers close along x onto its +x and -x faces


def _box() -> RigidObject:
    mesh = trimesh.creation.box(extents=SIZE)
    for _ in range(4):  # triangles of about 5 mm, so a dent can be made of moved vertices
        mesh = mesh.subdivide()
    return from_mesh(mesh, mass=0.5, name="box")


def _grasp() -> Grasp:
    return Grasp(gripper="two_finger", contacts=[[-0.03, 0.0, 0.0], [0.03, 0.0, 0.0]],
                 closing=[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], approach=[0.0, 0.0, -1.0])


def _deformed(obj: RigidObject, depth_m: float, radius_m: float = 0.008) -> RigidObject:
    """The box with its +x face pushed in (depth > 0: a dent) or out (< 0: a bump) around the contact."""
    v = np.array(obj.mesh.vertices)
    on_face = np.isclose(v[:, 0], SIZE[0] / 2)
    r = np.hypot(v[:, 1], v[:, 2])
    v[on_face, 0] -= depth_m * np.clip(1.0 - r[on_face] / radius_m, 0.0, None)
    return obj.with_mesh(trimesh.Trimesh(v, np.asarray(obj.mesh.faces), process=False), deformed=True)


def _ray_hit(triangles: np.ndarray, origin: np.ndarray, d: np.ndarray) -> float:
    t, f = first_hits(triangles, origin[None, :], d[None, :])
    return float(t[0]) if f[0] >= 0 else np.inf


def _closing_rays(obj: RigidObject, pieces: ConvexPieces, half_m: float, n: int = 15) -> np.ndarray:
    """|first hit on the pieces - on the mesh| (m) of closing rays across both fingers' columns."""
    errors = []
    for x, d in ((0.03, np.array([-1.0, 0.0, 0.0])), (-0.03, np.array([1.0, 0.0, 0.0]))):
        for y in np.linspace(-half_m, half_m, n):
            for z in np.linspace(-half_m, half_m, n):
                o = np.array([x, y, z]) - 0.1 * d
                errors.append(abs(_ray_hit(pieces.all_triangles(), o, d) - _ray_hit(obj.mesh.triangles, o, d)))
    return np.array(errors)


def test_clipping_a_hull_keeps_the_side_asked_for():
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    v, f = np.asarray(cube.vertices), np.asarray(cube.faces)
    n = np.array([1.0, 0.0, 0.0])
    half = clip_hull(v, f, n, 0.25)
    assert half is not None and trimesh.convex.convex_hull(half[0]).volume == pytest.approx(0.75)
    assert np.max(half[0] @ n) == pytest.approx(0.25)
    assert clip_hull(v, f, n, -0.6) is None
    kept = clip_hull(v, f, n, 0.6)
    assert kept is not None and np.array_equal(kept[0], v)


def test_the_deformation_map_moves_surface_points_with_the_mesh():
    obj = _box()
    adv = _deformed(obj, 0.002)
    v0, v1 = np.asarray(obj.mesh.vertices), np.asarray(adv.mesh.vertices)
    assert np.allclose(deformation_map(obj.mesh, adv.mesh, v0), v1, atol=1e-12)
    mid = 0.5 * (v0[obj.mesh.faces[:, 0]] + v0[obj.mesh.faces[:, 1]])  # edge midpoints move with their edge
    expect = 0.5 * (v1[obj.mesh.faces[:, 0]] + v1[obj.mesh.faces[:, 1]])
    assert np.allclose(deformation_map(obj.mesh, adv.mesh, mid), expect, atol=1e-9)
    shifted = trimesh.Trimesh(v0 + [0.001, -0.002, 0.003], obj.mesh.faces, process=False)
    inner = np.array([[0.0, 0.0, 0.0], [0.01, 0.01, 0.01]])
    assert np.allclose(deformation_map(obj.mesh, shifted, inner), inner + [0.001, -0.002, 0.003])


@pytest.mark.parametrize("depth_m", [0.002, -0.002])
def test_a_point_tip_meets_the_deformed_surface_not_a_hull_over_it(depth_m):
    obj = _box()
    adv = _deformed(obj, depth_m)
    pieces = collision_pieces(adv, _grasp(), "point")
    assert pieces.method == "contact-exact"
    d = np.array([-1.0, 0.0, 0.0])
    exact = _ray_hit(adv.mesh.triangles, np.array([0.1, 0.0, 0.0]), d)
    got = _ray_hit(pieces.all_triangles(), np.array([0.1, 0.0, 0.0]), d)
    assert exact == pytest.approx(0.1 - SIZE[0] / 2 + depth_m)  # the dent's bottom or the bump's top
    assert got == pytest.approx(exact, abs=SURFACE_TOL_M)
    # a fresh hull of the dented box fills the dent: the finger would stop 2 mm early
    hull = trimesh.convex.convex_hull(adv.mesh.vertices)
    assert abs(_ray_hit(hull.triangles, np.array([0.1, 0.0, 0.0]), d) - exact) == pytest.approx(max(depth_m, 0.0),
                                                                                                abs=1e-9)
    # across the core of both columns (inside its edge, where the cells around it are cut) no piece stands in
    # front of the surface: a point tip's whole reach is exact
    assert np.max(_closing_rays(adv, pieces, POINT_RADIUS_M + POINT_CORE_MARGIN_M - 0.001)) <= SURFACE_TOL_M


def _pad_touch(points: np.ndarray, half: tuple[float, float]) -> float:
    """How far out (+x, m) a pad on the +x face, closing along -x, first meets `points` in its footprint."""
    inside = (np.abs(points[:, 1]) <= half[0]) & (np.abs(points[:, 2]) <= half[1])
    return float(np.max(points[inside, 0]))


@pytest.mark.parametrize("depth_m", [0.002, -0.002])
def test_a_pad_first_meets_the_deformed_surface_where_the_mesh_says(depth_m):
    from advgrasp_xsim.backends.grippers import PAD_2F85_M, finger_axes

    obj = _box()
    adv = _deformed(obj, depth_m)
    pieces = collision_pieces(adv, _grasp(), "pad")
    g = _grasp()
    wa, la = finger_axes(g.closing_array()[1], g.approach_array())  # the +x finger: width along y, length z
    assert abs(wa[1]) == pytest.approx(1.0) and abs(la[2]) == pytest.approx(1.0)
    half = (PAD_2F85_M[0] / 2, PAD_2F85_M[1] / 2)
    exact = _pad_touch(np.asarray(adv.mesh.vertices), half)
    assert exact == pytest.approx(SIZE[0] / 2 - min(depth_m, 0.0))  # a dent: the rim; a bump: its top
    assert _pad_touch(pieces.all_vertices(), half) == pytest.approx(exact, abs=1e-9)
    # under the pad's footprint lies one piece: the hull of the surface there
    centre = [v for v, _ in pieces.hulls if np.all(np.abs(v[:, 1]) <= half[0] + 1e-9)
              and np.all(np.abs(v[:, 2]) <= half[1] + 1e-9) and np.max(v[:, 0]) > 0.02]
    assert len(centre) == 1


def test_outside_the_core_the_pieces_never_reach_in_front_of_the_surface():
    obj = _box()
    adv = _deformed(obj, 0.002, radius_m=0.02)
    pieces = collision_pieces(adv, _grasp())
    err = _closing_rays(adv, pieces, 0.024, n=13)
    assert np.all(np.isfinite(err))  # every ray across the footprint meets the pieces
    # a flat pad bearing on the column feels its hull; a ray may end on a hull face over the 2 mm dent, never
    # farther out than the surface's own convex hull over the cell (here the flat face around the dent)
    assert np.max(err) <= 0.002 + 1e-9
    assert np.max(err) > 0.001  # the pad's cell does bridge the dent (the point tip's core would not)


@pytest.mark.parametrize("fingertip", ["pad", "point"])
def test_the_pieces_are_convex_and_fill_the_object(fingertip):
    from scipy.spatial import Delaunay

    obj = _box()
    adv = _deformed(obj, 0.002)
    pieces = collision_pieces(adv, _grasp(), fingertip)
    # no hole a finger could pass through: every point inside the mesh (bar a skin the hulls' cuts may leave
    # at a column's floor) lies in some piece, and so does the closing line from face to face
    inside = trimesh.sample.volume_mesh(adv.mesh, 4000)
    line = np.stack([np.linspace(-0.0295, 0.0275, 115), np.zeros(115), np.zeros(115)], axis=1)  # to the dent
    for pts in (inside, line):
        covered = np.zeros(len(pts), dtype=bool)
        for v, _ in pieces.hulls:
            covered |= Delaunay(v).find_simplex(pts) >= 0
        assert covered.all()
    for v, f in pieces.hulls:
        m = trimesh.Trimesh(v, f, process=False)
        assert m.volume > 0 and trimesh.convex.convex_hull(v).volume == pytest.approx(m.volume, rel=1e-6)
    # away from the columns the original's (single) hull carried through the deformation remains
    rays = [(np.array([0.0, 0.1, 0.0]), np.array([0.0, -1.0, 0.0])), (np.array([0.0, 0.0, 0.1]),
                                                                      np.array([0.0, 0.0, -1.0]))]
    for o, d in rays:
        assert _ray_hit(pieces.all_triangles(), o, d) == pytest.approx(_ray_hit(adv.mesh.triangles, o, d), abs=1e-9)


def test_without_a_correspondence_the_mesh_is_decomposed_afresh():
    obj = _box()
    adv = _deformed(obj, 0.002)
    assert corresponds(obj.mesh, adv.mesh)
    assert collision_pieces(adv).method != "contact-exact"  # no grasp: no columns to keep exact
    plain = adv.with_mesh(adv.mesh)  # the same shape, origin unknown
    assert plain.deformed_from is None and collision_pieces(plain, _grasp()).method != "contact-exact"
    other = trimesh.Trimesh(np.asarray(adv.mesh.vertices), np.asarray(adv.mesh.faces)[::-1], process=False)
    assert not corresponds(obj.mesh, other)


def test_contact_exact_is_deterministic():
    obj = _box()
    adv = _deformed(obj, 0.002)
    base = collision_pieces(obj)
    a = contact_exact_pieces(adv.mesh, _grasp(), obj.mesh, base)
    b = contact_exact_pieces(adv.mesh, _grasp(), obj.mesh, base)
    assert len(a.hulls) == len(b.hulls)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a.hulls, b.hulls))


@pytest.mark.parametrize("fingertip", ["pad", "point"])
def test_pieces_whose_first_touch_is_off_are_replaced_by_a_fresh_decomposition(fingertip, monkeypatch):
    import advgrasp_xsim.backends.collision as collision
    from advgrasp_xsim.backends.collision import first_touch_agrees

    obj = _box()
    adv = _deformed(obj, -0.002)  # a bump: the pad and the point tip both first meet its top
    good = collision_pieces(adv, _grasp(), fingertip)
    assert good.method == "contact-exact" and first_touch_agrees(adv.mesh, good, _grasp(), fingertip)
    # pieces that miss the bump (the original's hull) fail the check, and then the mesh is decomposed afresh
    flat = ConvexPieces(hulls=collision_pieces(obj).hulls, method="contact-exact", cache_file=None)
    assert not first_touch_agrees(adv.mesh, flat, _grasp(), fingertip)
    monkeypatch.setattr(collision, "contact_exact_pieces", lambda *args: flat)
    assert collision.collision_pieces(adv, _grasp(), fingertip).method != "contact-exact"
