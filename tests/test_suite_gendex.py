"""gendex v2: three-finger grasps sampled in the Robotiq 3-Finger's configuration space are force closure, the
parametric hand finds the same first contacts, the articulated hand's placement accepts every one, and they
are mutually diverse; deterministic for a seed."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.backends.grippers import build_gripper
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.suite.candidate import distinct
from advgrasp_xsim.suite.samplers.gendex import PARAMETRIC_AGREEMENT_M, executable, sample_gendex
from advgrasp_xsim.suite.settings import DiversitySettings, GendexSettings

#: wide enough across for fingers 1 and 2 side by side (85 mm apart at the basic shape)
BOX = "builtin:box?size=0.06,0.1,0.06"
SMALL = GendexSettings(samples=120, max_rounds=1, refine_top=2, refine_steps=4, max_placements=4)


@pytest.fixture(scope="module")
def box():
    return load_object(BOX)


@pytest.fixture(scope="module")
def sampled(box, grippers_dir):
    stats: dict[str, int] = {}
    return sample_gendex(box, np.random.default_rng(3), 3, settings=SMALL, stats=stats), stats


def test_every_candidate_is_executable_by_both_hands_and_force_closure(box, sampled):
    cands, stats = sampled
    assert cands, stats
    assert stats["returned"] == len(cands) <= stats["placed"] <= SMALL.max_placements
    for c in cands:
        g = c.grasp
        assert g.gripper == "three_finger"
        assert evaluate_grasp(box, g).gs == pytest.approx(c.score, rel=1e-6) and c.score > 0
        gripper = build_gripper(box, g, "pad")  # the parametric hand: the same first contacts
        first = np.array([f.tip_start_m + gripper.clearance_m * f.closing for f in gripper.fingers])
        assert np.max(np.linalg.norm(first - g.contact_array(), axis=1)) <= PARAMETRIC_AGREEMENT_M
        assert executable(box, g)  # the articulated 3-Finger's placement (IK and coal collision)


def test_candidates_are_mutually_diverse(sampled):
    cands, _ = sampled
    rule = DiversitySettings()
    assert all(distinct(a, b, rule) for i, a in enumerate(cands) for b in cands[i + 1:])


def test_a_grasp_of_the_idealised_120_degree_hand_is_not_executable(box, grippers_dir):
    """What the v1 family sampled: three closing lines 120 degrees apart, which the real hand refuses."""
    from advgrasp_xsim.backends.robotiq.models import robotiq_model
    from advgrasp_xsim.backends.robotiq.placement import place_hand
    from advgrasp_xsim.errors import HandUnreachable
    from advgrasp_xsim.models import Grasp

    angles = np.radians([0.0, 120.0, 240.0])
    dirs = -np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
    contacts = [tuple(-d * 0.03) for d in dirs]
    g = Grasp(gripper="three_finger", contacts=contacts, closing=[tuple(d) for d in dirs], approach=(0.0, 0.0, -1.0))
    assert not executable(box, g)
    with pytest.raises(HandUnreachable, match="degrees of parallel"):
        place_hand(box, g, build_gripper(box, g, "pad"), robotiq_model("three_finger"))


def test_deterministic_for_a_seed(box, sampled, grippers_dir):
    again = sample_gendex(box, np.random.default_rng(3), 3, settings=SMALL)
    assert [c.grasp for c in again] == [c.grasp for c in sampled[0]]


def test_a_v1_suite_file_stays_readable_and_says_what_it_is():
    from pathlib import Path

    from advgrasp_xsim.suite.model import SUITE_VERSION, load_suite, version_note

    v1 = load_suite(Path(__file__).resolve().parents[1] / "suites" / "advgrasp20.json")
    assert v1.version == 1 < SUITE_VERSION
    note = version_note(v1.version)
    assert note is not None and "version 1" in note and "unreachable" in note
    assert version_note(SUITE_VERSION) is None


def test_an_unknown_suite_version_is_a_one_line_error(tmp_path):
    import json
    from pathlib import Path

    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.suite.model import load_suite

    d = json.loads((Path(__file__).resolve().parents[1] / "suites" / "advgrasp20.json").read_text())
    d["version"] = 99
    f = tmp_path / "s.json"
    f.write_text(json.dumps(d))
    with pytest.raises(UserError, match="version 99"):
        load_suite(f)
