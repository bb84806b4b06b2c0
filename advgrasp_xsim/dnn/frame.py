"""The gripper frame of a two-finger grasp, the closing region of the Robotiq 2F-85, crop and resampling.

PointNetGPD classifies only the points a closing gripper would sweep, expressed in the gripper frame, so the
same grasp on the same surface patch looks the same wherever the object is. Frame (right-handed, metres):
- origin: the midpoint of the two resolved contacts (the hand centre the simulator uses,
  `GripperGeometry.centre_m`);
- x: the approach direction (hand toward object), made normal to the closing axis;
- y: the closing axis, pointing from the centre toward finger 0 (finger 0 sits at +y and closes along -y);
- z = x cross y: across the pads' width.
Closing region: the box the two pads sweep from fully open to closed: |x| <= pad length / 2 (18.75 mm; the
pads are centred on the contacts along the approach), |y| <= stroke / 2 (42.5 mm), |z| <= pad width / 2
(11 mm); bounds inclusive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.backends.grippers import PAD_2F85_M
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import STROKE_2F85_M
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

#: Half extents (x along approach, y along closing, z across the pads) of the 2F-85 closing region, metres.
CLOSING_HALF_EXTENTS_M = np.array([PAD_2F85_M[1] / 2, STROKE_2F85_M / 2, PAD_2F85_M[0] / 2])
#: Points per cloud the network sees (PointNetGPD's 750).
N_POINTS = 750


@dataclass(frozen=True)
class GripperFrame:
    """Origin (3,) and rotation (3, 3) whose columns are the frame's x, y, z axes in the object frame."""

    origin: np.ndarray
    rotation: np.ndarray

    def to_gripper(self, points: np.ndarray) -> np.ndarray:
        """Object-frame points (n, 3) -> gripper-frame points (n, 3)."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.rotation

    def to_object(self, points: np.ndarray) -> np.ndarray:
        """Gripper-frame points (n, 3) -> object-frame points (n, 3)."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.origin


def frame_from_axes(origin: np.ndarray, approach: np.ndarray, finger0_side: np.ndarray) -> GripperFrame:
    """The frame with x along `approach` (made normal to y) and y along `finger0_side`."""
    y = np.asarray(finger0_side, dtype=float)
    y = y / np.linalg.norm(y)
    x = np.asarray(approach, dtype=float) - y * float(np.asarray(approach, dtype=float) @ y)
    if np.linalg.norm(x) < 1e-9:
        raise UserError("the approach direction is along the closing axis; a parallel jaw cannot approach that way")
    x = x / np.linalg.norm(x)
    return GripperFrame(origin=np.asarray(origin, dtype=float), rotation=np.column_stack([x, y, np.cross(x, y)]))


def gripper_frame(obj: RigidObject, grasp: Grasp) -> GripperFrame:
    """The 2F-85 frame of a two-finger grasp on `obj` (contacts resolved on its mesh)."""
    if grasp.gripper != "two_finger":
        raise UserError(f"the grasp classifiers judge two-finger grasps only; got a {grasp.gripper} grasp")
    contacts = resolve_contacts(obj.mesh, grasp)
    closing = grasp.closing_array()
    return frame_from_axes(contacts.points.mean(axis=0), grasp.approach_array(), -closing[0])


def in_closing_region(points_g: np.ndarray) -> np.ndarray:
    """Boolean mask of gripper-frame points (n, 3) inside the closing region (bounds inclusive)."""
    return np.all(np.abs(np.asarray(points_g, dtype=float)) <= CLOSING_HALF_EXTENTS_M, axis=1)


def crop_closing_region(points: np.ndarray, frame: GripperFrame) -> np.ndarray:
    """The object-frame points (n, 3) that lie in the closing region, in the gripper frame (k, 3)."""
    g = frame.to_gripper(np.asarray(points, dtype=float).reshape(-1, 3))
    return g[in_closing_region(g)]


def resample(points: np.ndarray, rng: np.random.Generator, n: int = N_POINTS) -> np.ndarray:
    """Exactly `n` points: a random subset without replacement, or with replacement when fewer (PointNetGPD's rule).

    An empty cloud cannot be resampled; callers decide what an empty closing region means.
    """
    k = len(points)
    if k == 0:
        raise ValueError("cannot resample an empty cloud")
    idx = rng.choice(k, size=n, replace=k < n)
    return np.asarray(points, dtype=np.float32)[idx]
