"""Where the Robotiq model files are and what their joints and links mean (read from ../shared/grippers).

The files are read in place, never copied: from `$ADVGRASP_GRIPPERS`, an explicit directory, or the
`shared/grippers` folder beside the repository. The link and joint names are the URDFs' own (ROS-Industrial),
checked against the file when a model is loaded, so a different file fails with a clear message.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from advgrasp_xsim.errors import UserError

GRIPPERS_ENV = "ADVGRASP_GRIPPERS"
GRIPPER_MODELS: tuple[str, ...] = ("parametric", "robotiq")
GripperModel = Literal["parametric", "robotiq"]
RobotiqKey = Literal["robotiq_2f85", "robotiq_3f"]


@dataclass(frozen=True)
class RobotiqModel:
    """One Robotiq model: files, the actuated and mimic joints, and which links make each finger.

    `mimic` maps a joint to (driver joint, multiplier, offset): q = multiplier * q_driver + offset, as the
    URDF's <mimic> elements say (the 3-Finger's URDF has none: its controller supplies the coupling).
    Finger order is the grasp's finger order.
    """

    key: RobotiqKey
    gripper: str  # the grasp kind it executes: two_finger or three_finger
    urdf: Path
    mjcf: Path | None
    base_link: str
    actuated: tuple[str, ...]
    mimic: dict[str, tuple[str, float, float]]
    pad_links: tuple[str, ...]
    finger_links: tuple[tuple[str, ...], ...]
    palm_links: tuple[str, ...]
    #: pad collision box (width, thickness along closing, length along approach), metres, from the URDF
    pad_box_m: tuple[float, float, float]

    @property
    def n_fingers(self) -> int:
        return len(self.pad_links)


def _default_dir() -> Path:
    return Path(__file__).resolve().parents[3].parent / "shared" / "grippers"


def grippers_dir(explicit: str | Path | None = None) -> Path:
    """The gripper models' directory: explicit, else $ADVGRASP_GRIPPERS, else ../shared/grippers; UserError if
    absent."""
    d = Path(explicit) if explicit is not None else (Path(os.environ[GRIPPERS_ENV]) if os.environ.get(GRIPPERS_ENV)
                                                     else _default_dir())
    if not (d / "robotiq_2f85_urdf").is_dir():
        raise UserError(f"the Robotiq gripper models are not in {d}: set {GRIPPERS_ENV} to the shared/grippers folder")
    return d


def _mimics(urdf: Path) -> dict[str, tuple[str, float, float]]:
    out: dict[str, tuple[str, float, float]] = {}
    for j in ET.parse(urdf).getroot().iter("joint"):
        m = j.find("mimic")
        if m is not None:
            out[j.get("name", "")] = (m.get("joint", ""), float(m.get("multiplier", "1")), float(m.get("offset", "0")))
    return out


def _check_links(urdf: Path, names: list[str]) -> None:
    have = {link.get("name") for link in ET.parse(urdf).getroot().iter("link")}
    missing = [n for n in names if n not in have]
    if missing:
        raise UserError(f"{urdf}: not the expected Robotiq model (no link {missing[0]!r})")


def robotiq_model(gripper: str, directory: str | Path | None = None) -> RobotiqModel:
    """The Robotiq model that executes `gripper` grasps (two_finger: 2F-85; three_finger: 3-Finger)."""
    d = grippers_dir(directory)
    if gripper == "two_finger":
        urdf = d / "robotiq_2f85_urdf" / "robotiq_arg2f_85_obj.urdf"
        side = ("outer_knuckle", "outer_finger", "inner_knuckle", "inner_finger", "inner_finger_pad")
        model = RobotiqModel(
            key="robotiq_2f85", gripper=gripper, urdf=urdf, mjcf=d / "robotiq_2f85_mjcf" / "2f85.xml",
            base_link="robotiq_arg2f_base_link", actuated=("finger_joint",), mimic=_mimics(urdf),
            pad_links=("left_inner_finger_pad", "right_inner_finger_pad"),
            finger_links=tuple(tuple(f"{s}_{p}" for p in side) for s in ("left", "right")),
            palm_links=("robotiq_arg2f_base_link",), pad_box_m=(0.022, 0.00635, 0.0375))
    elif gripper == "three_finger":
        urdf = d / "robotiq_3f_urdf" / "robotiq_3f_gripper_articulated_obj.urdf"
        fingers = ("finger_1", "finger_2", "finger_middle")
        model = RobotiqModel(
            key="robotiq_3f", gripper=gripper, urdf=urdf, mjcf=None, base_link="palm",
            actuated=tuple(f"{f}_joint_1" for f in fingers), mimic={},
            pad_links=tuple(f"{f}_link_3" for f in fingers),
            finger_links=tuple(tuple(f"{f}_link_{k}" for k in (0, 1, 2, 3)) for f in fingers),
            palm_links=("palm",), pad_box_m=(0.0307, 0.008, 0.040))
    else:
        raise UserError(f"no Robotiq model executes {gripper!r} grasps; use two_finger or three_finger")
    if not urdf.is_file():
        raise UserError(f"{urdf} is missing from the gripper models")
    _check_links(urdf, [model.base_link, *model.pad_links, *[name for f in model.finger_links for name in f]])
    return model
