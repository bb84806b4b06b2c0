"""Simulated annealing: seeded determinism, monotone best value, and each variant lowering its target."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from advgrasp_xsim.attack.annealing import n_steps, patches
from advgrasp_xsim.attack.cage import box_cage
from advgrasp_xsim.attack.run import AttackParams, run_attack
from advgrasp_xsim.attack.validity import self_intersects
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.objects import load_object

#: Short schedules for tests (about 80 proposals per cycle); the full schedule is the benchmark's.
SHORT = {"alpha": 0.8, "cycles": 3}


@pytest.fixture(scope="module")
def box():
    return load_object("builtin:box")


def test_paper_schedule_has_about_900_steps_per_cycle():
    assert n_steps(1000.0, 1e-5, 0.98) == math.ceil(math.log(1e-8) / math.log(0.98)) == 912
    assert AttackParams().steps_per_cycle() * AttackParams().cycles == 4560


def test_patches_are_grid_neighbourhoods_inside_the_active_set():
    cage = box_cage(np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]), 0.02, 0.002)
    active = np.arange(0, cage.n_points, 2)
    for i, p in enumerate(patches(cage.adjacency(), active, 1)):
        assert i in p
        d = np.linalg.norm(cage.vertices[active[p]] - cage.vertices[active[i]], axis=1)
        assert np.all(d <= 0.02 * np.sqrt(2) + 1e-12)


def test_same_seed_same_result_other_seed_other_result(box):
    g = default_grasp(box)
    p = AttackParams(method="advgrasp", seed=7, alpha=0.8, cycles=2)
    r1, m1 = run_attack(box, g, p)
    r2, m2 = run_attack(box, g, p)
    assert np.array_equal(m1.vertices, m2.vertices)
    timing = {"mvc_seconds", "anneal_seconds"}
    assert r1.objective_after == r2.objective_after
    assert [c.model_dump(exclude=timing) for c in r1.cycles] == [c.model_dump(exclude=timing) for c in r2.cycles]
    assert [c.best_trace for c in r1.cycles] == [c.best_trace for c in r2.cycles]
    r3, m3 = run_attack(box, g, p.model_copy(update={"seed": 8}))
    assert not np.array_equal(m1.vertices, m3.vertices)


def test_best_objective_never_increases(box):
    r, _ = run_attack(box, default_grasp(box), AttackParams(method="advgrasp", seed=1, **SHORT))
    trace = np.concatenate([[r.objective_before]] + [c.best_trace for c in r.cycles])
    assert len(trace) == 1 + r.evaluations
    assert np.all(np.diff(trace) <= 0.0)
    assert r.objective_after == pytest.approx(trace[-1], rel=1e-12)


@pytest.mark.parametrize("source", ["builtin:box", "builtin:cylinder", "builtin:sphere"])
def test_alc_lowers_lift_capability(source):
    obj = load_object(source)
    r, _ = run_attack(obj, default_grasp(obj), AttackParams(method="alc", seed=0, **SHORT))
    assert r.lc_after < r.lc_before
    assert r.objective_after < r.objective_before
    assert r.watertight and not r.self_intersecting


@pytest.mark.parametrize("source", ["builtin:box", "builtin:cylinder", "builtin:sphere"])
def test_ags_lowers_grasp_stability(source):
    obj = load_object(source)
    r, _ = run_attack(obj, default_grasp(obj), AttackParams(method="ags", seed=0, **SHORT))
    assert r.gs_after < r.gs_before
    assert r.watertight and not r.self_intersecting


@pytest.mark.parametrize("source", ["builtin:box", "builtin:capsule"])
def test_advgrasp_lowers_the_combined_objective_within_the_budget(source):
    obj = load_object(source)
    p = AttackParams(method="advgrasp", seed=0, **SHORT)
    r, adv = run_attack(obj, default_grasp(obj), p)
    assert r.objective_after < r.objective_before
    assert r.deformation.max_displacement_m <= p.max_displacement * r.deformation.bbox_diagonal_m + 1e-12
    assert r.watertight and not r.self_intersecting
    assert np.array_equal(adv.faces, obj.mesh.faces)  # same topology: vertices moved only


def test_self_intersection_check_sees_a_fold():
    m = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    assert not self_intersects(m.vertices, m.faces)
    v = m.vertices.copy()
    v[0] = -1.5 * v[0]  # pulled through the far side of the sphere
    assert self_intersects(v, m.faces)


@pytest.mark.scanned
def test_a_scan_that_already_self_intersects_is_attacked_without_new_intersections(objects_dir):
    obj = load_object("objects:potted_meat_can", objects_dir)  # the scan has 16 intersecting face pairs
    r, _ = run_attack(obj, default_grasp(obj), AttackParams(method="ags", seed=0, **SHORT))
    assert r.self_intersecting_before and r.new_self_intersections == 0
    assert r.gs_after < r.gs_before


def test_a_would_be_best_that_fails_the_costly_check_is_rejected(box):
    """The self-intersection hook: with a check that always fails nothing can become the best."""
    from advgrasp_xsim.attack.annealing import anneal
    from advgrasp_xsim.attack.cage import mean_value_total
    from advgrasp_xsim.attack.mvc import mean_value_coordinates
    from advgrasp_xsim.attack.objective import ShapeEvaluator
    from advgrasp_xsim.models import ContactModel

    ev = ShapeEvaluator(box.mesh, default_grasp(box), box.mass, ContactModel(), np.array([0, 0, -9.81]), "ags",
                        1e4, 50.0)
    xt = np.ascontiguousarray(box.mesh.vertices.T)
    start = ev.evaluate(xt)
    cage = box_cage(box.mesh.vertices, 0.02, 0.002)
    cols = np.arange(cage.n_points)
    w = mean_value_coordinates(box.mesh.vertices, cage.vertices, cage.faces, columns=cols,
                               totals=mean_value_total(box.mesh.vertices, cage.lo, cage.hi), transposed=True)
    kw = dict(epsilon=0.001, t0=1.0, t_min=1e-3, alpha=0.9, rng=np.random.default_rng(0))
    free = anneal(ev, xt, start, w, patches(cage.adjacency(), cols, 1), **kw)
    assert free.improved > 0 and free.best.objective < start.objective
    kw["rng"] = np.random.default_rng(0)
    blocked = anneal(ev, xt, start, w, patches(cage.adjacency(), cols, 1), best_check=lambda _: False, **kw)
    assert blocked.improved == 0 and blocked.rejected_invalid["intersect"] > 0
    assert blocked.best.objective == start.objective and np.array_equal(blocked.best_xt, xt)
