"""Conformance of every engine to the trial and the protocols (the same tests for PyBullet, MuJoCo, SAPIEN).

The checks themselves are the package's (`advgrasp_xsim.backends.conformance`, which `check_backend` runs on
any new engine); here each runs on every installed engine. Reference case: a 1 kg box 0.06 x 0.10 x 0.06 m
held across its 6 cm side with point fingertips, mu 0.6, gamma 0.3 m.
"""

from __future__ import annotations

import pytest

from advgrasp_xsim.backends import conformance as c
from advgrasp_xsim.backends.registry import backend_class

pytestmark = pytest.mark.engine


def test_mingf_on_axis_within_10_percent_of_analytic(engine):
    c.mingf_on_axis_within_10_percent_of_analytic(backend_class(engine))


def test_mingf_paper_and_fast_agree(engine):
    c.mingf_paper_and_fast_agree(backend_class(engine))


def test_mingf_rises_with_com_offset_along_the_axis(engine):
    c.mingf_rises_with_com_offset_along_the_axis(backend_class(engine))


def test_maxlm_within_10_percent_and_paper_agrees(engine):
    c.maxlm_within_10_percent_and_paper_agrees(backend_class(engine))


@pytest.mark.parametrize("direction", c.DIRECTIONS)
def test_small_disturbance_holds_and_large_one_slips(engine, direction):
    c.small_disturbance_holds_and_large_one_slips(backend_class(engine), direction)


def test_snapshot_restore_reproduces_a_trial_exactly(engine):
    c.snapshot_restore_reproduces_a_trial_exactly(backend_class(engine))


def test_deterministic_across_backends(engine):
    c.deterministic_across_backends(backend_class(engine))


def test_non_finite_simulation_is_invalid_not_a_slip(engine):
    c.non_finite_simulation_is_invalid_not_a_slip(backend_class(engine))


def test_invalid_trial_stops_a_protocol_with_its_reason(engine):
    c.invalid_trial_stops_a_protocol_with_its_reason(backend_class(engine))


def test_object_dropped_is_a_slip_and_ends_early(engine):
    c.object_dropped_is_a_slip_and_ends_early(backend_class(engine))


def test_maxed_paper_and_fast_agree_on_a_small_case(engine):
    c.maxed_paper_and_fast_agree_on_a_small_case(backend_class(engine))


def test_three_finger_and_pads_run(engine):
    c.three_finger_and_pads_run(backend_class(engine))


def test_result_records_engine_and_settings(engine):
    c.result_records_engine_and_settings(backend_class(engine))


@pytest.mark.parametrize("mu, grip_n, min_closing_n", c.LATE_FINGER_CASES)
def test_three_fingers_all_touch_when_one_arrives_late(engine, mu, grip_n, min_closing_n):
    c.three_fingers_all_touch_when_one_arrives_late(backend_class(engine), mu, grip_n, min_closing_n)


def test_check_backend_runs_every_check_and_reports_a_broken_claim(engine, monkeypatch):
    """The one-call form a new engine uses: every check passes here; a backend that breaks a claim fails it."""
    cls = backend_class(engine)
    outcomes = c.check_backend(cls, only=["object_dropped_is_a_slip_and_ends_early",
                                          "small_disturbance_holds_and_large_one_slips"])
    assert [(o.check, o.passed) for o in outcomes] == ([("small_disturbance_holds_and_large_one_slips", True)] * 4
                                                       + [("object_dropped_is_a_slip_and_ends_early", True)])

    class NeverReleases(cls):  # type: ignore[misc, valid-type]
        @property
        def released(self) -> bool:
            return False

    broken = c.check_backend(NeverReleases, only=["object_dropped_is_a_slip_and_ends_early"])
    assert len(broken) == 1 and not broken[0].passed and broken[0].message
    with pytest.raises(ValueError, match="unknown conformance checks"):
        c.check_backend(cls, only=["no_such_check"])
