"""Rigid poses for the trial: quaternions (x, y, z, w, scalar last), `Pose` and how far an object moved.

Plain arithmetic on small arrays: these run several times per health check, where scipy's Rotation (about
50 us a call) dominated the trial loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (x, y, z, w). Plain arithmetic: scipy's Rotation costs ~50 us a call,
    which dominated the trial loop."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternion q (x, y, z, w). Single vectors take a pure-Python path:
    this runs a dozen times per health check."""
    x, y, z, w = (float(c) for c in q)
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        vx, vy, vz = v.tolist()
    else:
        vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    rx = vx + w * tx + (y * tz - z * ty)
    ry = vy + w * ty + (z * tx - x * tz)
    rz = vz + w * tz + (x * ty - y * tx)
    return np.array([rx, ry, rz]) if v.ndim == 1 else np.stack([rx, ry, rz], axis=-1)


@dataclass(frozen=True)
class Pose:
    """A rigid transform: position (3,) in metres and unit quaternion (x, y, z, w)."""

    position: np.ndarray
    quaternion: np.ndarray

    @staticmethod
    def identity() -> Pose:
        return Pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))

    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quaternion)

    def inverse(self) -> Pose:
        qi = np.array([-self.quaternion[0], -self.quaternion[1], -self.quaternion[2], self.quaternion[3]])
        return Pose(-quat_rotate(qi, self.position), qi)

    def __mul__(self, other: Pose) -> Pose:
        return Pose(self.position + quat_rotate(self.quaternion, other.position),
                    quat_mul(self.quaternion, other.quaternion))

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map points (..., 3) from this pose's frame to its parent frame."""
        return self.position + quat_rotate(self.quaternion, np.asarray(points, dtype=float))

    def rotate(self, vectors: np.ndarray) -> np.ndarray:
        """Rotate vectors (..., 3) from this pose's frame to its parent frame."""
        return quat_rotate(self.quaternion, np.asarray(vectors, dtype=float))

    def is_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.position)) and np.all(np.isfinite(self.quaternion)))


def pose_change(ref: Pose, now: Pose, com: np.ndarray) -> tuple[float, float]:
    """Distance (m) the point `com` (object frame) moved and angle (degrees) the object turned from `ref` to `now`.

    Both poses are of the object in the same frame (here: the hand); measuring the CoM makes a pure turn
    about the CoM count only as rotation.
    """
    d = float(np.linalg.norm(now.apply(com) - ref.apply(com)))
    rel = quat_mul(ref.inverse().quaternion, now.quaternion)
    w = min(1.0, abs(float(rel[3])) / max(float(np.linalg.norm(rel)), 1e-300))
    return d, float(np.degrees(2.0 * np.arccos(w)))
