"""The paper scan and the fast bracket-and-bisect agree on every monotone response."""

from __future__ import annotations

from hypothesis import given, settings, strategies as st

from advgrasp_xsim.protocols.sweep import fast_search, grid_last, grid_value, paper_scan


def _threshold(k_star: int):
    calls = []

    def test(k: int) -> str:
        calls.append(k)
        return "held" if k <= k_star else "slipped"

    return test, calls


@settings(max_examples=300, deadline=None)
@given(last=st.integers(0, 600), k_star=st.integers(-1, 700), guess=st.one_of(st.none(), st.integers(-5, 700)))
def test_fast_equals_paper_on_monotone_responses(last, k_star, guess):
    t1, _ = _threshold(k_star)
    t2, calls = _threshold(k_star)
    paper = paper_scan(t1, last)
    fast = fast_search(t2, last, guess)
    assert (paper.index, paper.capped) == (fast.index, fast.capped)
    assert len(set(calls)) <= 2 * (last + 1).bit_length() + 3  # logarithmic


def test_paper_scan_stops_at_first_slip_and_reports_start_failure():
    t, calls = _threshold(4)
    out = paper_scan(t, 100)
    assert out.index == 4 and calls == [0, 1, 2, 3, 4, 5] and out.held_at_start
    t, _ = _threshold(-1)
    out = paper_scan(t, 100)
    assert out.index == -1 and out.held_at_start is False


def test_capped_when_the_limit_holds():
    t, _ = _threshold(10_000)
    assert paper_scan(t, 20).capped and fast_search(t, 20).capped


def test_invalid_stops_both_searches():
    def test(k: int) -> str:
        return "invalid" if k == 3 else ("held" if k < 7 else "slipped")

    for out in (paper_scan(test, 50), fast_search(test, 50, guess=3)):
        assert out.index is None and out.invalid_at == 3


def test_grid_values_do_not_drift():
    assert grid_value(50.0, -0.2, 1) == 49.8 and grid_value(50.0, -0.2, 249) == 0.2
    assert grid_last(0.0, 0.2, 50.0 - 0.2) == 249
    assert grid_last(1.0, 0.1, 50.0) == 490 and grid_value(1.0, 0.1, 490) == 50.0
