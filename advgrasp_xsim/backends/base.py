"""The one interface every physics engine implements, and the records a trial produces.

A backend is a small set of engine primitives (build the scene, step it with per-step hand targets and an
optional force on the object, save/restore engine state, read poses, velocities and finger contacts). The
trial vocabulary the protocols use (close, lift and hold, pulse, settle, snapshot/restore, pose of the
object in the hand, health) is written once here on top of those primitives, so the protocols never
touch an engine API and every engine runs the identical sequence.

Conventions: SI units; world frame = the object's frame at the start of a trial; gravity along -z;
quaternions (x, y, z, w), scalar last.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends import health
from advgrasp_xsim.backends.decomposition import ConvexPieces, convex_pieces
from advgrasp_xsim.backends.grippers import Fingertip, GripperGeometry, build_gripper
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject


# ----------------------------------------------------------------------------------------------- settings
class EngineSettings(BaseModel):
    """Base of every engine's settings (timestep, solver, contact softness): recorded in each result."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    timestep_s: float = Field(..., gt=0.0, le=0.01, description="simulation step in seconds")


class TrialConfig(BaseModel):
    """The engine-neutral trial sequence and validity limits (SI units). Defaults are the method's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    close_s: float = Field(0.4, gt=0, description="closing with gravity off, seconds")
    closing_speed_m_s: float = Field(0.1, gt=0, description="finger speed limit while closing (force stays <= F)")
    lift_height_m: float = Field(0.1, ge=0, description="hand lift against gravity, metres")
    lift_s: float = Field(1.0, gt=0, description="lift duration (minimum-jerk profile), seconds")
    hold_s: float = Field(0.5, ge=0, description="hold after the lift, seconds")
    pulse_s: float = Field(0.008, gt=0, description="disturbance pulse duration, seconds")
    settle_s: float = Field(0.5, ge=0, description="settling after a pulse before the slip test, seconds")
    gravity_m_s2: float = Field(9.81, gt=0, description="gravity magnitude, along -z")
    slip_distance_m: float = Field(0.02, gt=0, description="slip when the CoM moves more than this in the hand")
    slip_angle_deg: float = Field(10.0, gt=0, description="slip when the object turns more than this in the hand")
    check_interval_s: float = Field(0.04, gt=0, description="how often health and release are checked")
    release_distance_m: float = Field(0.1, gt=0, description="object this far from its place in the hand has "
                                                            "fallen out: the trial ends early as a slip")
    eject_distance_m: float = Field(0.5, gt=0, description="farther than this from the hand: ejected (invalid)")
    max_penetration_m: float = Field(0.005, gt=0, description="deeper finger penetration: invalid")
    speed_margin_m_s: float = Field(2.0, gt=0, description="object speed allowed beyond free fall and pulses")
    max_angular_speed_rad_s: float = Field(200.0, gt=0, description="faster spin: invalid")


# ------------------------------------------------------------------------------------------------- poses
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


# ------------------------------------------------------------------------------------------------ records
class FingerContact(BaseModel):
    """What one finger feels: total normal force (N) on the object and deepest penetration (m, >= 0)."""

    normal_force_n: float
    penetration_m: float


class Disturbance(BaseModel):
    """A force (N, world frame) on the object's CoM for `duration_s` seconds during the hold."""

    model_config = ConfigDict(frozen=True)

    force_n: tuple[float, float, float]
    duration_s: float = 0.008


class TrialResult(BaseModel):
    """One executed grasp: how far the object moved and turned in the hand, and whether the run was valid.

    `slipped` is None when the simulation went bad (`valid` False, reasons in `invalid_reasons`): an invalid
    run is never a slip or a hold. `released` means the object left the hand and the trial ended early.
    """

    grip_force_n: float
    mass_kg: float
    disturbance: Disturbance | None = None
    pulse_s: float | None = Field(None, description="pulse duration actually simulated (whole steps)")
    displacement_m: float | None
    rotation_deg: float | None
    slipped: bool | None
    valid: bool
    invalid_reasons: list[str] = []
    released: bool = False
    closing_forces_n: list[float] = Field(default_factory=list, description="finger normal forces after closing")
    sim_seconds: float
    wall_seconds: float

    @property
    def outcome(self) -> str:
        return "invalid" if not self.valid else ("slipped" if self.slipped else "held")

    @property
    def held(self) -> bool:
        return self.valid and self.slipped is False


