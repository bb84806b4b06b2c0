"""`--gripper-model robotiq` through the commands: trial, xsim, and the suite's lift filter; its user errors."""

from __future__ import annotations

import json

import pytest

from advgrasp_xsim.backends.robotiq.placement import PADS_ONLY_BOX
from advgrasp_xsim.cli import run

pytestmark = pytest.mark.engine
pytest.importorskip("pybullet")

PAD_BOX = PADS_ONLY_BOX["two_finger"]  # the conformance box, 5 cm tall: only the pads touch it


def test_trial_with_the_robotiq_hand_records_it(grippers_dir, capsys):
    assert run(["trial", "--object", PAD_BOX, "--metric", "mingf", "--gripper-model", "robotiq", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["status"] == "ok" and r["gripper_model"] == "robotiq"
    assert r["hand"]["model"] == "robotiq_2f85" and r["hand"]["links_at_contact"] == []
    assert "pybullet" in r["hand"]["calibration"]
    assert run(["trial", "--object", PAD_BOX, "--metric", "mingf", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["gripper_model"] == "parametric"


@pytest.mark.parametrize("args, words", [
    (["--fingertip", "point"], "touches with its own pads"),
    (["--gripper", "three_finger"], "no placement of the real hand executes it"),
    (["--object", "builtin:box?size=0.06,0.06,0.40"], "collides with the object"),
])
def test_trial_user_errors_are_one_line(grippers_dir, capsys, args, words):
    base = ["trial", "--object", PAD_BOX, "--metric", "mingf", "--gripper-model", "robotiq"]
    assert run(base + args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and words in err[0], err


def test_xsim_runs_every_engine_with_the_robotiq_hand(grippers_dir, capsys):
    assert run(["xsim", "--object", PAD_BOX, "--metrics", "mingf", "--engines", "pybullet,mujoco,sapien",
                "--gripper-model", "robotiq", "--workers", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["gripper_model"] == "robotiq"
    for e in ("pybullet", "mujoco", "sapien"):
        cell = data["metrics"]["mingf"]["engines"][e]
        assert cell["error"] is None and cell["result"]["gripper_model"] == "robotiq", cell


def test_the_suite_lift_filter_with_the_real_hand(grippers_dir):
    """A grasp the real hand cannot reach is not kept (an invalid verdict with the placement's reason); one it
    reaches is lifted by it."""
    from advgrasp_xsim.backends.registry import get_backend
    from advgrasp_xsim.grasps import default_grasp
    from advgrasp_xsim.models import ObjectSpec
    from advgrasp_xsim.objects import load_object
    from advgrasp_xsim.suite.build import _verdict
    from advgrasp_xsim.suite.settings import LiftSettings, SuiteSettings

    s = SuiteSettings(lift=LiftSettings(gripper_model="robotiq"))
    with get_backend("pybullet", gripper_model=s.lift.gripper_model) as b:
        tall = load_object(ObjectSpec(source="builtin:box?size=0.06,0.06,0.40"))
        v = _verdict(b, tall, default_grasp(tall), s)
        assert v.status == "invalid" and "collides with the object" in (v.reason or "")
        box = load_object(ObjectSpec(source=PAD_BOX))
        assert _verdict(b, box, default_grasp(box), s).status == "held"


def test_an_unreachable_grasp_is_a_verdict_the_runner_keeps(grippers_dir, monkeypatch):
    """A placement refusal becomes status `unreachable` with its reason (not `failed`), and a resumed run does not
    repeat it."""
    from advgrasp_xsim.errors import HandUnreachable
    from advgrasp_xsim.runner import work
    from advgrasp_xsim.runner.store import FINISHED

    def refuse(*_args, **_kwargs):
        raise HandUnreachable("the Robotiq 3-Finger closes fingers 1 and 2 within 2.4 degrees of parallel")

    monkeypatch.setattr(work, "_measure", refuse)
    out = work.execute({"kind": "measure", "spec": {}, "meshes": {}, "label": "measure x"}, lambda sha: None)
    assert out["status"] == "unreachable" and "2.4 degrees" in out["reason"]
    assert "unreachable" in FINISHED and "failed" not in FINISHED


def test_measurement_keys_hash_the_hand_and_its_calibration(tmp_path, monkeypatch):
    """The parametric keys carry no hand field (earlier stores keep their meaning); a robotiq measurement's key
    holds the hand and its calibration file's sha256, so a re-measured curve reruns it."""
    from pathlib import Path

    from advgrasp_xsim.backends.robotiq import calibration
    from advgrasp_xsim.runner.jobs import Selection, Settings, plan
    from advgrasp_xsim.suite.model import load_suite

    suite = load_suite(Path(__file__).resolve().parents[2] / "suites" / "advgrasp20.json")
    sel = Selection(objects=["banana"], families=["dexnet"], ranks=[1], methods=["origin"], engines=["pybullet"],
                    metrics=["mingf"])
    (param,) = plan(suite, sel, Settings())
    (hand,) = plan(suite, sel, Settings(gripper_model="robotiq"))
    assert "gripper_model" not in param.spec and hand.spec["gripper_model"] == "robotiq"
    assert hand.spec["hand_calibration_sha256"] is not None and hand.key != param.key
    shipped = calibration.curve_path("pybullet", "robotiq_2f85")
    (tmp_path / shipped.name).write_text(shipped.read_text().replace('"gain_n_per_unit"', '"gain_n_per_unit" ', 1))
    monkeypatch.setattr(calibration, "CALIBRATION_DIR", tmp_path)
    (again,) = plan(suite, sel, Settings(gripper_model="robotiq"))
    assert again.key != hand.key
