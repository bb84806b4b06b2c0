"""The slip criterion: the object moved or turned too much relative to the hand.

The method's thresholds are 0.02 m of CoM displacement or 10 degrees of rotation, measured in the hand
frame between two instants (end of closing and end of hold, or just before a pulse and after settling).
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.backends.base import Pose, TrialConfig, pose_change


def slip_measure(ref: Pose, now: Pose, com: np.ndarray) -> tuple[float, float]:
    """CoM displacement (m) and rotation (degrees) of the object in the hand from `ref` to `now`."""
    return pose_change(ref, now, com)


def is_slip(displacement_m: float, rotation_deg: float, config: TrialConfig) -> bool:
    """True when the displacement exceeds `slip_distance_m` or the rotation exceeds `slip_angle_deg`."""
    return displacement_m > config.slip_distance_m or rotation_deg > config.slip_angle_deg


def severity(displacement_m: float | None, rotation_deg: float | None, config: TrialConfig) -> float:
    """How close a trial came to slipping: the larger of the two ratios to their thresholds (>1 is a slip)."""
    if displacement_m is None or rotation_deg is None:
        return float("inf")
    return max(displacement_m / config.slip_distance_m, rotation_deg / config.slip_angle_deg)
