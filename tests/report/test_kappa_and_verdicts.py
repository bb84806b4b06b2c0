"""Fleiss' kappa against hand-computed examples, and the verdict rule's noise band."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.reports.benchmark.kappa import fleiss_kappa, fleiss_kappa_counts
from advgrasp_xsim.reports.benchmark.verdicts import Verdict, classify, compare, display_value
from .fixture_store import measurement, grasp_ref


def test_kappa_hand_computed_two_categories() -> None:
    # 3 subjects x 3 raters; counts (a, b): (3,0) (0,3) (2,1).
    # P_i = 1, 1, (4+1-3)/6 = 1/3 -> P = 7/9; p = (5/9, 4/9) -> Pe = 41/81; kappa = (63-41)/(81-41) = 0.55
    assert fleiss_kappa_counts(np.array([[3, 0], [0, 3], [2, 1]])) == pytest.approx(0.55)
    assert fleiss_kappa([["a", "a", "a"], ["b", "b", "b"], ["a", "a", "b"]]) == pytest.approx(0.55)


def test_kappa_hand_computed_four_categories() -> None:
    # The fixture's AdvGrasp MinGF verdicts: (S,S,S) (E,E,I) (N,N,N).
    # P_i = 1, 1/3, 1 -> P = 7/9; p = (3, 2, 1, 3)/9 -> Pe = 23/81; kappa = (63-23)/(81-23) = 40/58
    ratings = [["S", "S", "S"], ["E", "E", "I"], ["N", "N", "N"]]
    assert fleiss_kappa(ratings) == pytest.approx(40 / 58)


def test_kappa_limits() -> None:
    assert fleiss_kappa([["a", "a"], ["b", "b"]]) == pytest.approx(1.0)  # perfect agreement
    assert fleiss_kappa([["a", "b"], ["b", "a"]]) == pytest.approx(-1.0)  # systematic disagreement of two raters
    assert fleiss_kappa([["a", "a", "a"], ["a", "a", "a"]]) is None  # one category: chance agreement is 1
    assert fleiss_kappa([]) is None
    assert fleiss_kappa([["a"], ["b"]]) is None  # a single rater
    with pytest.raises(ValueError):
        fleiss_kappa_counts(np.array([[2, 0], [1, 0]]))


def test_verdict_band_is_two_protocol_steps() -> None:
    assert classify("mingf", +0.41, 0.4) is Verdict.SUCCEEDED
    assert classify("mingf", +0.40, 0.4) is Verdict.NO_EFFECT
    assert classify("mingf", -0.5, 0.4) is Verdict.EASIER
    assert classify("maxlm", -0.3, 0.2) is Verdict.SUCCEEDED  # less load lifted: harder
    assert classify("maxed", +3.0, 2.0) is Verdict.EASIER
    assert classify("maxed", None, 2.0) is Verdict.MISSING
    ref = grasp_ref("dexnet", 1, "two_finger")
    a = measurement(ref, "origin", "pybullet", "mingf", 10.0)
    b = measurement(ref, "alc", "pybullet", "mingf", 10.5)
    c = compare("mingf", "pybullet", a, b)
    assert c.band == pytest.approx(0.4) and c.change == pytest.approx(0.5) and c.verdict is Verdict.SUCCEEDED
    bad = measurement(ref, "alc", "pybullet", "mingf", "invalid")
    assert compare("mingf", "pybullet", a, bad).verdict is Verdict.INVALID
    assert compare("mingf", "pybullet", a, None).verdict is Verdict.MISSING
    capped = measurement(ref, "alc", "pybullet", "mingf", None, bound=">", bound_value=50.0)
    c = compare("mingf", "pybullet", a, capped)
    assert c.bounded and c.change == pytest.approx(40.0) and c.verdict is Verdict.SUCCEEDED
    assert display_value(capped) == ">50.00" and display_value(bad) == "invalid" and display_value(None) == "—"


def test_cohen_kappa_by_hand():
    from advgrasp_xsim.reports.benchmark.kappa import cohen_kappa

    # 10 subjects: 4 yes/yes, 1 yes/no, 2 no/yes, 3 no/no: p_o 0.7, p_e 0.5 * 0.6 + 0.5 * 0.4 = 0.5 -> 0.4
    a = ["y"] * 5 + ["n"] * 5
    b = ["y"] * 4 + ["n"] + ["y"] * 2 + ["n"] * 3
    assert cohen_kappa(a, b) == pytest.approx(0.4)
    assert cohen_kappa(a, a) == pytest.approx(1.0)
    assert cohen_kappa(["y", "y"], ["y", "y"]) is None and cohen_kappa([], []) is None
    with pytest.raises(ValueError):
        cohen_kappa(["y"], [])


def test_wilson_interval_matches_the_score_formula():
    from advgrasp_xsim.reports.benchmark.confidence import wilson

    z = 1.959963984540054
    for k, n in ((6, 11), (0, 5), (11, 11), (1, 3)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        r = wilson(k, n)
        assert (r.low, r.high) == pytest.approx((centre - half, centre + half), abs=1e-9)
    assert wilson(0, 0).text() == "—" and wilson(6, 11).text() == "6/11 (55 %, CI 28-79 %)"


def test_bootstrap_interval_is_seeded_and_decides_only_beyond_zero():
    from advgrasp_xsim.reports.benchmark.confidence import bootstrap_mean, change_sentence

    up = bootstrap_mean([1.0, 2.0, 1.5, 3.0, 2.5, 0.8])
    assert up == bootstrap_mean([1.0, 2.0, 1.5, 3.0, 2.5, 0.8])  # the same store gives the same report
    assert 0 < up.low < up.mean < up.high and up.resolved == 1
    assert change_sentence(up, +1, "MinGF", "mujoco") == "raised MinGF in mujoco"
    assert change_sentence(up, -1, "MaxLM", "mujoco") == "raised MaxLM in mujoco (the grasp got easier)"
    mixed = bootstrap_mean([0.4, -0.2, 0.0, 0.6, -0.4])
    assert mixed.low < 0 < mixed.high and mixed.resolved == 0
    assert change_sentence(mixed, +1, "MinGF", "sapien") == "not resolved in sapien with 5 grasps"
    one = bootstrap_mean([5.0])
    assert one.low is None and change_sentence(one, +1, "MinGF", "e") == "not resolved in e with 1 grasp"
    assert bootstrap_mean([]).mean is None
