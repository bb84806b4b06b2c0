"""The attack objective and its cheap per-proposal evaluation agree with the reference computations."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from advgrasp_xsim.attack.objective import ShapeEvaluator, laplacian_energy, uniform_laplacian
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import from_mesh, load_object

G = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def cylinder():
    return load_object("builtin:cylinder")


def _evaluator(obj, method="advgrasp", **kw):
    return ShapeEvaluator(obj.mesh, default_grasp(obj), obj.mass, ContactModel(), G, method, 1e4, 50.0, **kw)


def _wobble(obj, amp=0.002, seed=0):
    """A smooth deformation of the vertices (3, V): a few low-frequency sines."""
    rng = np.random.default_rng(seed)
    v = np.asarray(obj.mesh.vertices)
    k = rng.normal(size=(3, 3)) * 40.0
    return np.ascontiguousarray((v + amp * np.sin(v @ k)).T)


def test_laplacian_energy_matches_its_definition(cylinder):
    xt = _wobble(cylinder)
    v = xt.T
    nbrs = cylinder.mesh.vertex_neighbors
    ref = sum(float(np.sum((v[n].mean(axis=0) - v[i]) ** 2)) for i, n in enumerate(nbrs))
    lap = uniform_laplacian(len(v), cylinder.mesh.edges_unique)
    assert laplacian_energy(lap, xt) == pytest.approx(ref, rel=1e-12)


def test_mass_properties_match_trimesh(cylinder):
    ev = _evaluator(cylinder)
    xt = _wobble(cylinder, amp=0.004)
    vol, com, _ = ev.mass_properties(xt)
    m = trimesh.Trimesh(xt.T, cylinder.mesh.faces, process=False)
    assert vol == pytest.approx(m.volume, rel=1e-12)
    assert np.allclose(com, m.center_mass, atol=1e-14)


def test_evaluation_matches_the_metrics_on_the_deformed_object(cylinder):
    ev = _evaluator(cylinder)
    xt = _wobble(cylinder)
    e = ev.evaluate(xt, full=True)
    assert not isinstance(e, str)
    deformed = from_mesh(trimesh.Trimesh(xt.T, cylinder.mesh.faces, process=False), mass=cylinder.mass,
                         validate=False)
    m = evaluate_grasp(deformed, default_grasp(cylinder))
    assert e.lc == pytest.approx(m.lc, rel=1e-6)
    assert e.gs == pytest.approx(m.gs, rel=1e-9)
    assert np.allclose(e.contacts.points, m.contacts, atol=1e-12)
    lap = laplacian_energy(ev.laplacian, xt)
    assert e.objective == pytest.approx(m.lc + 1e4 * m.gs + 50.0 * lap, rel=1e-6)


@pytest.mark.parametrize("method", ["alc", "ags", "advgrasp"])
def test_objective_terms_per_method(cylinder, method):
    ev = _evaluator(cylinder, method)
    e = ev.evaluate(np.ascontiguousarray(cylinder.mesh.vertices.T), full=True)
    lap = 50.0 * e.lap
    expected = {"alc": e.lc + lap, "ags": 1e4 * e.gs + lap, "advgrasp": e.lc + 1e4 * e.gs + lap}[method]
    assert e.objective == pytest.approx(expected, rel=1e-12)


def test_candidate_faces_give_the_full_mesh_contacts_as_the_shape_moves(cylinder):
    ev = _evaluator(cylinder)
    grasp = default_grasp(cylinder)
    rng = np.random.default_rng(1)
    xt = np.ascontiguousarray(cylinder.mesh.vertices.T).copy()
    for step in range(40):  # a random walk large enough to force several rebuilds of the candidate set
        xt = xt + _wobble(cylinder, amp=5e-4, seed=step) - np.ascontiguousarray(cylinder.mesh.vertices.T)
        xt += rng.normal(scale=2e-4, size=(3, 1))
        c = ev.contacts(xt)
        ref = resolve_contacts(trimesh.Trimesh(xt.T, cylinder.mesh.faces, process=False), grasp)
        assert np.allclose(c.points, ref.points, atol=1e-12)
        assert np.array_equal(c.faces, ref.faces)
    assert ev.rebuilds > 1


def test_invalid_shapes_are_rejected_with_a_reason(cylinder):
    ev = _evaluator(cylinder, max_displacement_m=0.003)
    v = np.ascontiguousarray(cylinder.mesh.vertices.T)
    far = v + np.array([[0.5], [0.5], [0.0]])  # moved off the closing lines, budget off
    assert _evaluator(cylinder).evaluate(far) == "miss"
    assert ev.evaluate(v + 0.004) == "budget"
    folded = v.copy()
    i = int(np.argmax(v[0]))
    folded[:, i] = -0.5 * v[:, i]  # a vertex pushed through the body: its faces flip
    assert _evaluator(cylinder).evaluate(folded) == "flip"
    inverted = v.copy()
    inverted[0] *= -1  # mirror image: every face reversed, negative volume
    assert _evaluator(cylinder).evaluate(inverted) == "volume"
