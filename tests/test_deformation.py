"""Chamfer, Hausdorff and L2 on mesh vertices, normalised by the original's bounding-box diagonal."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

from advgrasp_xsim.metrics.deformation import deformation


def _sphere() -> np.ndarray:
    return np.asarray(trimesh.creation.icosphere(subdivisions=2, radius=0.04).vertices)


def test_identical_meshes_have_zero_deformation():
    v = _sphere()
    d = deformation(v, v.copy())
    assert d.chamfer == d.hausdorff == d.l2 == d.max_displacement_m == 0.0
    assert d.bbox_diagonal_m == pytest.approx(np.linalg.norm(v.max(0) - v.min(0)))


@given(t=st.tuples(*[st.floats(-0.01, 0.01)] * 3))
def test_translation_gives_l2_equal_to_the_shift(t):
    v = _sphere()
    d = deformation(v, v + np.asarray(t))
    shift = float(np.linalg.norm(t))
    assert d.l2_m == pytest.approx(shift, abs=1e-15)
    assert d.max_displacement_m == pytest.approx(shift, abs=1e-15)
    assert d.l2 == pytest.approx(shift / d.bbox_diagonal_m, abs=1e-13)
    # nearest neighbours can only be closer than the corresponding vertex
    assert d.chamfer_m <= shift + 1e-15 and d.hausdorff_m <= shift + 1e-15


def test_one_moved_vertex():
    v = _sphere()
    w = v.copy()
    w[0] *= 1.5  # 2 cm outward, far from every other vertex
    d = deformation(v, w)
    moved = 0.5 * np.linalg.norm(v[0])
    assert d.max_displacement_m == pytest.approx(moved)
    assert d.l2_m == pytest.approx(moved / np.sqrt(len(v)))
    # Hausdorff: the moved vertex's distance to the nearest original vertex
    assert d.hausdorff_m == pytest.approx(np.min(np.linalg.norm(v - w[0], axis=1)))
    nn_ab = np.min(np.linalg.norm(w[None, :, :] - v[:, None, :], axis=2), axis=1)
    nn_ba = np.min(np.linalg.norm(v[None, :, :] - w[:, None, :], axis=2), axis=1)
    assert d.chamfer_m == pytest.approx(0.5 * (nn_ab.mean() + nn_ba.mean()))


def test_normalised_measures_do_not_depend_on_scale():
    rng = np.random.default_rng(0)
    v = _sphere()
    w = v + rng.normal(scale=1e-3, size=v.shape)
    a, b = deformation(v, w), deformation(10 * v, 10 * w)
    for k in ("chamfer", "hausdorff", "l2"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-12)
        assert getattr(b, f"{k}_m") == pytest.approx(10 * getattr(a, f"{k}_m"), rel=1e-12)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        deformation(np.zeros((4, 3)), np.zeros((5, 3)))
