"""The one interface every physics engine implements (`Backend`), and the trial state it keeps.

A backend is a small set of engine primitives (build the scene, step it with per-step hand targets and an
optional force on the object, save/restore engine state, read poses, velocities and finger contacts). The
trial vocabulary the protocols use (close, lift and hold, pulse, settle, snapshot/restore, pose of the
object in the hand, health) is written once here on top of those primitives, so the protocols never
touch an engine API and every engine runs the identical sequence.

Conventions: SI units; world frame = the object's frame at the start of a trial; gravity along -z;
quaternions (x, y, z, w), scalar last. The value types (poses, settings, records) live in `poses` and
`records`; they are re-exported here, the contract's one import.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, TypeVar
from collections.abc import Callable

import numpy as np

from advgrasp_xsim.backends import health
from advgrasp_xsim.backends.collision import collision_pieces
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import Fingertip, GripperGeometry, build_gripper
from advgrasp_xsim.backends.poses import Pose, pose_change, quat_mul, quat_rotate
from advgrasp_xsim.backends.records import Disturbance, EngineSettings, FingerContact, TrialConfig, TrialResult
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject

__all__ = ["Backend", "Disturbance", "EngineSettings", "FingerContact", "Observation", "Pose", "Snapshot",
           "TrialConfig", "TrialResult", "TrialState", "min_jerk", "pose_change", "quat_mul", "quat_rotate"]

T = TypeVar("T")


# -------------------------------------------------------------------------------------------------- state
@dataclass
class TrialState:
    """The Python side of a trial: set fresh by `reset`, copied whole by `snapshot` and `restore`."""

    mass_kg: float
    steps: int = 0
    gravity_on: bool = False
    gravity_steps: int = 0
    grip_force_n: float = 0.0
    hand_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    coupled: bool = False
    #: the object's pose in the hand that release is judged against
    reference: Pose | None = None
    impulse_ns: float = 0.0
    released: bool = False
    reasons: list[str] = field(default_factory=list)

    def copy(self) -> TrialState:
        return replace(self, hand_offset_m=self.hand_offset_m.copy(), reasons=list(self.reasons))


@dataclass(frozen=True)
class Snapshot:
    """Everything needed to resume a trial: the engine's state plus the Python-side trial state."""

    engine_state: Any
    owner: int
    epoch: int
    state: TrialState


