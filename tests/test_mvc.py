"""Mean value coordinates: the properties that make them a deformation basis, and their degenerate positions."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

from advgrasp_xsim.attack.cage import box_cage, mean_value_total
from advgrasp_xsim.attack.mvc import mean_value_coordinates


def _cage(seed: int, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box cage around random points and points strictly inside it."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.05, 0.05, size=(30, 3)) * rng.uniform(0.3, 1.0, size=3)
    cage = box_cage(pts, cell, 0.2 * cell)
    return cage.vertices, cage.faces, pts


def _convex_cage(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An irregular convex cage (hull of random points) and points inside it."""
    rng = np.random.default_rng(seed)
    hull = trimesh.convex.convex_hull(rng.normal(size=(40, 3)))
    pts = rng.normal(size=(200, 3)) * 0.3
    pts = pts[hull.contains(pts)][:25]
    return np.asarray(hull.vertices), np.asarray(hull.faces), pts


def _scale(v: np.ndarray) -> float:
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


@given(seed=st.integers(0, 10_000), cell=st.sampled_from([0.02, 0.035, 0.05]))
def test_partition_of_unity_and_linear_precision_on_box_cages(seed, cell):
    v, f, pts = _cage(seed, cell)
    w = mean_value_coordinates(pts, v, f)
    assert np.all(np.isfinite(w))
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.abs(w @ v - pts).max() <= 1e-12 * _scale(v)
    assert w.min() >= 0.0  # mean value coordinates are positive inside a convex cage


@given(seed=st.integers(0, 10_000))
def test_linear_precision_on_irregular_convex_cages(seed):
    v, f, pts = _convex_cage(seed)
    w = mean_value_coordinates(pts, v, f)
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.abs(w @ v - pts).max() <= 1e-11 * _scale(v)


def test_linear_precision_inside_a_non_convex_cage():
    a = trimesh.creation.box(extents=[2, 1, 1])
    b = trimesh.creation.box(extents=[1, 2, 1])
    b.apply_translation([0.5, 0.5, 0])
    u = trimesh.boolean.union([a, b], engine="manifold")
    v, f = trimesh.remesh.subdivide_to_size(u.vertices, u.faces, max_edge=0.3)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1.5, size=(600, 3))
    pts = pts[trimesh.Trimesh(v, f).contains(pts)][:40]
    w = mean_value_coordinates(pts, v, f)
    assert w.min() < 0  # MVC may be negative in a non-convex cage, and still reproduce linear functions
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.abs(w @ v - pts).max() <= 1e-11 * _scale(v)


def test_orientation_of_the_cage_does_not_matter():
    v, f, pts = _convex_cage(7)
    assert np.allclose(mean_value_coordinates(pts, v, f), mean_value_coordinates(pts, v, f[:, ::-1]), atol=1e-13)


@given(seed=st.integers(0, 10_000))
def test_identity_deformation_leaves_the_mesh_unchanged(seed):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    mesh.apply_translation(np.random.default_rng(seed).uniform(-0.01, 0.01, 3))
    cage = box_cage(mesh.vertices, 0.02, 0.004)
    w = mean_value_coordinates(mesh.vertices, cage.vertices, cage.faces)
    assert np.abs(w @ cage.vertices - mesh.vertices).max() <= 1e-12 * _scale(cage.vertices)


@given(seed=st.integers(0, 10_000))
def test_affine_cage_motion_moves_the_points_by_the_same_map(seed):
    rng = np.random.default_rng(seed)
    v, f, pts = _cage(seed, 0.03)
    a = np.eye(3) + 0.3 * rng.normal(size=(3, 3))
    t = rng.normal(size=3) * 0.05
    w = mean_value_coordinates(pts, v, f)
    moved = w @ (v @ a.T + t)
    assert np.abs(moved - (pts @ a.T + t)).max() <= 1e-11 * _scale(v)


@given(seed=st.integers(0, 10_000),
       offset=st.sampled_from([0.0, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4]),
       where=st.sampled_from(["face", "edge", "vertex"]))
def test_robust_at_degenerate_positions(seed, offset, where):
    """Points on a cage face, on an edge, at a vertex, and at tiny distances inside (nearly coplanar)."""
    rng = np.random.default_rng(seed)
    cage = box_cage(np.array([[0.0, 0.0, 0.0], [0.1, 0.08, 0.06]]), 0.03, 0.01)
    v, f = cage.vertices, cage.faces
    tri = v[f[rng.integers(len(f), size=20)]]
    bary = {"face": rng.dirichlet([1, 1, 1], 20), "edge": np.tile([0.5, 0.5, 0.0], (20, 1)),
            "vertex": np.tile([1.0, 0.0, 0.0], (20, 1))}[where]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    pts = np.einsum("ij,ijk->ik", bary, tri) - offset * normal  # inward by `offset`
    w = mean_value_coordinates(pts, v, f)
    assert np.all(np.isfinite(w))
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-12)
    err = np.abs(w @ v - pts).max()
    if offset < 1e-10:  # within ~1e-9 of the triangle's size a point snaps onto the face: error <= its distance
        assert err <= offset + 1e-12 * _scale(v)
    else:
        assert err <= 1e-10 * _scale(v)
    assert w.min() >= -1e-12


