"""The transmission curve: fit, inversion, interpolation over the stroke, file round trip (no engine)."""

from __future__ import annotations

import numpy as np
import pytest

from advgrasp_xsim.backends.robotiq import calibration
from advgrasp_xsim.backends.robotiq.calibration import TransmissionCurve, fit, load_transmission, save_transmission
from advgrasp_xsim.errors import UserError


def _curve(gains, offsets, widths=(0.02, 0.06)) -> TransmissionCurve:
    cmds = [1.0, 2.0, 4.0]
    forces = [[g * c + o for c in cmds] for g, o in zip(gains, offsets)]
    return TransmissionCurve(engine="e", engine_version="e 1", model="robotiq_2f85", command_unit="N m",
                             widths_m=list(widths), commands=cmds, pad_force_n=forces,
                             pad_imbalance_n=[[0.0] * 3 for _ in widths], gain_n_per_unit=list(gains),
                             offset_n=list(offsets), max_residual_n=[0.0 for _ in widths])


def test_fit_recovers_gain_and_offset_and_skips_invalid_points():
    c = np.array([1.0, 2.0, 3.0, 5.0])
    f = 12.5 * c - 0.7
    f[2] = np.nan  # an invalid measurement is left out, not counted as zero
    gain, offset, residual = fit(c, f)
    assert gain == pytest.approx(12.5) and offset == pytest.approx(-0.7) and residual == pytest.approx(0, abs=1e-9)
    assert fit(c, np.array([np.nan, np.nan, np.nan, 4.0]))[2] is None


def test_command_for_inverts_the_curve_and_interpolates_in_width():
    curve = _curve(gains=(10.0, 20.0), offsets=(1.0, -1.0))
    assert curve.force_for(curve.command_for(30.0, 0.02), 0.02) == pytest.approx(30.0)
    # half way: gain 15, offset 0
    assert curve.command_for(30.0, 0.04) == pytest.approx(2.0)
    # beyond the measured widths the end values hold, and the curve says so
    assert curve.command_for(30.0, 0.08) == pytest.approx(31.0 / 20.0)
    assert curve.extrapolated(0.08) and not curve.extrapolated(0.05)
    assert curve.command_for(0.5, 0.02) == 0.0  # below the offset: no squeeze, never a negative command


def test_a_curve_without_positive_gain_is_refused():
    with pytest.raises(UserError, match="recalibrate"):
        _curve(gains=(0.0, 0.0), offsets=(0.0, 0.0)).command_for(10.0, 0.03)


def test_round_trip_and_missing_file(tmp_path, monkeypatch):
    curve = _curve(gains=(10.0, 20.0), offsets=(1.0, -1.0))
    curve.max_residual_n[1] = None
    path = save_transmission(curve, tmp_path / "c.json")
    assert TransmissionCurve.model_validate_json(path.read_text()) == curve
    monkeypatch.setattr(calibration, "CALIBRATION_DIR", tmp_path / "none")
    with pytest.raises(UserError, match="gripper calibrate --engine pybullet"):
        load_transmission("pybullet", "robotiq_2f85")
