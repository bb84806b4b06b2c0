"""Pad force from an actuator command, measured per engine over the stroke on a rigid test block.

A real gripper's actuator torque reaches the pads through the linkage, with a ratio that changes over the
stroke and that each engine realises a little differently (joint friction, springs, constraint softness).
The benchmark's forces are pad normal forces (N), so every engine's transmission is measured and inverted:
a 1 kg box as wide as the stroke position (gravity off, so only the squeeze acts) is closed on with each
command for `close_s` + `hold_s`, and the normal force of the most loaded pad, averaged over the last
`average_s`, is recorded. That is what a grip force F means with either hand: with two fingers both pads carry
F; on a side-by-side three-finger grasp the lone (middle) finger carries F and the pair F/2 each, exactly as
on the parametric hand, whose fingers are pushed with F and settle there. Per width, pad force = gain x command
+ offset is fitted by least squares; `command_for` inverts it with gain and offset interpolated linearly in the
width (held constant beyond the measured widths, which says so in `extrapolated`). The curves ship as JSON
beside this module, one per engine and model.
"""

from __future__ import annotations

from pathlib import Path
from collections.abc import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from advgrasp_xsim.errors import UserError

CALIBRATION_DIR = Path(__file__).parent / "calibration"
#: default widths (m) of the test blocks: across the 2F-85's stroke, and across the 3-Finger's opening
WIDTHS_2F_M = (0.010, 0.025, 0.040, 0.055, 0.070, 0.080)
WIDTHS_3F_M = (0.040, 0.070, 0.100, 0.130)
HOLD_S = 0.3
AVERAGE_S = 0.1


class TransmissionCurve(BaseModel):
    """Measured pad force (N, the most loaded pad) per block width (m) and actuator command, with the fits."""

    model_config = ConfigDict(extra="forbid")

    engine: str
    engine_version: str
    model: str
    command_unit: str
    widths_m: list[float]
    commands: list[float]
    pad_force_n: list[list[float | None]] = Field(description="[width][command] normal force (time mean) of the most "
                                                              "loaded pad; None: invalid")
    pad_imbalance_n: list[list[float | None]] = Field(description="[width][command] largest minus smallest pad force")
    gain_n_per_unit: list[float]
    offset_n: list[float]
    max_residual_n: list[float | None] = Field(description="largest residual of the fit per width; None: no fit")
    settings: dict = Field(default_factory=dict, description="the engine settings the curve was measured with")

    def label(self) -> str:
        return f"{self.engine_version}, {self.model}, {len(self.widths_m)} widths x {len(self.commands)} commands"

    def _at(self, width_m: float) -> tuple[float, float]:
        w = np.asarray(self.widths_m)
        return (float(np.interp(width_m, w, self.gain_n_per_unit)), float(np.interp(width_m, w, self.offset_n)))

    def command_for(self, force_n: float, width_m: float) -> float:
        """The command that gives `force_n` at each pad on a grasp `width_m` wide."""
        gain, offset = self._at(width_m)
        if gain <= 0:
            raise UserError(f"{self.engine} {self.model}: the calibration has no positive gain at "
                            f"{width_m * 1000:.1f} mm; recalibrate with `advgrasp-xsim gripper calibrate`")
        return max(0.0, (force_n - offset) / gain)

    def force_for(self, command: float, width_m: float) -> float:
        gain, offset = self._at(width_m)
        return gain * command + offset

    def extrapolated(self, width_m: float) -> bool:
        return not (min(self.widths_m) <= width_m <= max(self.widths_m))


def curve_path(engine: str, model: str) -> Path:
    return CALIBRATION_DIR / f"{engine}_{model}.json"


def load_transmission(engine: str, model: str) -> TransmissionCurve:
    path = curve_path(engine, model)
    if not path.is_file():
        raise UserError(f"no pad-force calibration for {model} in {engine}: run "
                        f"`advgrasp-xsim gripper calibrate --engine {engine}`")
    try:
        return TransmissionCurve.model_validate_json(path.read_text())
    except ValueError as err:
        raise UserError(f"{path}: not a calibration file ({str(err).splitlines()[0]})") from err


def check_measured_with(curve: TransmissionCurve, engine_version: str) -> None:
    """Refuse a curve measured with another engine release: a solver change moves the command -> force
    ratio, so applying it would give pad forces nobody measured. Re-measuring takes minutes per model and
    belongs to the user (it overwrites the shipped curve), so this says how instead of doing it silently."""
    if curve.engine_version != engine_version:
        pin = curve.engine_version.split(" (")[0].replace(" ", "==")  # "sapien 3.0.3 (PhysX 5.3.1)" -> sapien==3.0.3
        raise UserError(f"the {curve.model} pad-force calibration in {curve.engine} was measured with "
                        f"{curve.engine_version}, this is {engine_version}: re-measure it with `advgrasp-xsim "
                        f"gripper calibrate --engine {curve.engine}` or pip install {pin}")


