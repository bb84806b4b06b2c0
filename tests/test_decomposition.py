"""Convex decomposition: convex meshes need none; non-convex ones are decomposed once and cached by hash."""

from __future__ import annotations

import time

import numpy as np
import pytest

from advgrasp_xsim.backends import decomposition
from advgrasp_xsim.objects import load_object


def test_convex_mesh_is_its_own_piece(tmp_path, monkeypatch):
    monkeypatch.setenv("ADVGRASP_CACHE", str(tmp_path))
    p = decomposition.convex_pieces(load_object("builtin:box"))
    assert p.method == "convex" and len(p.hulls) == 1 and p.cache_file is None
    assert not (tmp_path / "coacd").exists()


def test_nonconvex_mesh_is_decomposed_once_and_cached(tmp_path, monkeypatch):
    pytest.importorskip("coacd")
    monkeypatch.setenv("ADVGRASP_CACHE", str(tmp_path))
    obj = load_object("builtin:banana")
    com, inertia = obj.com.copy(), obj.inertia.copy()
    p1 = decomposition.convex_pieces(obj)
    assert p1.method == "coacd" and len(p1.hulls) > 1
    assert p1.cache_file and p1.cache_file.startswith(str(tmp_path)) and obj.mesh_hash in p1.cache_file
    calls = []
    monkeypatch.setattr(decomposition, "_run_coacd", lambda *a: calls.append(a) or [])
    t = time.perf_counter()
    p2 = decomposition.convex_pieces(obj)
    assert not calls and time.perf_counter() - t < 0.5  # from the cache, no decomposition
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(p1.hulls, p2.hulls))
    assert np.array_equal(obj.com, com) and np.array_equal(obj.inertia, inertia)  # mass from the mesh, untouched


def test_corrupt_cache_is_recomputed(tmp_path, monkeypatch):
    monkeypatch.setenv("ADVGRASP_CACHE", str(tmp_path))
    obj = load_object("builtin:banana")
    name = f"{obj.mesh_hash}_t{decomposition.COACD_THRESHOLD:g}_s{decomposition.COACD_SEED}.npz"
    path = decomposition.cache_dir() / name
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not an npz")
    fake = [decomposition._hull(obj.mesh.vertices[:50]), decomposition._hull(obj.mesh.vertices[-50:])]
    calls = []
    monkeypatch.setattr(decomposition, "_run_coacd", lambda *a: calls.append(a) or fake)
    p = decomposition.convex_pieces(obj)
    assert len(calls) == 1 and len(p.hulls) == 2  # decomposed again instead of failing
    assert decomposition._load(path) is not None  # and the cache repaired
