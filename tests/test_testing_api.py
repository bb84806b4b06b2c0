"""advgrasp_xsim.testing without an engine: records and verdicts, the deviation premises, the cross-engine
property's logic on given measurements, the user strategies, and that hypothesis stays optional."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.backends.deviations import DEVIATIONS
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols.tolerances import lift_gravity
from advgrasp_xsim.testing import explain, strategies
from advgrasp_xsim.testing.cases import Case, MeshCase
from advgrasp_xsim.testing.checks import Record, coupled_min_force
from advgrasp_xsim.testing.crossengine import engines_agreement, engines_tolerance_n

REPO = Path(__file__).resolve().parents[1]
BOX = "builtin:box?size=0.06,0.1,0.06"


def coupled_box_case() -> Case:
    """0.2 kg box across its 30 mm side, 3 mm beside the CoM, mu 0.3, gamma 1 mm: MuJoCo's coupled cone needs
    4.66 N where the analytic model needs 3.46 N (docs/AGREEMENT.md, Finding 5)."""
    return Case("box", (0.076, 0.03, 0.03), 0.2, (0.0, 0.0, 0.0), "two_finger",
                ((0.003, 0.015, 0.0), (0.003, -0.015, 0.0)), ((0.0, -1.0, 0.0), (0.0, 1.0, 0.0)), 0.3, 0.001, "")


def off_centre_case() -> Case:
    """Finding 1's cylinder: CoM 6 mm along the closing axis off the grasp centre; analytic 19.52 N, trials hold
    from 13.6 N."""
    return Case("cylinder", (0.015, 0.08), 1.26, (-0.004, 0.005, -0.009), "two_finger",
                ((0.015, 0.0, -0.009), (-0.015, 0.0, -0.009)), ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)), 0.47, 0.0236, "")


def lift_record(engine: str, value: float | None, status: str = "ok") -> Record:
    return Record("lift", engine, "", True, {"simulated_n": value, "status": status}, "")


def test_verdicts_and_text():
    assert Record("p", "e", "c", True).verdict == "pass"
    assert Record("p", "e", "c", None).verdict == "n/a"
    failing = Record("p", "e", "c", False, {"x": 1.5}, "because")
    assert failing.verdict == "fail" and failing.failed
    with pytest.raises(AssertionError, match="because"):
        failing.assert_holds()
    explained = Record("p", "e", "c", False, {}, "because", explained_by=("mujoco-coupled-cone",))
    assert explained.verdict == "explained" and not explained.failed
    explained.assert_holds()
    assert "explained by mujoco-coupled-cone" in explained.text()
    assert failing.text().startswith("[p in e] FAILS: because\n  case: c\n  numbers: x 1.5")


def test_premises_name_registered_deviations():
    keys = {d.key for d in DEVIATIONS}
    assert {"mujoco-coupled-cone", "off-centre-tilt", *explain.MEASURED_EXCESS} <= keys


def test_coupled_cone_explains_mujoco_only_near_the_coupled_force():
    case = coupled_box_case()
    coupled = coupled_min_force(case, lift_gravity(TrialConfig()))
    f = explain.forces(case)
    assert f.coupled_n == pytest.approx(coupled) and coupled > 1.3 * f.analytic_n
    assert "mujoco-coupled-cone" in explain.explaining("mujoco", case, 4.6)
    assert explain.explaining("pybullet", case, 4.6) == ()
    assert "mujoco-coupled-cone" not in explain.explaining("mujoco", case, f.analytic_n)  # not higher
    assert "mujoco-coupled-cone" not in explain.explaining("mujoco", case, 9.0)  # far beyond the coupled force
    # against the other engines (all lowered alike, e.g. by a tilt): above them by at most the coupling's increase
    assert "mujoco-coupled-cone" in explain.explaining("mujoco", case, 4.0, reference_n=3.0)
    assert explain.explaining("mujoco", case, 3.0, reference_n=4.0) == ()
    assert explain.explaining("mujoco", case, 6.0, reference_n=3.0) == ()


def test_off_centre_tilt_explains_a_lower_force_within_the_moment_free_bound():
    case = off_centre_case()
    f = explain.forces(case)
    assert f.moment_needs_force
    assert "off-centre-tilt" in explain.explaining("pybullet", case, 13.6)
    assert "off-centre-tilt" not in explain.explaining("pybullet", case, 0.5 * f.moment_free_n)
    assert "off-centre-tilt" not in explain.explaining("pybullet", case, 13.6, reference_n=13.0)  # between engines
    rec = explain.explain_lift(Record("lift", "sapien", "", False, {"simulated_n": 13.6}), case)
    assert rec.verdict == "explained"


def test_cross_engine_property_on_given_measurements():
    case = coupled_box_case()
    engines = ["mujoco", "pybullet", "sapien"]

    def run(values, statuses=None):
        statuses = statuses or {}
        recs = {e: lift_record(e, v, statuses.get(e, "ok")) for e, v in zip(engines, values)}
        return engines_agreement(engines, case, recs)

    assert engines_tolerance_n(3.4) == pytest.approx(0.6) and engines_tolerance_n(30.0) == pytest.approx(1.5)
    assert run([3.4, 3.4, 3.6]).verdict == "pass"
    assert run([4.0, 3.4, 3.4]).verdict == "pass"  # a spread of exactly the tolerance (float noise ignored)
    rec = run([4.6, 3.4, 3.4])  # MuJoCo's coupled cone: explained, not passed
    assert rec.verdict == "explained" and rec.explained_by == ("mujoco-coupled-cone",), rec.text()
    assert rec.numbers["outside"] == ["mujoco"]
    rec = run([3.4, 4.6, 3.4])  # PyBullet has no deviation that makes it higher
    assert rec.verdict == "fail", rec.text()
    rec = run([3.4, None, 3.4], {"pybullet": "invalid"})
    assert rec.verdict == "pass" and "left out (invalid): pybullet" in rec.why
    assert run([3.4, None, None], {"pybullet": "invalid", "sapien": "invalid"}).verdict == "n/a"
    rec = run([49.8, 50.0, None], {"sapien": "not_held_at_start"})  # not held at 50 N agrees with 49.8 N
    assert rec.verdict == "pass", rec.text()
    assert run([10.0, 10.2, None], {"sapien": "not_held_at_start"}).verdict == "fail"


def test_mesh_lines_are_executable_two_finger_grasps():
    obj = load_object(BOX)
    lines = strategies.mesh_lines(obj.mesh)
    assert len(lines) > 20
    angles = []
    for g in lines:
        a, b = np.asarray(g.contacts)
        e = np.asarray(g.closing[0])
        assert np.linalg.norm(a - b) <= 0.075 + 1e-9
        assert np.allclose(np.asarray(g.closing[1]), -e) and np.linalg.norm(e) == pytest.approx(1.0)
        assert abs(e[2]) <= math.sin(math.radians(strategies.MAX_TILT_DEG)) + 1e-9
        c = resolve_contacts(obj.mesh, g)
        assert np.allclose(c.points, [a, b], atol=1e-6)
        angles.append(math.degrees(math.acos(np.clip(-c.normals[1] @ e, -1, 1))))
    assert max(angles) <= strategies.ANTIPODAL_DEG + 1e-6
    assert angles == sorted(angles)  # the most antipodal first: what a shrunk example shows
    with pytest.raises(ValueError, match="no grasp line"):
        strategies.grasps_on_mesh(obj, max_width_m=0.01)
    steep = strategies.mesh_lines(obj.mesh, max_tilt_deg=None)
    assert any(abs(g.closing[0][2]) > 0.99 for g in steep)  # the box's vertical lines, left out by default


@settings(max_examples=20, deadline=None)
@given(data=st.data())
def test_user_strategies_stay_in_their_ranges(data):
    cm = data.draw(strategies.contact_models(mu=(0.4, 0.8), gamma_m=(0.002, 0.01)))
    assert 0.4 <= cm.mu <= 0.8 and 0.002 <= cm.gamma <= 0.01
    assert round(cm.mu * 100) == pytest.approx(cm.mu * 100)
    given_grasps = [Grasp(contacts=[(0.03, 0, z), (-0.03, 0, z)], closing=[(-1, 0, 0), (1, 0, 0)]) for z in (0, 0.01)]
    assert data.draw(strategies.from_grasps(given_grasps)) in given_grasps
    case = data.draw(strategies.mesh_cases(BOX, models=strategies.contact_models(mu=(0.6, 0.6)), mass_kg=0.5))
    assert isinstance(case, MeshCase) and case.mu == 0.6 and case.object().mass == pytest.approx(0.5)
    assert hash(case) == hash(MeshCase.make(case.source, case.grasp, case.contact_model, 0.5, None, case.label))
    assert "object builtin:box" in case.describe() and "mu 0.6" in case.describe()


def test_user_strategy_arguments_are_checked():
    with pytest.raises(ValueError):
        strategies.contact_models(mu=(0.8, 0.4))
    with pytest.raises(ValueError):
        strategies.from_grasps([])


def test_this_package_adds_no_integer_constant_hypothesis_could_draw():
    """Hypothesis draws integers from constants (|k| >= 100) in loaded local modules; these modules are loaded by
    the agreement tests, whose strategies draw integers within [-600, 600]: any such constant other than 100
    (already in the pool before the move) would change their derandomised examples."""
    ast_consts = pytest.importorskip("hypothesis.internal.constants_ast")
    paths = sorted((REPO / "advgrasp_xsim" / "testing").glob("*.py")) + [REPO / "advgrasp_xsim/commands/check.py"]
    found = {}
    for p in paths:
        ints = {i for i in ast_consts._constants_from_source(p.read_text(), limit=False).integers
                if 100 <= abs(i) <= 600} - {100}
        if ints:
            found[p.name] = sorted(ints)
    assert not found, found


def test_checks_work_without_hypothesis():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'hypothesis' or name.startswith('hypothesis.'):\n"
        "            raise ImportError('hypothesis blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import advgrasp_xsim.testing.checks, advgrasp_xsim.testing.run, advgrasp_xsim.testing.baseline\n"
        "import advgrasp_xsim.testing.crossengine, advgrasp_xsim.testing.plugin, advgrasp_xsim.cli\n"
        "assert not any(m.split('.')[0] == 'hypothesis' for m in sys.modules)\n"
        "try:\n"
        "    import advgrasp_xsim.testing.strategies\n"
        "except ImportError as err:\n"
        "    print('strategies:', err)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert "strategies: hypothesis blocked" in out.stdout