@dataclass(frozen=True)
class Observation:
    """What the engine shows at one instant (world frame): everything the health checks and the protocols read."""

    object_pose: Pose
    hand_pose: Pose
    #: the object's CoM linear (m/s) and angular (rad/s) velocity
    velocity: tuple[np.ndarray, np.ndarray]
    #: (n, 3) fingertip reference points (see FingerGeometry.tip_start_m)
    fingertips_m: np.ndarray
    contacts: list[FingerContact]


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
        self._epoch = 0
        self._closed = False
        self._state = TrialState(mass_kg=0.0)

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
    def _engine_observe(self) -> Observation:
        """Read the scene now (world frame): the object frame's pose, the hand frame's pose (the world frame at
        travel 0 and hand offset 0), the CoM's linear (m/s) and angular (rad/s) velocity, the fingertips'
        reference points (n, 3) and, per finger, the summed normal force on the object and deepest penetration."""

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
        return self._state.steps * self.dt

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.config.gravity_m_s2])

    def setup(self, obj: RigidObject, grasp: Grasp, contact_model: ContactModel, fingertip: Fingertip) -> None:
        """Build the scene for one object, grasp and fingertip kind; leaves it reset."""
        self.obj = obj
        self.contact_model = contact_model
        self.grasp = grasp
        self.pieces = collision_pieces(obj, grasp, fingertip)
        self.gripper = build_gripper(obj, grasp, fingertip, self.pieces.all_vertices(), self.pieces.all_triangles(),
                                     self.gravity_vector)
        self._place_hand(obj, grasp)
        self._engine_build(obj, self.gripper, self.pieces, contact_model)
        self.reset()

    def _place_hand(self, obj: RigidObject, grasp: Grasp) -> None:  # noqa: B027 - an optional hook, empty here
        """Hook for articulated hands (backends/robotiq): pose the hand for the grasp before the engine builds it."""

    def reset(self) -> None:
        """Fresh start: object at rest in its frame, fingers open, gravity off, no grip force, nominal mass."""
        obj = self._require()
        self._engine_reset()
        self._epoch += 1
        self._state = TrialState(mass_kg=obj.mass)
        self._apply_python_state()
        # Until closing ends, release is judged from the start pose: an object squeezed out of the hand while
        # the fingers close has failed to be grasped (a slip), it is not an ejection.
        self._state.reference = self.object_pose_in_hand()
        self._engine_set_coupling(False)

    def _require(self) -> RigidObject:
        if self.obj is None or self.gripper is None:
            raise RuntimeError("call setup() before running a trial")
        return self.obj

    def _apply_python_state(self) -> None:
        obj, st = self._require(), self._state
        self._engine_set_mass(st.mass_kg, obj.inertia * (st.mass_kg / obj.mass))
        self._engine_set_gravity(self.gravity_vector if st.gravity_on else np.zeros(3))
        self._engine_set_grip(st.grip_force_n, self.config.closing_speed_m_s)

    def set_grip_force(self, force_n: float) -> None:
        """Squeeze force per finger, N (force control: constant, never a position target)."""
        if not (math.isfinite(force_n) and force_n >= 0):
            raise UserError(f"grip force must be a finite non-negative number of newtons, got {force_n}")
        self._state.grip_force_n = float(force_n)
        self._engine_set_grip(self._state.grip_force_n, self.config.closing_speed_m_s)

    def set_mass(self, mass_kg: float) -> None:
        """Object mass, kg; the inertia scales with it (same shape, same density distribution)."""
        obj = self._require()
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise UserError(f"mass must be a positive number of kilograms, got {mass_kg}")
        self._state.mass_kg = float(mass_kg)
        self._engine_set_mass(self._state.mass_kg, obj.inertia * (self._state.mass_kg / obj.mass))

    def set_gravity(self, on: bool) -> None:
        self._state.gravity_on = bool(on)
        self._engine_set_gravity(self.gravity_vector if on else np.zeros(3))

    @property
    def grip_force_n(self) -> float:
        return self._state.grip_force_n

    @property
    def mass_kg(self) -> float:
        return self._state.mass_kg

    def snapshot(self) -> Snapshot:
        """The full trial state, engine and Python side (gravity flag, force, mass, hand target, time, health)."""
        self._require()
        return Snapshot(engine_state=self._engine_save(), owner=id(self), epoch=self._epoch, state=self._state.copy())

    def restore(self, snap: Snapshot) -> None:
        """Return exactly to a snapshot taken on this backend since its last reset (older ones raise ValueError)."""
        if snap.owner != id(self):
            raise ValueError("a snapshot can only be restored on the backend that took it")
        if snap.epoch != self._epoch:
            raise ValueError("this snapshot was taken before the last reset; take a new one")
        self._engine_restore(snap.engine_state)  # restores the engine's own coupling offsets too
        self._state = snap.state.copy()
        self._apply_python_state()

    def run_detached(self, snap: Snapshot, run: Callable[[], T]) -> T:
        """`run()` from exactly the state of `snap`; afterwards the backend is at the end of the run or, where an
        engine can run it on a throwaway copy of itself more cheaply than it restores (SAPIEN), still at the
        snapshot. For many runs from one snapshot whose results are all the caller keeps (MaxED)."""
        self.restore(snap)
        return run()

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
    def observe(self) -> Observation:
        """The scene now, in one read: poses, the object's velocity, fingertips and finger contacts."""
        return self._engine_observe()

    def object_pose(self) -> Pose:
        return self._engine_observe().object_pose

    def hand_pose(self) -> Pose:
        return self._engine_observe().hand_pose

    def object_pose_in_hand(self) -> Pose:
        """Pose of the object frame in the hand frame."""
        o = self._engine_observe()
        return o.hand_pose.inverse() * o.object_pose

    def finger_contacts(self) -> list[FingerContact]:
        return self._engine_observe().contacts

    @property
    def trial_state(self) -> TrialState:
        """A copy of the Python-side trial state (time, force, mass, hand offset, coupling, health)."""
        return self._state.copy()

    def health(self) -> list[str]:
        """Why the simulation went bad since the last reset (empty when it is fine)."""
        return list(self._state.reasons)

    def _invalid(self, reason: str) -> None:
        """Record why the simulation went bad now (engines add their own checks to `_monitor` with it)."""
        self._state.reasons.append(f"t={self.sim_time_s:.3f} s: {reason}")

    @property
    def released(self) -> bool:
        """The object fell out of the hand (a slip); the trial stopped early."""
        return self._state.released

    @property
    def stopped(self) -> bool:
        """No further stepping: the object left the hand or the simulation went bad."""
        return self._state.released or bool(self._state.reasons)

    def mark_reference(self) -> Pose:
        """Remember the object's pose in the hand now: release is judged against it."""
        ref = self._state.reference = self.object_pose_in_hand()
        return ref

    # ---- the trial vocabulary ---------------------------------------------------------------------------
    def advance(self, seconds: float, hand_path: Callable[[np.ndarray], np.ndarray] | None = None,
                force_n: np.ndarray | None = None) -> int:
        """Simulate `seconds` (whole steps) with the hand at `hand_path(t)` (world offset, t in sim seconds)
        or where it is, and an optional constant force on the CoM; checks health every check interval and
        stops early when the object leaves the hand or the run goes bad. Returns the steps simulated."""
        self._require()
        st = self._state
        total = max(0, round(seconds / self.dt))
        chunk = max(1, round(self.config.check_interval_s / self.dt))
        done = 0
        while done < total and not self.stopped:
            n = min(chunk, total - done)
            times = (st.steps + np.arange(1, n + 1)) * self.dt
            if hand_path is None:
                targets = np.repeat(st.hand_offset_m[None, :], n, axis=0)
            else:
                targets = np.asarray(hand_path(times), dtype=float).reshape(n, 3)
            self._engine_step(targets, force_n)
            st.hand_offset_m = targets[-1].copy()
            st.steps += n
            if st.gravity_on:
                st.gravity_steps += n
            if force_n is not None:
                st.impulse_ns += float(np.linalg.norm(force_n)) * n * self.dt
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
        if self._state.coupled:
            self._state.coupled = False
            self._engine_set_coupling(False)
        self.advance(self.config.close_s)
        self._state.coupled = True
        self._engine_set_coupling(True)
        if not self.stopped:
            self.mark_reference()

    def lift_and_hold(self) -> None:
        """Lift the hand `lift_height_m` against gravity along a minimum-jerk path over `lift_s`, then hold."""
        self._require()
        g = self.gripper
        assert g is not None
        start = self._state.hand_offset_m.copy()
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
        obj, g, st = self._require(), self.gripper, self._state
        assert g is not None
        o = self._engine_observe()
        in_hand = o.hand_pose.inverse() * o.object_pose
        moved = None if st.reference is None else pose_change(st.reference, in_hand, obj.com)[0]
        allowed = (self.config.gravity_m_s2 * st.gravity_steps * self.dt
                   + st.impulse_ns / st.mass_kg + self.config.speed_margin_m_s)
        reasons = health.assess(
            pose_world=o.object_pose, hand=o.hand_pose, velocity=o.velocity, fingertips=o.fingertips_m,
            contacts=o.contacts, gripper=g, com=obj.com, moved_m=moved, allowed_speed_m_s=allowed,
            config=self.config,
        )
        if reasons:
            st.reasons = [f"t={self.sim_time_s:.3f} s: {r}" for r in reasons]
        elif moved is not None and moved > self.config.release_distance_m:
            st.released = True
