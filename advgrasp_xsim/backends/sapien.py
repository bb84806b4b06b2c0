"""The SAPIEN backend: PhysX 5 on the CPU through SAPIEN 3, physics only (no renderer, no Vulkan needed).

Scene: the object is one rigid dynamic body with one convex collision shape per decomposed piece; its
mass, CoM and principal inertia are set explicitly from the watertight mesh (never from the hulls). The
hand is an articulation with a fixed root, three stiff position-driven slides (x, y, z) and one prismatic
finger per contact on the last slide; a prismatic joint moves along its joint frame's x axis, which is the
finger's closing direction. Each finger joint has a velocity drive whose force is capped at the grip force:
while closing it approaches at the closing speed, and once it presses on the object the drive saturates,
i.e. it pushes with exactly F (measured: mean normal force F to within 0.1 %). The fingers close on their
own and are coupled from the end of closing (their relative travel locked by PhysX fixed tendons).

Contact model mapping (PhysX's own rules, see docs/ENGINES.md "SAPIEN"):
- friction: SAPIEN 3.0.3 does not expose PhysX's friction combine mode, so every material keeps the
  default (average). Object and fingertips both get static = dynamic friction mu, hence every contact
  has exactly mu whatever the combine mode except multiply.
- torsion: PhysX adds a twisting-friction row only to a friction patch with a single anchor (one contact
  point, e.g. a sphere tip on a face). Its radius is r = max(min_patch_radius, sqrt(depth * patch_radius))
  and the twisting torque is limited to mu * r * f_n. With patch_radius 0 and min_patch_radius gamma / mu
  the limit is exactly gamma * f_n (measured: held at 1.00 x 2 gamma F, slips at 1.03 x). Pads make
  multi-point patches (two anchors); PhysX ignores the setting there and the twisting resistance comes
  from the patch itself.

Snapshot/restore: PhysX keeps contact caches (friction anchors, persistent manifolds) that SAPIEN cannot
save, so restoring poses and velocities alone (`pack`/`unpack`) continues slightly differently from the
original run (about 1e-6 m). The default restore therefore rebuilds the scene and replays the exact
command history since the last reset (deterministic, bit-identical, verified against the packed state),
which costs up to one trial's simulation; `restore="state"` trades that exactness for speed. A restore to a
snapshot the scene has not moved on from replays nothing, and `run_detached` (MaxED's many disturbances
from one settled hold) runs each disturbance in a forked copy of the process (`backends.forked`), so the
scene stays at the snapshot and no disturbance pays a replay.
"""

from __future__ import annotations

import importlib.metadata
import re
import warnings
from dataclasses import dataclass
from typing import Any, Literal, TypeVar
from collections.abc import Callable

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends import forked
from advgrasp_xsim.backends.base import Backend, EngineSettings, FingerContact, Observation, Pose, Snapshot
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject

try:
    with warnings.catch_warnings():
        # SAPIEN looks for a system libvulkan on import; physics never needs it.
        warnings.simplefilter("ignore")
        import sapien
        from sapien import physx
except ImportError as err:  # pragma: no cover - the registry checks first
    from advgrasp_xsim.backends.registry import not_installed_message

    raise UserError(not_installed_message("sapien")) from err

#: Collision groups (SAPIEN's word0 "type" / word1 "affinity"): the object meets fingers, fingers never meet each other.
_OBJECT_GROUP, _FINGER_GROUP = 1, 2
#: Rotations taking a prismatic joint's x axis to world x, y and z (the hand's three slides).
_SLIDE_ROTATIONS = (
    np.eye(3),
    np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
)
_SLIDE_INERTIA = 1e-3  # kg m^2; the slides only translate
_JOINT_RANGE_M = 1.0  # finger travel is not limited in practice (as in the other engines)
_HAND_RANGE_M = 10.0

T = TypeVar("T")