# -------------------------------------------------------------------------------------------------- state
@dataclass(frozen=True)
class Snapshot:
    """Everything needed to resume a trial: the engine's state plus the Python-side trial state."""

    engine_state: Any
    owner: int
    epoch: int
    steps: int
    gravity_on: bool
    gravity_steps: int
    grip_force_n: float
    mass_kg: float
    hand_offset_m: np.ndarray
    coupled: bool
    reference: Pose | None
    impulse_ns: float
    released: bool
    reasons: tuple[str, ...]


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 0 -> 1 on s in [0, 1] (clipped): peak acceleration 5.77 h / T^2."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


# ------------------------------------------------------------------------------------------------ backend
class Backend(ABC):
    """A physics engine running the grasp trial. Subclasses implement the `_engine_*` primitives only."""

    #: registry name and the pip package that provides the engine
    name: ClassVar[str] = ""
    package: ClassVar[str] = ""
    #: which hand the backend builds: the engine-neutral parametric fingertips, or an articulated model
    gripper_model: ClassVar[str] = "parametric"

    def __init__(self, settings: EngineSettings | None = None, config: TrialConfig | None = None):
        self.settings: EngineSettings = settings if settings is not None else self.default_settings()
        self.config: TrialConfig = config if config is not None else TrialConfig()
        self.obj: RigidObject | None = None
        self.gripper: GripperGeometry | None = None
        self.pieces: ConvexPieces | None = None
        self.contact_model: ContactModel | None = None
        self.grasp: Grasp | None = None
        self._steps = 0
        self._epoch = 0
        self._closed = False

    # ---- engine primitives ------------------------------------------------------------------------------
    @classmethod
    @abstractmethod
    def default_settings(cls) -> EngineSettings:
        """The engine's documented default settings (docs/ENGINES.md)."""

    @property
    @abstractmethod
    def version(self) -> str:
        """Engine name and version, e.g. 'pybullet 3.2.7'."""

    @abstractmethod
    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        """Create the scene: the object at rest in its own frame, the open hand, contact parameters from `cm`."""

    @abstractmethod
    def _engine_reset(self) -> None:
        """Return the scene to its built state (object at rest at the origin, fingers at travel 0, hand at 0)."""

    @abstractmethod
    def _engine_set_grip(self, force_n: float, closing_speed_m_s: float) -> None:
        """Push every finger along its closing axis with at most `force_n` (N), closing no faster than the limit."""

    @abstractmethod
    def _engine_set_mass(self, mass_kg: float, inertia_kg_m2: np.ndarray) -> None:
        """Set the object's mass and inertia about its CoM (object frame); the CoM stays where it is."""

    @abstractmethod
    def _engine_set_gravity(self, gravity_m_s2: np.ndarray) -> None:
        """Set the gravity vector (m/s^2)."""

    @abstractmethod
    def _engine_set_coupling(self, coupled: bool) -> None:
        """Coupled: the fingers' relative travel is locked where it is now (they move on together, equal
        travel). Uncoupled: each finger moves on its own under its force and speed limit (while closing)."""

    @abstractmethod
    def _engine_step(self, hand_targets_m: np.ndarray, force_n: np.ndarray | None) -> None:
        """Advance len(hand_targets_m) steps; step k drives the hand toward offset hand_targets_m[k] (world, m)
        and, if given, applies `force_n` (N, world) at the object's CoM during every step."""

    @abstractmethod
    def _engine_save(self) -> Any:
        """Save the engine's full dynamic state (bodies, joints, contacts and warm starts where it has them) and
        whatever it commanded that the engine does not store itself: motor targets, the coupling offsets."""

    @abstractmethod
    def _engine_restore(self, state: Any) -> None:
        """Restore a state from `_engine_save` exactly."""

    @abstractmethod
    def _engine_object_pose(self) -> Pose:
        """World pose of the object frame."""

    @abstractmethod
    def _engine_object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """World linear velocity of the CoM (m/s) and angular velocity (rad/s)."""

    @abstractmethod
    def _engine_hand_pose(self) -> Pose:
        """World pose of the hand frame (the world frame at travel 0 and hand offset 0)."""

    @abstractmethod
    def _engine_fingertips(self) -> np.ndarray:
        """World positions (n, 3) of the fingertips' reference points (see FingerGeometry.tip_start_m)."""

    @abstractmethod
    def _engine_finger_contacts(self) -> list[FingerContact]:
        """Per finger: summed normal force on the object and deepest penetration."""

    @abstractmethod
    def _engine_close(self) -> None:
        """Free the engine's resources."""

    # ---- setup and state --------------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return self.settings.timestep_s

    @property
    def sim_time_s(self) -> float:
        """Simulated seconds since the last reset."""
        return self._steps * self.dt

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.config.gravity_m_s2])

    def setup(self, obj: RigidObject, grasp: Grasp, contact_model: ContactModel, fingertip: Fingertip) -> None:
        """Build the scene for one object, grasp and fingertip kind; leaves it reset."""
        self.obj = obj
        self.contact_model = contact_model
        self.grasp = grasp
        self.pieces = convex_pieces(obj)
        self.gripper = build_gripper(obj, grasp, fingertip, self.pieces.all_vertices(), self.pieces.all_triangles(),
                                     self.gravity_vector)
        self._place_hand(obj, grasp)
        self._engine_build(obj, self.gripper, self.pieces, contact_model)
        self.reset()

    def _place_hand(self, obj: RigidObject, grasp: Grasp) -> None:
        """Hook for articulated hands (backends/robotiq): pose the hand for the grasp before the engine builds it."""

    def reset(self) -> None:
        """Fresh start: object at rest in its frame, fingers open, gravity off, no grip force, nominal mass."""
        obj = self._require()
        self._engine_reset()
        self._epoch += 1
        self._steps = 0
        self._gravity_on = False
        self._gravity_steps = 0
        self._grip_force_n = 0.0
        self._mass_kg = obj.mass
        self._hand_offset = np.zeros(3)
        self._coupled = False
        self._impulse_ns = 0.0
        self._released = False
        self._reasons: list[str] = []
        self._apply_python_state()
        # Until closing ends, release is judged from the start pose: an object squeezed out of the hand while
        # the fingers close has failed to be grasped (a slip), it is not an ejection.
        self._reference: Pose | None = self.object_pose_in_hand()
        self._engine_set_coupling(False)

    def _require(self) -> RigidObject:
        if self.obj is None or self.gripper is None:
            raise RuntimeError("call setup() before running a trial")
        return self.obj

    def _apply_python_state(self) -> None:
        obj = self._require()
        self._engine_set_mass(self._mass_kg, obj.inertia * (self._mass_kg / obj.mass))
        self._engine_set_gravity(self.gravity_vector if self._gravity_on else np.zeros(3))
        self._engine_set_grip(self._grip_force_n, self.config.closing_speed_m_s)

    def set_grip_force(self, force_n: float) -> None:
        """Squeeze force per finger, N (force control: constant, never a position target)."""
        if not (math.isfinite(force_n) and force_n >= 0):
            raise UserError(f"grip force must be a finite non-negative number of newtons, got {force_n}")
        self._grip_force_n = float(force_n)
        self._engine_set_grip(self._grip_force_n, self.config.closing_speed_m_s)

    def set_mass(self, mass_kg: float) -> None:
        """Object mass, kg; the inertia scales with it (same shape, same density distribution)."""
        obj = self._require()
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise UserError(f"mass must be a positive number of kilograms, got {mass_kg}")
        self._mass_kg = float(mass_kg)
        self._engine_set_mass(self._mass_kg, obj.inertia * (self._mass_kg / obj.mass))

    def set_gravity(self, on: bool) -> None:
        self._gravity_on = bool(on)
        self._engine_set_gravity(self.gravity_vector if on else np.zeros(3))

    @property
    def grip_force_n(self) -> float:
        return self._grip_force_n

    @property
    def mass_kg(self) -> float:
        return self._mass_kg

    def snapshot(self) -> Snapshot:
        """The full trial state, engine and Python side (gravity flag, force, mass, hand target, time, health)."""
        self._require()
        return Snapshot(
            engine_state=self._engine_save(), owner=id(self), epoch=self._epoch, steps=self._steps, gravity_on=self._gravity_on,
            gravity_steps=self._gravity_steps, grip_force_n=self._grip_force_n, mass_kg=self._mass_kg,
            hand_offset_m=self._hand_offset.copy(), coupled=self._coupled, reference=self._reference, impulse_ns=self._impulse_ns,
            released=self._released, reasons=tuple(self._reasons),
        )

    def restore(self, snap: Snapshot) -> None:
        """Return exactly to a snapshot taken on this backend since its last reset (older ones raise ValueError)."""
        if snap.owner != id(self):
            raise ValueError("a snapshot can only be restored on the backend that took it")
        if snap.epoch != self._epoch:
            raise ValueError("this snapshot was taken before the last reset; take a new one")
        self._engine_restore(snap.engine_state)  # restores the engine's own coupling offsets too
        self._steps = snap.steps
        self._gravity_on = snap.gravity_on
        self._gravity_steps = snap.gravity_steps
        self._grip_force_n = snap.grip_force_n
        self._mass_kg = snap.mass_kg
        self._hand_offset = snap.hand_offset_m.copy()
        self._coupled = snap.coupled
        self._reference = snap.reference
        self._impulse_ns = snap.impulse_ns
        self._released = snap.released
        self._reasons = list(snap.reasons)
        self._apply_python_state()

    def close(self) -> None:
        """Release the engine (the backend cannot be used afterwards)."""
        if not self._closed:
            self._closed = True
            self._engine_close()

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- observation ------------------------------------------------------------------------------------
    def object_pose(self) -> Pose:
        return self._engine_object_pose()

    def hand_pose(self) -> Pose:
        return self._engine_hand_pose()

    def object_pose_in_hand(self) -> Pose:
        """Pose of the object frame in the hand frame."""
        return self._engine_hand_pose().inverse() * self._engine_object_pose()

    def finger_contacts(self) -> list[FingerContact]:
        return self._engine_finger_contacts()

    def health(self) -> list[str]:
        """Why the simulation went bad since the last reset (empty when it is fine)."""
        return list(self._reasons)

    @property
    def released(self) -> bool:
        """The object fell out of the hand (a slip); the trial stopped early."""
        return self._released

    @property
    def stopped(self) -> bool:
        """No further stepping: the object left the hand or the simulation went bad."""
        return self._released or bool(self._reasons)

    def mark_reference(self) -> Pose:
        """Remember the object's pose in the hand now: release is judged against it."""
        self._reference = self.object_pose_in_hand()
        return self._reference

    # ---- the trial vocabulary ---------------------------------------------------------------------------
    def advance(self, seconds: float, hand_path: Callable[[np.ndarray], np.ndarray] | None = None,
                force_n: np.ndarray | None = None) -> int:
        """Simulate `seconds` (whole steps) with the hand at `hand_path(t)` (world offset, t in sim seconds)
        or where it is, and an optional constant force on the CoM; checks health every check interval and
        stops early when the object leaves the hand or the run goes bad. Returns the steps simulated."""
        self._require()
        total = max(0, round(seconds / self.dt))
        chunk = max(1, round(self.config.check_interval_s / self.dt))
        done = 0
        while done < total and not self.stopped:
            n = min(chunk, total - done)
            times = (self._steps + np.arange(1, n + 1)) * self.dt
            if hand_path is None:
                targets = np.repeat(self._hand_offset[None, :], n, axis=0)
            else:
                targets = np.asarray(hand_path(times), dtype=float).reshape(n, 3)
            self._engine_step(targets, force_n)
            self._hand_offset = targets[-1].copy()
            self._steps += n
            if self._gravity_on:
                self._gravity_steps += n
            if force_n is not None:
                self._impulse_ns += float(np.linalg.norm(force_n)) * n * self.dt
            done += n
            self._monitor()
        return done

    def close_fingers(self, force_n: float | None = None) -> None:
        """Close with the grip force (gravity as set, normally off) for `close_s`, couple the fingers, then
        mark the reference.

        While closing, every finger advances at the same speed limit from the same clearance, so the hand
        closes symmetrically, and each stops where it meets the object. Rigidly coupled travel during closing
        would let two of three fingers jam the object by friction before the third arrives when the first
        contacts differ by a fraction of a millimetre (seen on a scanned can). From the end of closing on the
        fingers are coupled: a push on the object moves them together instead of carrying one finger away.
        """
        if force_n is not None:
            self.set_grip_force(force_n)
        if self._coupled:
            self._coupled = False
            self._engine_set_coupling(False)
        self.advance(self.config.close_s)
        self._coupled = True
        self._engine_set_coupling(True)
        if not self.stopped:
            self.mark_reference()

    def lift_and_hold(self) -> None:
        """Lift the hand `lift_height_m` against gravity along a minimum-jerk path over `lift_s`, then hold."""
        self._require()
        g = self.gripper
        assert g is not None
        start = self._hand_offset.copy()
        t0 = self.sim_time_s
        c = self.config
        direction = g.lift_direction

        def path(t: np.ndarray) -> np.ndarray:
            return start[None, :] + c.lift_height_m * min_jerk((t - t0) / c.lift_s)[:, None] * direction[None, :]

        self.advance(c.lift_s, path)
        self.advance(c.hold_s)

    def apply_pulse(self, force_vector_n: np.ndarray, duration_s: float | None = None) -> float:
        """A constant force (N, world) on the CoM for `duration_s` (whole steps); returns the simulated duration."""
        d = self.config.pulse_s if duration_s is None else duration_s
        n = max(1, round(d / self.dt))
        steps = self.advance(n * self.dt, force_n=np.asarray(force_vector_n, dtype=float))
        return steps * self.dt

    def settle(self, seconds: float | None = None) -> None:
        self.advance(self.config.settle_s if seconds is None else seconds)

    # ---- monitoring -------------------------------------------------------------------------------------
    def _monitor(self) -> None:
        obj, g = self._require(), self.gripper
        assert g is not None
        pose_world = self._engine_object_pose()
        hand = self._engine_hand_pose()
        v, w = self._engine_object_velocity()
        in_hand = hand.inverse() * pose_world
        ref = self._reference
        moved = None if ref is None else pose_change(ref, in_hand, obj.com)[0]
        allowed = (self.config.gravity_m_s2 * self._gravity_steps * self.dt
                   + self._impulse_ns / self._mass_kg + self.config.speed_margin_m_s)
        reasons = health.assess(
            pose_world=pose_world, hand=hand, velocity=(v, w), fingertips=self._engine_fingertips(),
            contacts=self._engine_finger_contacts(), gripper=g, com=obj.com, moved_m=moved,
            allowed_speed_m_s=allowed, config=self.config,
        )
        if reasons:
            self._reasons = [f"t={self.sim_time_s:.3f} s: {r}" for r in reasons]
        elif moved is not None and moved > self.config.release_distance_m:
            self._released = True
