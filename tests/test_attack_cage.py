"""The box cage: closed, outward, square cells of the cage size, every vertex strictly inside."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

from advgrasp_xsim.attack.cage import box_cage, rings, surface_point_count
from advgrasp_xsim.errors import UserError


@given(ext=st.tuples(*[st.floats(0.005, 0.2)] * 3), cell=st.sampled_from([0.04, 0.02, 0.01, 0.005]),
       seed=st.integers(0, 1000))
def test_cage_is_a_closed_outward_grid_around_the_points(ext, cell, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 1, size=(50, 3)) * np.asarray(ext) + rng.normal(size=3)
    cage = box_cage(pts, cell, 0.1 * cell)
    mesh = trimesh.Trimesh(cage.vertices, cage.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(float(np.prod(cage.hi - cage.lo)), rel=1e-9)  # positive: outward
    assert np.allclose(cage.hi - cage.lo, np.asarray(cage.counts) * cell)
    assert cage.n_points == surface_point_count(cage.counts) == len(np.unique(cage.vertices, axis=0))
    # square cells: every cage edge is axis-aligned of length `cell`, or a cell diagonal
    e = mesh.edges_unique_length
    assert np.all(np.isclose(e, cell) | np.isclose(e, cell * np.sqrt(2)))
    assert cage.strictly_inside(pts, tol=0.1 * cell - 1e-12)
    # grid vertices sit on the box surface
    on = np.isclose(cage.vertices, cage.lo) | np.isclose(cage.vertices, cage.hi)
    assert np.all(on.any(axis=1))


def test_cage_size_halving_grows_the_control_points_about_four_fold():
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.08, 0.06]])
    n = [box_cage(pts, 0.04 / 2 ** k, 0.004 / 2 ** k).n_points for k in range(5)]
    ratios = np.array(n[1:]) / np.array(n[:-1])
    assert np.all(ratios[1:] > 3.0) and np.all(ratios < 6.0)


def test_too_large_an_object_is_a_user_error():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    with pytest.raises(UserError, match="too large for the cage settings"):
        box_cage(pts, 0.0025, 0.00025)


def test_rings_walk_the_grid():
    cage = box_cage(np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]), 0.02, 0.002)
    adj = cage.adjacency()
    centre = int(np.argmin(np.linalg.norm(cage.vertices - [0.05, 0.05, cage.hi[2]], axis=1)))
    one = rings(adj, np.array([centre]), 1)
    assert centre in one and len(one) == 7  # a face-interior grid vertex of the two-triangle split
    assert np.all(np.linalg.norm(cage.vertices[one] - cage.vertices[centre], axis=1) <= 0.02 * np.sqrt(2) + 1e-12)
    assert set(one) <= set(rings(adj, np.array([centre]), 2))
