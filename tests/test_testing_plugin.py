"""The pytest plugin, run as a user would (pytester, in a subprocess): a ten-line property test file that passes,
one that fails with hypothesis' shrunk counterexample and the readable record, the option and the marker."""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path

import pytest

from advgrasp_xsim.backends.registry import is_installed

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[1]
PLUGIN = ["-p", "advgrasp_xsim.testing.plugin", "-p", "no:cacheprovider"]
needs_pybullet = pytest.mark.skipif(not is_installed("pybullet"), reason="needs pybullet installed")

USER_TEST = '''
import pytest
from hypothesis import assume, given, settings
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.testing import checks, strategies as xst

MY_GRASPS = [Grasp(contacts=[a, b], closing=[d, tuple(-x for x in d)]) for a, b, d in {grasps}]
CASES = xst.mesh_cases("builtin:box?size=0.06,0.1,0.06", grasps=xst.from_grasps(MY_GRASPS),
                       models=xst.contact_models(mu=(0.5, 0.6), gamma_m=(0.3, 0.3)))

@pytest.mark.xsim_slow
@settings(max_examples=4, deadline=None, database=None)
@given(case=CASES)
def test_my_grasps(xsim_engine, case):
    rec = checks.lift_agreement(xsim_engine, case)
    assume(rec.ok is not None)
    rec.assert_holds()
'''
#: Horizontal lines across the box, through its CoM and 10 mm above: lift agreement holds.
ACROSS = [((0.03, 0, 0), (-0.03, 0, 0), (-1, 0, 0)), ((0.03, 0, 0.01), (-0.03, 0, 0.01), (-1, 0, 0))]
#: Vertical lines (top and bottom finger): the hand's rigidity, not the squeeze, carries the weight, and the trial
#: holds from about half the analytic force: lift agreement fails (docs/TESTING.md).
VERTICAL = [((0, 0, 0.03), (0, 0, -0.03), (0, 0, -1)), ((0, 0.02, 0.03), (0, 0.02, -0.03), (0, 0, -1))]


@pytest.mark.engine
@needs_pybullet
def test_a_users_property_test_passes(pytester):
    pytester.makepyfile(test_user=USER_TEST.format(grasps=ACROSS))
    result = pytester.runpytest_subprocess(*PLUGIN, "--xsim-engines", "pybullet", "-v")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*test_my_grasps?pybullet? PASSED*"])


@pytest.mark.engine
@needs_pybullet
def test_a_failing_property_prints_the_shrunk_counterexample(pytester):
    pytester.makepyfile(test_user=USER_TEST.format(grasps=VERTICAL))
    # hypothesis' explain phase (which varies the failing example to say which parts matter) costs this test
    # most of its time (59 s against 20 s measured); a user's profile may keep it
    pytester.makeconftest("from hypothesis import Phase, settings\n"
                          "settings.register_profile('no-explain', phases=[Phase.generate, Phase.shrink])\n")
    result = pytester.runpytest_subprocess(*PLUGIN, "--xsim-engines", "pybullet", "--hypothesis-profile",
                                           "no-explain")
    result.assert_outcomes(failed=1)
    out = result.stdout.str()
    # only this project's own wording: hypothesis words its report differently from one release to the next
    assert "[lift in pybullet] FAILS: simulated MinGF" in out
    # shrunk: the first grasp of the list and the lowest mu of the range
    assert "through (0, 0, 30), (0, 0, -30) mm closing (0, 0, -1), (0, 0, 1); mu 0.5, gamma 300 mm" in out


def test_option_marker_and_no_engine(pytester):
    pytester.makepyfile(test_user="def test_engine(xsim_engine):\n    assert xsim_engine\n")
    result = pytester.runpytest_subprocess(*PLUGIN, "--xsim-engines", "bullet3")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*--xsim-engines: unknown engine 'bullet3'*"])
    result = pytester.runpytest_subprocess(*PLUGIN, "--markers")
    result.stdout.fnmatch_lines(["@pytest.mark.xsim_slow: a slow physics-engine test*"])
    # with no engine installed the test is skipped, saying what to install
    pytester.makeconftest("import advgrasp_xsim.testing.engines as e\ne.installed_engines = lambda: []\n")
    result = pytester.runpytest_subprocess(*PLUGIN, "-rs")
    result.assert_outcomes(skipped=1)
    assert "no physics engine installed: pip install 'advgrasp-xsim[engines]'" in result.stdout.str()


def test_pytest11_entry_point_is_declared():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["entry-points"]["pytest11"] == {"advgrasp_xsim.testing.plugin": "advgrasp_xsim.testing.plugin"}
    found = [e for e in importlib.metadata.entry_points(group="pytest11") if e.value == "advgrasp_xsim.testing.plugin"]
    if not found:
        pytest.skip("the installed advgrasp-xsim metadata predates the pytest11 entry point (reinstall to activate)")
    assert found[0].load().__name__ == "advgrasp_xsim.testing.plugin"
