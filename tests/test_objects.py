"""Objects: catalogue, validation, mass properties."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from advgrasp_xsim.catalog import PRIMITIVES, scanned_manifest
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ObjectSpec
from advgrasp_xsim.objects import from_mesh, load_object, mass_properties


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_every_primitive_is_a_valid_solid(name):
    obj = load_object(f"builtin:{name}")
    assert obj.mesh.is_watertight and obj.mesh.is_winding_consistent and obj.mesh.volume > 0
    assert obj.mass == 1.0
    assert obj.mesh.contains(obj.com[None])[0]
    edges = obj.mesh.edges_unique_length
    assert edges.max() <= 0.01 + 1e-9, "primitives are subdivided to the default 1 cm edge"


def test_box_mass_properties_are_exact():
    obj = load_object(ObjectSpec(source="builtin:box?size=0.06,0.1,0.04", mass=2.0))
    np.testing.assert_allclose(obj.mesh.extents, [0.06, 0.1, 0.04], atol=1e-12)
    np.testing.assert_allclose(obj.com, 0, atol=1e-12)
    a, b, c = 0.06, 0.1, 0.04
    expected = 2.0 / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(obj.inertia, expected, rtol=1e-9, atol=1e-15)


def test_sphere_volume_close_to_analytic():
    obj = load_object("builtin:sphere?radius=0.04")
    assert obj.mesh.volume == pytest.approx(4 / 3 * np.pi * 0.04**3, rel=0.02)


def test_com_override_moves_inertia_by_parallel_axis():
    base = load_object("builtin:box")
    d = np.array([0.01, -0.02, 0.005])
    moved = load_object(ObjectSpec(source="builtin:box", com=tuple(d)))
    np.testing.assert_allclose(moved.com, d)
    expected = base.inertia + base.mass * (d @ d * np.eye(3) - np.outer(d, d))
    np.testing.assert_allclose(moved.inertia, expected, rtol=1e-12)


def test_com_override_outside_object_is_rejected():
    with pytest.raises(UserError, match="outside"):
        load_object(ObjectSpec(source="builtin:box", com=(0.5, 0, 0)))


def test_mass_properties_scale_linearly_with_mass():
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    c1, i1 = mass_properties(mesh, 1.0)
    c3, i3 = mass_properties(mesh, 3.0)
    np.testing.assert_allclose(c1, c3)
    np.testing.assert_allclose(i3, 3 * i1)


def test_millimetre_mesh_is_rejected_with_a_hint():
    mesh = trimesh.creation.box(extents=(60, 100, 60))
    with pytest.raises(UserError, match="millimetres"):
        from_mesh(mesh, name="mm_box")


def test_non_finite_vertices_are_rejected():
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    v = mesh.vertices.copy()
    v[0, 0] = np.nan
    with pytest.raises(UserError, match="non-finite"):
        from_mesh(trimesh.Trimesh(v, mesh.faces, process=False))


def test_open_mesh_that_cannot_be_repaired_is_rejected():
    # A tube without caps: two 32-edge holes, more than hole filling closes.
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=32)
    side = np.abs(mesh.face_normals[:, 2]) < 0.5
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[side], process=False)
    with pytest.raises(UserError, match="watertight"):
        from_mesh(open_mesh, name="open")


def test_small_hole_is_repaired():
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    holed = trimesh.Trimesh(mesh.vertices, mesh.faces[1:], process=False)
    obj = from_mesh(holed, name="holed")
    assert obj.mesh.is_watertight
    assert obj.mesh.volume == pytest.approx(0.05**3, rel=1e-9)


def test_inverted_mesh_is_fixed():
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    mesh.invert()
    assert from_mesh(mesh).mesh.volume > 0


def test_flat_mesh_is_degenerate():
    v = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2], [0, 2, 1], [1, 2, 3]])
    with pytest.raises(UserError):
        from_mesh(trimesh.Trimesh(v, f, process=False))


def test_mesh_file_round_trip(tmp_path):
    mesh = trimesh.creation.icosphere(radius=0.03)
    for ext in (".obj", ".stl", ".ply", ".off", ".glb"):
        p = tmp_path / f"s{ext}"
        mesh.export(p)
        obj = load_object(str(p))
        assert obj.mesh.volume == pytest.approx(mesh.volume, rel=1e-6)


@pytest.mark.parametrize(
    "source, fragment",
    [("missing.obj", "not found"), ("builtin:pyramid", "unknown built-in"), ("builtin:box?size=0.1,0.1", "size"),
     ("builtin:box?radius=0.1", "no parameter"), ("pybullet_data:cat", "unknown pybullet_data"),
     ("pybullet_data:random/1000", "0 to 999")],
)
def test_bad_sources(source, fragment):
    with pytest.raises(UserError, match=fragment):
        load_object(source)


def test_unsupported_and_corrupt_files(tmp_path):
    p = tmp_path / "m.xyz"
    p.write_text("1 2 3")
    with pytest.raises(UserError, match="unsupported"):
        load_object(str(p))
    q = tmp_path / "m.stl"
    q.write_bytes(b"\x00\x01garbage")
    with pytest.raises(UserError):
        load_object(str(q))


@pytest.mark.parametrize("name", ["duck", "teddy", "mug", "random/0", "random/500"])
def test_pybullet_data_objects_load_closed(name):
    pytest.importorskip("pybullet_data")
    obj = load_object(f"pybullet_data:{name}")
    assert obj.mesh.is_watertight and obj.mesh.volume > 0
    assert 0.01 < obj.mesh.extents.max() < 0.3


def test_objects_prefix_needs_a_directory(monkeypatch):
    monkeypatch.delenv("ADVGRASP_OBJECTS", raising=False)
    with pytest.raises(UserError, match="objects-dir"):
        load_object("objects:banana")


@pytest.mark.scanned
def test_every_scanned_object_loads(objects_dir):
    entries = scanned_manifest(objects_dir)
    assert len(entries) == 20
    for e in entries:
        obj = load_object(f"objects:{e['name']}", objects_dir)
        assert obj.mesh.is_watertight
        assert obj.mesh.volume == pytest.approx(e["volume_m3"], rel=1e-3)


@pytest.mark.scanned
def test_scanned_object_from_env(objects_dir, monkeypatch):
    monkeypatch.setenv("ADVGRASP_OBJECTS", str(objects_dir))
    assert load_object("objects:orange").name == "objects:orange"
    with pytest.raises(UserError, match="no object"):
        load_object("objects:unicorn")