def test_a_point_at_a_cage_vertex_gets_that_vertex_only():
    cage = box_cage(np.array([[0.0, 0.0, 0.0], [0.05, 0.05, 0.05]]), 0.02, 0.005)
    w = mean_value_coordinates(cage.vertices[[3, 10]], cage.vertices, cage.faces)
    expected = np.zeros_like(w)
    expected[0, 3] = expected[1, 10] = 1.0
    assert np.array_equal(w, expected)


@given(seed=st.integers(0, 10_000), n_cols=st.integers(1, 40))
def test_column_subset_with_the_closed_form_total_equals_the_full_weights(seed, n_cols):
    rng = np.random.default_rng(seed)
    v, f, pts = _cage(seed, 0.025)
    cage = box_cage(pts, 0.025, 0.005)
    cols = np.sort(rng.choice(cage.n_points, size=min(n_cols, cage.n_points), replace=False))
    full = mean_value_coordinates(pts, cage.vertices, cage.faces)
    totals = mean_value_total(pts, cage.lo, cage.hi)
    sub = mean_value_coordinates(pts, cage.vertices, cage.faces, columns=cols, totals=totals)
    assert np.abs(sub - full[:, cols]).max() <= 1e-12
    sub_t = mean_value_coordinates(pts, cage.vertices, cage.faces, columns=cols, totals=totals,
                                   dtype=np.float32, transposed=True)
    assert sub_t.shape == (len(cols), len(pts)) and sub_t.dtype == np.float32
    assert np.abs(sub_t.T - full[:, cols]).max() <= 1e-7


def test_closed_form_total_matches_the_sum_of_unnormalised_weights():
    """The box's integral of 1/r equals the sum of the per-triangle weights: it checks their absolute scale."""
    cage = box_cage(np.array([[-0.04, -0.03, -0.02], [0.04, 0.03, 0.02]]), 0.02, 0.004)
    pts = np.random.default_rng(0).uniform(cage.lo + 1e-3, cage.hi - 1e-3, size=(50, 3))
    totals = mean_value_total(pts, cage.lo, cage.hi)
    ones = mean_value_coordinates(pts, cage.vertices, cage.faces, columns=np.arange(cage.n_points), totals=totals)
    assert np.allclose(ones.sum(axis=1), 1.0, atol=1e-12)
    # and at the centre of a cube the total is 6 times the integral over one face, by symmetry:
    cube = box_cage(np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]), 1.0, 0.5)
    centre_total = mean_value_total(np.zeros((1, 3)), cube.lo, cube.hi)[0]
    # direct quadrature of a / (a^2 + s^2 + t^2)^2 over one face, a = 1.5, s, t in [-1.5, 1.5]
    s = np.linspace(-1.5, 1.5, 2001)
    ss, tt = np.meshgrid(s, s)
    integrand = 1.5 / (1.5 ** 2 + ss ** 2 + tt ** 2) ** 2
    face = np.trapezoid(np.trapezoid(integrand, s, axis=1), s)
    assert centre_total == pytest.approx(6 * face, rel=1e-6)


def test_memory_budget_chunks_give_the_same_weights():
    v, f, pts = _cage(11, 0.02)
    a = mean_value_coordinates(pts, v, f, memory_mb=0.01)  # one point per chunk
    b = mean_value_coordinates(pts, v, f, memory_mb=256)
    assert np.abs(a - b).max() <= 1e-15  # the same up to rounding (SIMD tails differ with the chunk shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_attacks_weights_do_not_depend_on_the_chunking(seed):
    """The attack's path (a column subset, the closed-form totals, float32, transposed) is element-wise: the
    chunk size, which follows the memory budget and the cache cap, changes no bit of it."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.04, 0.04, size=(700, 3)) * np.array([1.0, 0.6, 1.4])
    cage = box_cage(pts, 0.01, 0.001, 100_000)
    cols = np.sort(rng.choice(cage.n_points, size=min(300, cage.n_points), replace=False))
    totals = mean_value_total(pts, cage.lo, cage.hi)
    runs = [mean_value_coordinates(pts, cage.vertices, cage.faces, columns=cols, totals=totals, dtype=np.float32,
                                   memory_mb=mb, transposed=True) for mb in (0.01, 1.0, 16.0, 64.0, 512.0)]
    for w in runs[1:]:
        assert w.tobytes() == runs[0].tobytes()
