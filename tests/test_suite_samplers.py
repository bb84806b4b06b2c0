"""The grasp-family samplers and the coal collision proxy on built-in solids, where the answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.suite.candidate import Candidate, diverse_accepted
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.samplers import graspnet_score, sample_dexnet, sample_graspnet
from advgrasp_xsim.suite.samplers.dexnet import antipodal_axes
from advgrasp_xsim.suite.samplers.geometry import MeshCache
from advgrasp_xsim.suite.settings import DexnetSettings, DiversitySettings, GraspnetSettings

BOX = "builtin:box?size=0.05,0.07,0.06"


@pytest.fixture(scope="module")
def box():
    return load_object(BOX)


def _face_axis(normal: np.ndarray) -> int:
    """Index of the box face a normal belongs to (the normal must be axis-aligned)."""
    k = int(np.argmax(np.abs(normal)))
    assert abs(normal[k]) == pytest.approx(1.0, abs=1e-9), f"normal {normal} is not a face normal"
    return k


def test_antipodal_sampler_on_a_box_finds_face_to_face_pairs_only(box):
    mc = MeshCache(box)
    a, b, na, nb, axes, width = antipodal_axes(mc, np.random.default_rng(3), DexnetSettings(surface_points=200))
    assert len(a) > 50
    for i in range(len(a)):
        ka, kb = _face_axis(na[i]), _face_axis(nb[i])
        assert ka == kb and na[i][ka] == pytest.approx(-nb[i][kb])  # opposite faces of the same pair
        assert width[i] <= 0.085
    # the full sampler's grasps, resolved as the metrics resolve them, are face-to-face too
    cands = sample_dexnet(box, np.random.default_rng(3), 40, check_collision=False)
    assert cands and all(c.score_name == "robust_epsilon" and c.score > 0 for c in cands)
    for c in cands:
        con = resolve_contacts(box.mesh, c.grasp)
        assert con.normals[0] @ con.normals[1] == pytest.approx(-1.0, abs=1e-9)
        _face_axis(con.normals[0])
    assert [c.sort_key for c in cands] == sorted(c.sort_key for c in cands)


@pytest.mark.parametrize("tan_theta, label", [(0.35, 0.4), (0.05, 0.1), (0.72, 0.8)])
def test_graspnet_score_of_a_face_centre_grasp_is_the_hand_computed_friction_threshold(box, tan_theta, label):
    # Jaw line through the box centre, tilted by theta from the x face normal within the xy plane: both contacts
    # sit near the x-face centres, and the line lies inside both friction cones iff mu > tan(theta).
    d = np.array([1.0, tan_theta, 0.0]) / np.hypot(1.0, tan_theta)
    g = Grasp(gripper="two_finger", contacts=[tuple(-0.025 * d), tuple(0.025 * d)], closing=[tuple(d), tuple(-d)],
              approach=(0.0, 0.0, -1.0))
    assert graspnet_score(box, g) == pytest.approx(label)
    # the toolkit's force-closure metric agrees on either side of the threshold (cone edge along the tilt)
    below, above = tan_theta - 0.02, tan_theta + 0.02
    assert evaluate_grasp(box, g, ContactModel(mu=above)).force_closure
    assert not evaluate_grasp(box, g, ContactModel(mu=below)).force_closure


def test_graspnet_candidates_are_labelled_and_force_closure(box):  # gendex: tests/test_suite_gendex.py
    gn = sample_graspnet(box, np.random.default_rng(1), 30, settings=GraspnetSettings(max_candidates=600))
    assert gn and all(c.score in GraspnetSettings().mu_grid and not c.higher_is_better for c in gn)
    assert [c.score for c in gn] == sorted(c.score for c in gn)
    for c in gn:
        assert graspnet_score(box, c.grasp) == pytest.approx(c.score)
        assert evaluate_grasp(box, c.grasp).force_closure and c.width_m <= 0.085


def test_samplers_are_deterministic_for_a_seed(box):
    s = GraspnetSettings(max_candidates=300)
    one = sample_graspnet(box, np.random.default_rng(7), 10, settings=s)
    two = sample_graspnet(box, np.random.default_rng(7), 10, settings=s)
    other = sample_graspnet(box, np.random.default_rng(8), 10, settings=s)
    assert [c.grasp for c in one] == [c.grasp for c in two]
    assert [c.grasp for c in one] != [c.grasp for c in other]


def test_a_grasp_whose_palm_passes_through_the_object_is_rejected():
    tall = load_object("builtin:box?size=0.04,0.04,0.2")
    chk = CollisionChecker(tall)
    x = np.array([1.0, 0.0, 0.0])

    def top_down(z: float) -> Grasp:
        return Grasp(gripper="two_finger", contacts=[(-0.02, 0, z), (0.02, 0, z)], closing=[tuple(x), tuple(-x)],
                     approach=(0.0, 0.0, -1.0))

    assert chk.free(top_down(0.085))  # pads around the top, palm above it
    parts = chk.colliding_parts(top_down(-0.05))  # same jaw low on the box: the palm would be inside it
    assert "palm" in parts and not any("pad" in p for p in parts)
    # a pad wholly inside the object is seen too (containment, not only surface contact)
    big = load_object("builtin:box?size=0.12,0.12,0.12&edge=0.03")
    inside = Grasp(gripper="two_finger", contacts=[(-0.01, 0, 0), (0.01, 0, 0)], closing=[tuple(x), tuple(-x)],
                   approach=(0.0, 0.0, -1.0))
    assert not CollisionChecker(big).free(inside)
    # and no sampler returns a colliding grasp on the tall box
    for c in sample_dexnet(tall, np.random.default_rng(0), 20, checker=chk):
        assert chk.free(c.grasp)


def test_diverse_selection_skips_near_duplicates_and_stops_at_the_wanted_count(box):
    x = np.array([1.0, 0.0, 0.0])

    def cand(z: float, score: float) -> Candidate:
        g = Grasp(gripper="two_finger", contacts=[(-0.025, 0, z), (0.025, 0, z)], closing=[tuple(x), tuple(-x)])
        return Candidate(grasp=g, score=score, score_name="s", width_m=0.05, gs=score, force_closure=True)

    cands = [cand(0.0, 0.9), cand(0.005, 0.8), cand(0.02, 0.7), cand(-0.02, 0.6), cand(0.025, 0.5)]
    tried = list(diverse_accepted(cands, lambda c: c.score != 0.7, 2, DiversitySettings(), max_attempts=10))
    # 0.8 is 5 mm from 0.9 (skipped); 0.7 tried and rejected; 0.6 accepted -> two kept, 0.5 never tried
    assert [(c.score, ok) for c, ok in tried] == [(0.9, True), (0.7, False), (0.6, True)]
