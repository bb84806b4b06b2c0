"""Is the simulation still physical? Engine-neutral checks run during every trial.

A run that goes bad (non-finite state, an object flung away, fingers sinking into or through the object)
must be reported as invalid with its reason, never counted as a slip or a hold. The checks only read
poses, velocities and finger contacts, which every backend provides.
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.backends.poses import Pose
from advgrasp_xsim.backends.records import FingerContact, TrialConfig


def assess(
    *,
    pose_world: Pose,
    hand: Pose,
    velocity: tuple[np.ndarray, np.ndarray],
    fingertips: np.ndarray,
    contacts: list[FingerContact],
    gripper: GripperGeometry,
    com: np.ndarray,
    moved_m: float | None,
    allowed_speed_m_s: float,
    config: TrialConfig,
) -> list[str]:
    """Reasons the current state is unphysical (empty when it is fine).

    - non-finite pose, velocity or fingertip position;
    - object farther than `eject_distance_m` from the hand (and farther than a plausible speed could carry it
      since the last check), faster than free fall plus the pulses' impulse allow (`allowed_speed_m_s`), or
      spinning faster than `max_angular_speed_rad_s`;
    - a finger penetrating deeper than `max_penetration_m`;
    - a fingertip past the object's grasp centre plane while the object is still in place (moved less than
      the slip distance): the finger went through the object.
    """
    v, w = velocity
    if not (pose_world.is_finite() and hand.is_finite() and np.all(np.isfinite(v)) and np.all(np.isfinite(w))
            and np.all(np.isfinite(fingertips))):
        return ["non-finite state (NaN or inf)"]
    reasons: list[str] = []
    com_world = pose_world.apply(com)
    dist = float(np.linalg.norm(com_world - hand.position))
    # A trial stops once the object is release_distance_m out of place, so between two checks it can only
    # get as far as a plausible speed carries it; farther than that (and than eject_distance_m) is unphysical.
    reach = config.release_distance_m + allowed_speed_m_s * config.check_interval_s
    if dist > max(config.eject_distance_m, reach):
        reasons.append(f"object ejected: CoM {dist:.2f} m from the hand")
    speed = float(np.linalg.norm(v))
    if speed > allowed_speed_m_s:
        reasons.append(f"object ejected: speed {speed:.2f} m/s exceeds the {allowed_speed_m_s:.2f} m/s that "
                       "gravity and the applied pulses can explain")
    spin = float(np.linalg.norm(w))
    if spin > config.max_angular_speed_rad_s:
        reasons.append(f"object spinning at {spin:.0f} rad/s")
    for i, c in enumerate(contacts):
        if c.penetration_m > config.max_penetration_m:
            reasons.append(f"finger {i} penetrates the object by {c.penetration_m * 1000:.1f} mm")
    if moved_m is not None and moved_m < config.slip_distance_m:
        centre = pose_world.apply(gripper.centre_m)
        for i, (tip, f) in enumerate(zip(fingertips, gripper.fingers)):
            closing_world = hand.rotate(f.closing)  # the fingers close along axes fixed in the hand
            past = float((tip - centre) @ closing_world)
            if past > 0.0:
                reasons.append(f"finger {i} passed {past * 1000:.1f} mm beyond the object's centre plane")
    return reasons