class SapienSettings(EngineSettings):
    """SAPIEN/PhysX settings used for every trial; see docs/ENGINES.md (SAPIEN) for why each value."""

    timestep_s: float = Field(1.0 / 500.0, gt=0, le=0.01, description="step; 1/500 s makes the 8 ms pulse 4 steps")
    solver: Literal["tgs", "pgs"] = Field("tgs", description="PhysX solver (TGS: temporal Gauss-Seidel)")
    position_iterations: int = Field(20, ge=1, le=255, description="solver position iterations (object and hand)")
    velocity_iterations: int = Field(1, ge=0, le=255, description="solver velocity iterations")
    pcm: bool = Field(True, description="persistent contact manifolds")
    friction_every_iteration: bool = Field(True, description="solve friction in every iteration")
    enhanced_determinism: bool = Field(False, description="PhysX enhanced determinism (not needed single-threaded)")
    contact_offset_m: float = Field(0.002, gt=0, description="distance at which contacts are generated")
    rest_offset_m: float = Field(0.0, ge=0, description="resting separation of the surfaces (0: touching)")
    torsion: Literal["min_patch_radius", "off"] = Field(
        "min_patch_radius", description="gamma -> min_patch_radius = gamma / mu, patch_radius = 0; off: no torsion")
    finger_drive_saturation: float = Field(
        0.01, gt=0, le=1, description="finger velocity drive reaches F when the finger is this fraction below "
                                      "the closing speed (drive damping = F / (fraction * speed))")
    hand_stiffness_n_m: float = Field(1e6, gt=0, description="stiffness of the hand's slide drives")
    hand_damping_n_s_m: float = Field(1e4, gt=0, description="damping of the hand's slide drives")
    coupling_stiffness_n_m: float = Field(1e5, gt=0, description="stiffness of the tendons that lock the fingers' "
                                                                 "relative travel after closing")
    coupling_damping_n_s_m: float = Field(1e3, ge=0, description="damping of those tendons")
    coupling_tolerance_m: float = Field(0.005, gt=0, description="coupled fingers' drift that counts as a "
                                                                  "solver failure when still growing")
    coupling_checks: int = Field(3, ge=1, description="consecutive health checks the drift must keep growing")
    restore: Literal["replay", "state"] = Field(
        "replay", description="replay: rebuild and replay the commands since reset (exact); "
                              "state: SAPIEN pack/unpack of poses and velocities (fast, not bit-exact)")


@dataclass(frozen=True)
class _State:
    """A saved SAPIEN state: the commands since reset (for an exact replay) and the packed engine state."""

    commands: tuple[tuple[Any, ...], ...]
    packed: bytes
    build: int
    generation: int
    last_target: np.ndarray
    slide_velocity: np.ndarray
    coupling_bad: int
    last_stretch: float
    offsets: np.ndarray | None


def _wxyz(rot: np.ndarray) -> list[float]:
    """SAPIEN quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    return [float(w), float(x), float(y), float(z)]


def _pose(p: Any) -> Pose:
    """The interface's Pose (quaternion x, y, z, w; float64) from a SAPIEN pose."""
    w, x, y, z = (float(c) for c in p.q)
    return Pose(np.asarray(p.p, dtype=float), np.array([x, y, z, w]))


def _box_inertia(mass: float, size: tuple[float, float, float]) -> list[float]:
    """Principal inertia (kg m^2) of a solid box: the finger body, the same for pad and point tips."""
    a, b, c = size
    return [mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0, mass * (a * a + b * b) / 12.0]


