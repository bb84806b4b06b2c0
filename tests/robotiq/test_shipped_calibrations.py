"""The shipped pad-force calibrations are what the code measures now (a change to a hand that moves its
transmission must ship a re-measured curve), and `gripper calibrate` writes where it is told."""

from __future__ import annotations

import json

import pytest

from advgrasp_xsim.backends.registry import is_installed
from advgrasp_xsim.backends.robotiq.calibration import load_transmission, measure_transmission

pytestmark = pytest.mark.engine
CASES = [(e, g) for e in ("pybullet", "mujoco", "sapien") for g in ("two_finger", "three_finger")]
MODEL = {"two_finger": "robotiq_2f85", "three_finger": "robotiq_3f"}


@pytest.mark.parametrize("engine, gripper", CASES, ids=[f"{e}-{g}" for e, g in CASES])
def test_the_shipped_curve_is_what_the_code_measures(grippers_dir, engine, gripper):
    if not is_installed(engine):
        pytest.skip(f"{engine} is not installed")
    shipped = load_transmission(engine, MODEL[gripper])
    now = measure_transmission(engine, gripper, widths_m=None, commands=tuple(shipped.commands))
    assert now.engine_version == shipped.engine_version, "re-measure the curve for this engine version"
    assert now.widths_m == pytest.approx(shipped.widths_m, abs=1e-9)
    assert now.gain_n_per_unit == pytest.approx(shipped.gain_n_per_unit, rel=0.005)
    assert now.offset_n == pytest.approx(shipped.offset_n, abs=0.05)


def test_gripper_calibrate_writes_its_out_file(grippers_dir, tmp_path, capsys):
    if not is_installed("pybullet"):
        pytest.skip("pybullet is not installed")
    from advgrasp_xsim.cli import run

    out = tmp_path / "curve.json"
    assert run(["gripper", "calibrate", "--engine", "pybullet", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads(out.read_text())
    assert printed["path"] == str(out) and written["model"] == "robotiq_2f85"
    assert written["gain_n_per_unit"] == pytest.approx(load_transmission("pybullet", "robotiq_2f85").gain_n_per_unit,
                                                       rel=0.005)