def fit(commands: np.ndarray, forces: np.ndarray) -> tuple[float, float, float | None]:
    """Least-squares gain and offset of force = gain x command + offset over the valid points; largest residual."""
    ok = np.isfinite(forces)
    if ok.sum() < 2:
        return 0.0, 0.0, None
    A = np.column_stack([commands[ok], np.ones(int(ok.sum()))])
    (gain, offset), *_ = np.linalg.lstsq(A, forces[ok], rcond=None)
    residual = float(np.max(np.abs(A @ np.array([gain, offset]) - forces[ok])))
    return float(gain), float(offset), residual


def block_for(width_m: float, gripper: str):
    """A 1 kg box `width_m` across the closing axis (x), 0.06 m long (y; three-finger: max(0.10, width + 0.04) m)
    and 0.03 m along the approach (z, shorter than the 37.5 mm pads), with its grasp across x from above
    (three-finger: side by side, `side_by_side_three_finger_grasp`).

    Two-finger: the grasp is given explicitly (the default grasp closes across the thinnest side, which is y
    for blocks wider than 0.06 m), and the block is short along the approach because the 2F-85's inner
    knuckles swing in below the pads: a block reaching 30 mm toward the palm from the pads' centres touches
    them at widths of 25 mm and more (coal, URDF collision meshes at the contact opening), so the pads would
    not carry the squeeze."""
    from advgrasp_xsim.models import Grasp, ObjectSpec
    from advgrasp_xsim.objects import load_object

    size = (width_m, 0.06, 0.03) if gripper == "two_finger" else (width_m, max(0.10, width_m + 0.04), 0.03)
    obj = load_object(ObjectSpec(source=f"builtin:box?size={size[0]:.6f},{size[1]:.6f},{size[2]:.6f}", mass=1.0))
    c, half = obj.com, width_m / 2
    if gripper == "two_finger":
        return obj, Grasp(gripper="two_finger", contacts=[(c[0] + half, c[1], c[2]), (c[0] - half, c[1], c[2])],
                          closing=[(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)], approach=(0.0, 0.0, -1.0))
    from advgrasp_xsim.backends.robotiq.placement import side_by_side_three_finger_grasp

    # the 3-Finger closes fingers 1 and 2 side by side against the middle finger: the default 120-degree grasp
    # is refused by its placement, so the block is long enough (y) for two fingers on one face, and 0.03 m along
    # the approach: 6 cm blocks met the medial phalanges (link_2) before the pads at 130 mm (SAPIEN, measured)
    return obj, side_by_side_three_finger_grasp(obj)


def measure_transmission(engine: str, gripper: str = "two_finger", widths_m: tuple[float, ...] | None = None,
                         commands: tuple[float, ...] | None = None,
                         progress: Callable[[int, int], None] | None = None) -> TransmissionCurve:
    """Measure the engine's command -> pad force curve for the Robotiq model of `gripper`."""
    from advgrasp_xsim.backends.registry import get_backend
    from advgrasp_xsim.models import ContactModel

    widths = tuple(widths_m if widths_m is not None else (WIDTHS_2F_M if gripper == "two_finger" else WIDTHS_3F_M))
    forces: list[list[float | None]] = []
    spread: list[list[float | None]] = []
    done, total = 0, 0
    placed: list[float] = []
    b = get_backend(engine, gripper_model="robotiq")
    try:
        cmds = tuple(commands if commands is not None else b.calibration_commands)
        if not cmds:
            raise UserError(f"{engine}: its robotiq backend names no calibration commands")
        total = len(widths) * len(cmds)
        for w in widths:
            obj, grasp = block_for(w, gripper)
            b.setup(obj, grasp, ContactModel(), "pad")
            placed.append(b.placement.width_m)  # the width command_for is asked at (the block's for the 2F-85)
            row: list[float | None] = []
            row_spread: list[float | None] = []
            for c in cmds:
                b.reset()
                b.set_command(c)
                b.advance(b.config.close_s + HOLD_S - AVERAGE_S)
                samples = []
                steps = max(1, round(AVERAGE_S / b.dt))
                for _ in range(steps):
                    b.advance(b.dt)
                    samples.append(b.pad_forces())
                if b.health():
                    row.append(None)
                    row_spread.append(None)
                else:
                    mean = np.mean(np.array(samples), axis=0)
                    row.append(float(mean.max()))
                    row_spread.append(float(mean.max() - mean.min()))
                done += 1
                if progress is not None:
                    progress(done, total)
            forces.append(row)
            spread.append(row_spread)
        fits = [fit(np.array(cmds, dtype=float), np.array([np.nan if f is None else f for f in row]))
                for row in forces]
        return TransmissionCurve(
            engine=engine, engine_version=b.version, model=b.placement.model.key, command_unit=b.command_unit,
            widths_m=placed, commands=list(cmds), pad_force_n=forces, pad_imbalance_n=spread,
            gain_n_per_unit=[f[0] for f in fits], offset_n=[f[1] for f in fits],
            max_residual_n=[f[2] for f in fits], settings=b.settings.model_dump())
    finally:
        b.close()


def save_transmission(curve: TransmissionCurve, path: Path | None = None) -> Path:
    path = path if path is not None else curve_path(curve.engine, curve.model)
    path.parent.mkdir(parents=True, exist_ok=True)
    from advgrasp_xsim.jsonout import dumps

    path.write_text(dumps(curve.model_dump()) + "\n")
    return path