class SapienBackend(Backend):
    """Grasp trials in SAPIEN 3 (PhysX 5, CPU, single-threaded, no renderer)."""

    name = "sapien"
    package = "sapien"
    settings: SapienSettings

    def __init__(self, settings: SapienSettings | None = None, **kwargs: Any):
        super().__init__(settings=settings, **kwargs)
        self._scene: Any = None
        self._builds = 0
        self._generation = 0
        self._commands: list[tuple[Any, ...]] = []
        #: the saved state the scene is exactly at (nothing commanded since it was saved or replayed), else None
        self._live: _State | None = None
        #: run detached disturbances in a forked copy (exact, no replay); False: restore by replay each time
        self.fork_runs = forked.AVAILABLE

    @classmethod
    def default_settings(cls) -> SapienSettings:
        return SapienSettings()

    @property
    def version(self) -> str:
        try:
            v = importlib.metadata.version("sapien")
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            v = getattr(sapien, "__version__", "unknown")
        m = re.search(r"physx-(\d+(?:\.\d+)*)", physx.version())
        return f"sapien {v} (PhysX {m.group(1) if m else physx.version()})"

    # ---- building -----------------------------------------------------------------------------------------
    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        self._obj_data, self._gripper, self._pieces, self._cm = obj, gripper, pieces, cm
        # Principal inertia frame at the CoM: PhysX takes a diagonal inertia in the CoM-local pose.
        _, evecs = np.linalg.eigh(obj.inertia)
        if np.linalg.det(evecs) < 0:
            evecs[:, 0] = -evecs[:, 0]
        self._principal = evecs
        self._com = obj.com.copy()
        self._build_scene()

    def _build_scene(self) -> None:
        """A fresh PhysX scene: nothing cached from earlier runs, so every trial starts identically."""
        self._new_scene()
        self._builds += 1
        self._commands = []
        self._live = None
        self._grip: tuple[float, float] | None = None
        self._mass: tuple[float, bytes] | None = None
        self._gravity_vec = np.array([0.0, 0.0, -self.config.gravity_m_s2])
        self._gravity: bytes | None = None
        self._last_target = np.zeros(3)
        self._slide_velocity = np.zeros(3)
        self._coupling_bad = 0
        self._last_stretch = 0.0
        self._offsets: np.ndarray | None = None  # locked q_0 - q_k while coupled, None while uncoupled

    def _new_scene(self) -> None:
        """The PhysX system, object and hand (uncoupled), with nothing simulated yet."""
        s = self.settings
        self._scene = None  # release the previous scene first
        physx.set_scene_config(
            gravity=[0.0, 0.0, -self.config.gravity_m_s2], bounce_threshold=2.0, enable_pcm=s.pcm,
            enable_tgs=s.solver == "tgs", enable_ccd=False, enable_enhanced_determinism=s.enhanced_determinism,
            enable_friction_every_iteration=s.friction_every_iteration, cpu_workers=0)
        system = physx.PhysxCpuSystem()
        system.timestep = s.timestep_s
        self._system = system
        self._scene = sapien.Scene([system])
        self._material = physx.PhysxMaterial(self._cm.mu, self._cm.mu, 0.0)
        self._build_object()
        self._build_hand()

    def _shape_setup(self, shape: Any, group: int, affinity: int) -> None:
        s = self.settings
        shape.set_collision_groups([group, affinity, 0, 0])
        shape.set_contact_offset(s.contact_offset_m)
        shape.set_rest_offset(s.rest_offset_m)

    def _build_object(self) -> None:
        s = self.settings
        body = physx.PhysxRigidDynamicComponent()
        for i, (v, _f) in enumerate(self._pieces.hulls):
            try:
                shape = physx.PhysxCollisionShapeConvexMesh(np.ascontiguousarray(v, dtype=np.float32),
                                                            [1.0, 1.0, 1.0], self._material)
            except RuntimeError as err:
                raise UserError(f"{self._obj_data.name}: PhysX could not cook convex piece {i} ({err})") from None
            self._shape_setup(shape, _OBJECT_GROUP, _FINGER_GROUP)
            shape.set_patch_radius(0.0)
            shape.set_min_patch_radius(0.0)
            body.attach(shape)
        body.set_linear_damping(0.0)
        body.set_angular_damping(0.0)
        body.set_sleep_threshold(0.0)  # never sleep: a sleeping object would ignore a later pulse
        body.set_solver_position_iterations(s.position_iterations)
        body.set_solver_velocity_iterations(s.velocity_iterations)
        entity = sapien.Entity()
        entity.name = "object"
        entity.add_component(body)
        entity.set_pose(sapien.Pose())
        self._scene.add_entity(entity)
        self._body = body

    def _add_articulation(self, links: list[Any], root: Any, slides: list[Any]) -> Any:
        """Add the hand's links (undamped, one entity each) to the scene and set up its articulation: solver
        iterations, no sleeping, the slides' stiff drives at offset 0 (shared with the articulated Robotiq hand)."""
        s = self.settings
        for k, link in enumerate(links):
            link.set_linear_damping(0.0)
            link.set_angular_damping(0.0)
            e = sapien.Entity()
            e.name = f"hand_{k}"
            e.add_component(link)
            self._scene.add_entity(e)
        art = root.articulation
        art.set_solver_position_iterations(s.position_iterations)
        art.set_solver_velocity_iterations(s.velocity_iterations)
        art.set_sleep_threshold(0.0)
        for link in slides:
            link.joint.set_drive_properties(s.hand_stiffness_n_m, s.hand_damping_n_s_m, 1e9, "force")
            link.joint.set_drive_target(0.0)
            link.joint.set_drive_velocity_target(0.0)
        return art

    def _build_hand(self) -> None:
        s, g, cm = self.settings, self._gripper, self._cm
        root = physx.PhysxArticulationLinkComponent(None)
        root.set_mass(g.hand_mass_kg)
        root.set_inertia([_SLIDE_INERTIA] * 3)
        links = [root]
        slides = []
        parent = root
        for _ in range(3):
            link = physx.PhysxArticulationLinkComponent(parent)
            link.set_mass(g.hand_mass_kg / 3.0)
            link.set_inertia([_SLIDE_INERTIA] * 3)
            links.append(link)
            slides.append(link)
            parent = link
        w, length, t = g.pad_size_m
        r = g.point_radius_m
        fingers = []
        for _ in g.fingers:
            link = physx.PhysxArticulationLinkComponent(slides[-1])
            if g.fingertip == "pad":
                shape = physx.PhysxCollisionShapeBox([t / 2, w / 2, length / 2], self._material)
                centre = [-t / 2, 0.0, 0.0]
            else:
                shape = physx.PhysxCollisionShapeSphere(r, self._material)
                centre = [-r, 0.0, 0.0]
            shape.set_local_pose(sapien.Pose(centre))
            self._shape_setup(shape, _FINGER_GROUP, _OBJECT_GROUP)
            if s.torsion == "min_patch_radius":
                shape.set_patch_radius(0.0)
                shape.set_min_patch_radius(cm.gamma / cm.mu)
            else:
                shape.set_patch_radius(0.0)
                shape.set_min_patch_radius(0.0)
            link.attach(shape)
            link.set_mass(g.finger_mass_kg)
            link.set_cmass_local_pose(sapien.Pose(centre))
            link.set_inertia(_box_inertia(g.finger_mass_kg, (t, w, length)))
            links.append(link)
            fingers.append(link)
        root.joint.type = "fixed"
        for link, rot in zip(slides, _SLIDE_ROTATIONS):
            q = _wxyz(rot)
            link.joint.type = "prismatic"
            link.joint.pose_in_parent = sapien.Pose([0.0, 0.0, 0.0], q)
            link.joint.pose_in_child = sapien.Pose([0.0, 0.0, 0.0], q)  # slides keep the world orientation
            link.joint.limit = [[-_HAND_RANGE_M, _HAND_RANGE_M]]
        for link, f in zip(fingers, g.fingers):
            link.joint.type = "prismatic"
            # joint frame x = closing direction; the link frame is the joint frame (origin = tip reference point)
            link.joint.pose_in_parent = sapien.Pose(f.tip_start_m.tolist(), _wxyz(f.rotation()))
            link.joint.pose_in_child = sapien.Pose()
            link.joint.limit = [[-_JOINT_RANGE_M, _JOINT_RANGE_M]]
        art = self._add_articulation(links, root, slides)
        self._art, self._links, self._slides, self._fingers = art, links, slides, fingers
        self._slide_joints = [link.joint for link in slides]
        for k, link in enumerate(links):
            link.joint.set_name(f"joint_{k}")
        names = [j.get_name() for j in art.get_active_joints()]
        self._finger_dofs = np.array([names.index(link.joint.get_name()) for link in fingers])

    # ---- commands (logged so that a restore can replay them exactly) ------------------------------------
    def _apply(self, cmd: tuple[Any, ...]) -> None:
        kind = cmd[0]
        if kind == "grip":
            _, force_n, speed = cmd
            damping = force_n / (self.settings.finger_drive_saturation * speed)
            for link in self._fingers:
                link.joint.set_drive_properties(0.0, damping, force_n, "force")
                link.joint.set_drive_velocity_target(speed)
        elif kind == "mass":
            _, mass_kg, inertia = cmd
            diag = np.einsum("ji,jk,ki->i", self._principal, inertia, self._principal)
            self._body.set_mass(mass_kg)
            self._body.set_cmass_local_pose(sapien.Pose(self._com.tolist(), _wxyz(self._principal)))
            self._body.set_inertia(diag.tolist())
        elif kind == "gravity":
            on = cmd[1]
            self._body.set_disable_gravity(not on)
            for link in self._links:
                link.set_disable_gravity(not on)
        elif kind == "couple":
            self._couple(cmd[1])
        elif kind == "step":
            _, targets, force = cmd
            self._step(targets, force)
        else:  # pragma: no cover
            raise ValueError(f"unknown command {kind!r}")

    def _finger_travel(self) -> np.ndarray:
        """Each finger's joint travel (m) along its closing direction."""
        return np.asarray(self._art.get_qpos(), dtype=float)[self._finger_dofs]

    def _couple(self, on: bool) -> None:
        """Lock (or free) the fingers' relative travel where it is now.

        Locking adds one PhysX fixed tendon per finger k > 0 with length q_0 - q_k and that length as its rest
        length (stiffness `coupling_stiffness_n_m`). PhysX cannot remove a tendon, so freeing them moves the
        state (SAPIEN pack/unpack) into a rebuilt scene without tendons; the protocols never need this (a
        trial couples once, after closing), and it is deterministic, so replays stay exact.
        """
        if on:
            if self._offsets is not None:
                return
            q = self._finger_travel()
            self._offsets = q[0] - q[1:]
            s = self.settings
            for link, rest in zip(self._fingers[1:], self._offsets):
                # the first link of a tendon is its root (coefficient unused); length = q_0 - q_k
                self._art.create_fixed_tendon([self._slides[-1], self._fingers[0], link], [0.0, 1.0, -1.0],
                                              [0.0, 1.0, -1.0], rest_length=float(rest),
                                              stiffness=s.coupling_stiffness_n_m, damping=s.coupling_damping_n_s_m)
            return
        if self._offsets is None:
            return
        packed = self._system.pack()
        self._new_scene()
        for cmd in self._settings_commands():
            self._apply(cmd)
        self._system.unpack(packed)
        self._offsets = None

    def _settings_commands(self) -> list[tuple[Any, ...]]:
        """The latest grip, mass and gravity commands: what a rebuilt scene needs besides the packed state."""
        latest: dict[str, tuple[Any, ...]] = {}
        for cmd in self._commands:
            if cmd[0] in ("grip", "mass", "gravity"):
                latest[cmd[0]] = cmd
        return list(latest.values())

    def _command(self, cmd: tuple[Any, ...]) -> None:
        self._apply(cmd)
        self._commands.append(cmd)
        self._live = None

    def _step(self, targets: np.ndarray, force: np.ndarray | None) -> None:
        dt = self.settings.timestep_s
        f32 = None if force is None else np.asarray(force, dtype=np.float32)
        zero = np.zeros(3, dtype=np.float32)
        # Which slide targets change at which step, worked out for the whole chunk at once (cheap per step).
        prev = np.vstack([self._last_target[None, :], targets[:-1]])
        changed = (targets != prev).tolist()
        rows = targets.tolist()
        vels = ((targets - prev) / dt).tolist()
        moving = [bool(v) for v in self._slide_velocity]
        for k in range(len(rows)):
            ch = changed[k]
            if any(ch) or any(moving):
                for axis in range(3):
                    if ch[axis] or moving[axis]:
                        joint = self._slide_joints[axis]
                        joint.set_drive_target(rows[k][axis])
                        joint.set_drive_velocity_target(vels[k][axis])  # 0 once the hand is at rest
                moving = [bool(v) for v in vels[k]]
            if f32 is not None:
                self._body.add_force_torque(f32, zero, "force")  # at the CoM; cleared after the step
            self._scene.step()
        if len(rows):
            self._last_target = targets[-1].copy()
            self._slide_velocity = np.asarray(vels[-1], dtype=float) if any(moving) else np.zeros(3)

    # ---- primitives ---------------------------------------------------------------------------------------
    def _engine_reset(self) -> None:
        self._generation += 1  # snapshots of the previous trial are refused from now on (as in every engine)
        self._build_scene()

    def _engine_set_grip(self, force_n: float, closing_speed_m_s: float) -> None:
        key = (float(force_n), float(closing_speed_m_s))
        if key != self._grip:  # unchanged settings are not re-applied: a restore must not disturb the state
            self._grip = key
            self._command(("grip", *key))

    def _engine_set_mass(self, mass_kg: float, inertia_kg_m2: np.ndarray) -> None:
        inertia = np.array(inertia_kg_m2, dtype=float)
        key = (float(mass_kg), inertia.tobytes())
        if key != self._mass:
            self._mass = key
            self._command(("mass", float(mass_kg), inertia))

    def _engine_set_gravity(self, gravity_m_s2: np.ndarray) -> None:
        g = np.asarray(gravity_m_s2, dtype=float)
        on = bool(np.any(g != 0.0))
        if on and not np.allclose(g, self._gravity_vec, rtol=0, atol=1e-12):
            raise ValueError(f"the SAPIEN backend switches gravity between off and {self._gravity_vec.tolist()} "
                             f"(the trial configuration's); got {g.tolist()}")
        key = g.tobytes()
        if key != self._gravity:
            self._gravity = key
            self._command(("gravity", on))

    def _engine_set_coupling(self, coupled: bool) -> None:
        if coupled != (self._offsets is not None):
            self._command(("couple", bool(coupled)))

    def _engine_step(self, hand_targets_m: np.ndarray, force_n: np.ndarray | None) -> None:
        targets = np.array(hand_targets_m, dtype=float).reshape(-1, 3)
        force = None if force_n is None else np.array(force_n, dtype=float).reshape(3)
        self._command(("step", targets, force))

    def _engine_save(self) -> _State:
        st = _State(commands=tuple(self._commands), packed=bytes(self._system.pack()), build=self._builds,
                    generation=self._generation,
                    last_target=self._last_target.copy(), slide_velocity=self._slide_velocity.copy(),
                    coupling_bad=self._coupling_bad, last_stretch=self._last_stretch,
                    offsets=None if self._offsets is None else self._offsets.copy())
        self._live = st
        return st

    def _engine_restore(self, state: Any) -> None:
        if not isinstance(state, _State):
            raise ValueError("not a SAPIEN backend state")
        if state.generation != self._generation:
            raise ValueError("this snapshot belongs to a trial that has since been reset")
        if self.settings.restore == "state":
            if (state.offsets is None) != (self._offsets is None):
                raise ValueError("restore='state' cannot change whether the fingers are coupled; use 'replay'")
            if state.build != self._builds:
                raise ValueError("restore='state' needs the scene the snapshot was taken in; it has been "
                                 "rebuilt (reset) since")
            # Poses, velocities and drive targets come back with the packed state; grip, mass and gravity are
            # re-applied by the base class from its Python-side snapshot (only where they differ).
            self._system.unpack(state.packed)
            self._commands = list(state.commands)
        else:
            if state is not self._live:  # the scene has moved on: rebuild it and replay up to the snapshot
                self._build_scene()
                for cmd in state.commands:
                    self._command(cmd)
                self._sync_keys()
            if bytes(self._system.pack()) != state.packed:
                raise RuntimeError("SAPIEN replay did not reproduce the saved state exactly (non-deterministic run)")
            self._live = state
        self._last_target = state.last_target.copy()
        self._slide_velocity = state.slide_velocity.copy()
        self._coupling_bad = state.coupling_bad
        self._last_stretch = state.last_stretch

    def run_detached(self, snap: Snapshot, run: Callable[[], T]) -> T:
        """Restore (a replay only when the scene has moved on from the snapshot), then `run()` in a forked copy:
        the scene stays at the snapshot, so the next run from it replays nothing either. Bit-identical to
        restoring by replay; only with `restore="replay"` (a `state` restore is not exact to begin with)."""
        if not (self.fork_runs and self.settings.restore == "replay"):
            return super().run_detached(snap, run)
        self.restore(snap)
        return forked.call_in_fork(run)

    def _sync_keys(self) -> None:
        """After a replay the remembered settings are those of the replayed commands (already set)."""
        for cmd in self._commands:
            if cmd[0] == "grip":
                self._grip = (cmd[1], cmd[2])
            elif cmd[0] == "mass":
                self._mass = (cmd[1], np.asarray(cmd[2], dtype=float).tobytes())
            elif cmd[0] == "gravity":
                self._gravity = (self._gravity_vec if cmd[1] else np.zeros(3)).tobytes()

    # ---- SAPIEN-specific health --------------------------------------------------------------------------
    def _coupling_stretch(self) -> float:
        """How far (m) the coupled fingers' relative travel has moved from where it was locked (0 if rigid)."""
        if self._offsets is None or len(self._offsets) == 0:
            return 0.0
        q = self._finger_travel()
        return float(np.max(np.abs((q[0] - q[1:]) - self._offsets)))

    def _monitor(self) -> None:
        """The engine-neutral checks, plus one PhysX failure they cannot see.

        Squeezing far beyond what the solver converges for (about 2 kN per finger with 20 iterations on the
        1 kg box) makes TGS push the clamp through the object at about the closing speed: the coupled
        fingers' relative travel drifts steadily and the object would be carried out of the hand and counted
        as a slip. A stretch beyond `coupling_tolerance_m` that is still growing at `coupling_checks`
        consecutive checks is reported as invalid. A static load only stretches the tendons to a constant
        length, and a legitimate 3 kN axial pulse stretches them past 5 mm for only 4 steps.
        """
        super()._monitor()
        if self.health():
            return
        stretch = self._coupling_stretch()
        growing = stretch > self.settings.coupling_tolerance_m and stretch > self._last_stretch + 1e-4
        self._coupling_bad = self._coupling_bad + 1 if growing else 0
        self._last_stretch = stretch
        if self._coupling_bad >= self.settings.coupling_checks:
            self._invalid(f"the coupled fingers' relative travel keeps drifting ({stretch * 1000:.1f} mm): PhysX did "
                          "not converge on the squeeze (grip force too high for these solver settings)")

    def _engine_observe(self) -> Observation:
        return Observation(object_pose=self._engine_object_pose(), hand_pose=self._engine_hand_pose(),
                           velocity=self._engine_object_velocity(), fingertips_m=self._engine_fingertips(),
                           contacts=self._engine_finger_contacts())

    def _engine_object_pose(self) -> Pose:
        return _pose(self._body.entity.pose)

    def _engine_object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(self._body.get_linear_velocity(), dtype=float),
                np.asarray(self._body.get_angular_velocity(), dtype=float))

    def _engine_hand_pose(self) -> Pose:
        return _pose(self._slides[-1].entity.pose)

    def _engine_fingertips(self) -> np.ndarray:
        return np.array([link.entity.pose.p for link in self._fingers], dtype=float)

    def _engine_finger_contacts(self) -> list[FingerContact]:
        n = len(self._fingers)
        force = np.zeros(n)
        depth = np.zeros(n)
        which = {id(link): i for i, link in enumerate(self._fingers)}
        dt = self.settings.timestep_s
        for c in self._system.get_contacts():
            b0, b1 = c.bodies
            other = b1 if b0 is self._body else (b0 if b1 is self._body else None)
            i = None if other is None else which.get(id(other))
            if i is None:
                continue
            for p in c.points:
                force[i] += abs(float(np.dot(p.impulse, p.normal))) / dt
                depth[i] = max(depth[i], -float(p.separation))
        return [FingerContact(normal_force_n=float(f), penetration_m=float(d)) for f, d in zip(force, depth)]

    def _engine_close(self) -> None:
        self._scene = None
        self._system = None
