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
