"""The PyBullet backend (the engine the method was published with).

Scene: the object is a free multibody (convex hull or CoACD hulls, mass properties from the mesh set
explicitly); the hand is a fixed-base multibody with three stiff position-driven slides (x, y, z) and one
prismatic finger per contact on the last slide. Each finger is driven by a velocity motor whose force is
capped at the grip force: while closing the fingers approach at the closing speed, and once they press on
the object the motor saturates, i.e. pushes with exactly F (force control). After closing, gear
constraints couple the fingers (their relative travel is locked: they move on together).

Friction follows PyBullet's mixing rules (measured, see shared engine notes): lateral friction of a
contact is the product of the two bodies' values and spinning friction mixes as s_a mu_b + mu_a s_b. So the
object gets lateral 1 and spinning 0, the fingers lateral mu and spinning gamma: every finger contact then
has friction mu and torsional friction length gamma (m). All settings are in `PyBulletSettings` and
docs/ENGINES.md.
"""

from __future__ import annotations

import importlib.metadata
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends.base import Backend, EngineSettings, FingerContact, Observation, Pose
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject

from advgrasp_xsim.backends.quiet import silenced_c_output

try:
    with silenced_c_output():  # the "pybullet build time" banner is printf'ed at import
        import pybullet as pb
except ImportError as err:  # pragma: no cover - the registry checks first
    from advgrasp_xsim.backends.registry import not_installed_message

    raise UserError(not_installed_message("pybullet")) from err

N_SLIDES = 3  # hand joints 0..2 are the x, y, z slides; fingers follow
#: PyBullet refuses a convex mesh of more than about 2**17 vertices ("createCollisionShape failed", measured:
#: 70,000 pass, 140,000 fail) and its contact queries slow down linearly in the vertex count, so a hull with more
#: vertices than this is decimated first (MuJoCo and SAPIEN take the full hull).
MAX_HULL_VERTICES = 8192
#: The largest surface deviation (m) the decimation may introduce, measured; beyond it a clear error instead.
HULL_TOLERANCE_M = 0.0005


def _outside_distance(points: np.ndarray, hull_vertices: np.ndarray, hull_faces: np.ndarray,
                      normals: np.ndarray, k: int = 8) -> float:
    """Largest distance of `points` outside a convex hull (0 when all lie inside), from the planes of the hull
    faces around each point's k nearest hull vertices (the face a nearby point lies outside of is one of them)."""
    from scipy.spatial import cKDTree

    offsets = np.einsum("ij,ij->i", normals, hull_vertices[hull_faces[:, 0]])
    # vertex -> incident faces, padded to a rectangle (-1 = none)
    order = np.argsort(hull_faces.ravel(), kind="stable")
    owner = np.repeat(np.arange(len(hull_faces)), 3)[order]
    counts = np.bincount(hull_faces.ravel(), minlength=len(hull_vertices))
    width = int(counts.max())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    incident = np.full((len(hull_vertices), width), -1, dtype=np.int64)
    col = np.arange(len(order)) - np.repeat(starts, counts)
    incident[np.repeat(np.arange(len(hull_vertices)), counts), col] = owner
    _, near = cKDTree(hull_vertices).query(points, k=min(k, len(hull_vertices)))
    worst = 0.0
    for i in range(0, len(points), 8192):
        cand = incident[near[i:i + 8192]].reshape(len(near[i:i + 8192]), -1)
        valid = cand >= 0
        c = np.where(valid, cand, 0)
        dist = np.einsum("pcj,pj->pc", normals[c], points[i:i + 8192]) - offsets[c]
        worst = max(worst, float(np.where(valid, dist, -np.inf).max(initial=0.0)))
    return worst


def fit_hull(vertices: np.ndarray, faces: np.ndarray, label: str,
             max_vertices: int = MAX_HULL_VERTICES, tol_m: float = HULL_TOLERANCE_M) -> tuple[np.ndarray, np.ndarray]:
    """A convex hull PyBullet accepts: unchanged with at most `max_vertices` vertices, else the hull of a subset
    of its own vertices (one per cell of the finest grid that gets under the limit), so it lies inside the
    original; the largest distance of a dropped vertex outside it is measured and must be <= `tol_m`."""
    v = np.asarray(vertices, dtype=float)
    if len(v) <= max_vertices:
        return v, faces
    import trimesh

    lo = v.min(axis=0)
    diag = float(np.linalg.norm(v.max(axis=0) - lo))
    pitch = diag * 1e-3
    while pitch < diag:
        cell = np.floor((v - lo) / pitch).astype(np.int64)  # < 1001 per axis
        _, keep = np.unique((cell[:, 0] * 2048 + cell[:, 1]) * 2048 + cell[:, 2], return_index=True)
        if len(keep) <= max_vertices:
            hull = trimesh.convex.convex_hull(v[np.sort(keep)])
            if len(hull.vertices) <= max_vertices:
                hv, hf = np.asarray(hull.vertices, dtype=float), np.asarray(hull.faces, dtype=np.int64)
                deviation = _outside_distance(v, hv, hf, np.asarray(hull.face_normals, dtype=float))
                if deviation <= tol_m:
                    return hv, hf
                break
        pitch *= 1.25
    raise UserError(f"{label}: its collision hull has {len(v):,} vertices; PyBullet takes at most {max_vertices:,} "
                    f"here and reducing them would move the surface by more than {tol_m * 1000:g} mm; decimate "
                    "the mesh or use the mujoco or sapien engine")


class PyBulletSettings(EngineSettings):
    """PyBullet settings used for every trial; see docs/ENGINES.md for why each value."""

    timestep_s: float = Field(1.0 / 250.0, gt=0, le=0.01,
                              description="step; 1/250 s makes the 8 ms pulse 2 whole steps")
    solver_iterations: int = Field(50, ge=1, le=1000, description="sequential-impulse iterations per step")
    cone_friction: bool = Field(True, description="enableConeFriction (true Coulomb cone, not a pyramid)")
    contact_stiffness_n_m: float | None = Field(1e5, gt=0, description="fingertip contact stiffness; None: rigid")
    contact_damping_n_s_m: float | None = Field(300.0, gt=0, description="fingertip contact damping; None: rigid")
    collision_margin_m: float = Field(0.0005, ge=0, description="collision margin of the object's hulls")
    hand_drive_force_n: float = Field(1e5, gt=0, description="max force of the hand's position-driven slides")
    hand_position_gain: float = Field(0.5, gt=0, le=1, description="position gain of the slide motors")
    coupling_force_n: float = Field(1e4, gt=0, description="max force of the finger coupling (gear) constraints")
    coupling_erp: float = Field(0.2, gt=0, le=1, description="error reduction of the finger coupling")
    rebuild_per_trial: bool = Field(True, description="reset by rebuilding the world (True) or restoring its "
                                                      "initial saved state (False)")


class PyBulletBackend(Backend):
    """Grasp trials in PyBullet (DIRECT mode, no GUI)."""

    name = "pybullet"
    package = "pybullet"
    settings: PyBulletSettings

    def __init__(self, settings: PyBulletSettings | None = None, **kwargs: Any):
        super().__init__(settings=settings, **kwargs)
        self._cid = pb.connect(pb.DIRECT)
        self._tmp = tempfile.TemporaryDirectory(prefix="advgrasp_pb_")
        self._piece_files: list[str] = []
        self._generation = 0
        self._states: list[int] = []

    @classmethod
    def default_settings(cls) -> PyBulletSettings:
        return PyBulletSettings()

    @property
    def version(self) -> str:
        try:
            v = importlib.metadata.version("pybullet")
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            v = f"api {pb.getAPIVersion()}"
        return f"pybullet {v}"

    # ---- building -----------------------------------------------------------------------------------------
    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        self._obj_data = obj
        self._gripper = gripper
        self._cm = cm
        self._pieces = pieces
        self._hulls = [fit_hull(v, f, obj.name) for v, f in pieces.hulls]
        # Principal inertia frame at the CoM: PyBullet takes a diagonal inertia in that frame.
        evals, evecs = np.linalg.eigh(obj.inertia)
        if np.linalg.det(evecs) < 0:
            evecs[:, 0] = -evecs[:, 0]
        self._principal = evecs
        self._inertial_quat = Rotation.from_matrix(evecs).as_quat()
        self._com = obj.com.copy()
        if len(self._hulls) > 1:
            # One OBJ file, one object ("o") per piece: PyBullet makes a compound of one convex hull per object.
            # (createCollisionShapeArray keeps only the first 16 shapes and drops the rest without a word.)
            path = Path(self._tmp.name) / f"pieces_{self._generation:04d}.obj"
            lines: list[str] = []
            offset = 1
            for i, (v, f) in enumerate(self._hulls):
                lines.append(f"o piece{i:03d}")
                lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in v]
                lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in f]
                offset += len(v)
            path.write_text("\n".join(lines) + "\n")
            self._piece_files = [str(path)]
        self._build_world()

    def _build_world(self) -> None:
        c, s = self._cid, self.settings
        pb.resetSimulation(physicsClientId=c)
        self._states = []
        self._generation += 1
        pb.setTimeStep(s.timestep_s, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSolverIterations=s.solver_iterations, enableConeFriction=int(s.cone_friction),
                                     deterministicOverlappingPairs=1, numSubSteps=0, physicsClientId=c)
        pb.setGravity(0, 0, 0, physicsClientId=c)
        self._build_object()
        self._build_hand()
        self._last_target, self._last_velocity = np.zeros(3), np.zeros(3)
        self._initial_state = pb.saveState(physicsClientId=c)

    def _build_object(self) -> None:
        c = self._cid
        try:
            with silenced_c_output():  # its b3Warning lines go to the terminal; the error below says it in one line
                if self._piece_files:
                    col = pb.createCollisionShape(pb.GEOM_MESH, fileName=self._piece_files[0], physicsClientId=c)
                else:
                    col = pb.createCollisionShape(pb.GEOM_MESH, vertices=self._hulls[0][0].tolist(),
                                                  physicsClientId=c)
        except pb.error:
            col = -1
        if col < 0:
            raise UserError(f"{self._obj_data.name}: PyBullet could not create its collision shape")
        self._body = pb.createMultiBody(baseMass=self._obj_data.mass, baseCollisionShapeIndex=col,
                                        basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1],
                                        baseInertialFramePosition=self._com.tolist(),
                                        baseInertialFrameOrientation=self._inertial_quat.tolist(), physicsClientId=c)
        pb.changeDynamics(self._body, -1, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                          restitution=0.0, linearDamping=0.0, angularDamping=0.0,
                          collisionMargin=self.settings.collision_margin_m,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=c)
        self._engine_set_mass(self._obj_data.mass, self._obj_data.inertia)

    def _build_hand(self) -> None:
        c, g, s = self._cid, self._gripper, self.settings
        w, length, t = g.pad_size_m
        r = g.point_radius_m
        if g.fingertip == "pad":
            tip = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[t / 2, w / 2, length / 2],
                                          collisionFramePosition=[-t / 2, 0, 0], physicsClientId=c)
            tip_offset = [-t / 2, 0, 0]
        else:
            tip = pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, collisionFramePosition=[-r, 0, 0],
                                          physicsClientId=c)
            tip_offset = [-r, 0, 0]
        n = g.n_fingers
        slide_mass = g.hand_mass_kg / N_SLIDES
        masses = [slide_mass] * N_SLIDES + [g.finger_mass_kg] * n
        shapes = [-1] * N_SLIDES + [tip] * n
        positions = [[0, 0, 0]] * N_SLIDES + [f.tip_start_m.tolist() for f in g.fingers]
        orientations = [[0, 0, 0, 1]] * N_SLIDES + [Rotation.from_matrix(f.rotation()).as_quat().tolist()
                                                     for f in g.fingers]
        inertial = [[0, 0, 0]] * N_SLIDES + [tip_offset] * n
        parents = [0, 1, 2] + [N_SLIDES] * n
        axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]] + [[1, 0, 0]] * n
        self._hand = pb.createMultiBody(
            baseMass=0, basePosition=[0, 0, 0], linkMasses=masses, linkCollisionShapeIndices=shapes,
            linkVisualShapeIndices=[-1] * len(masses), linkPositions=positions, linkOrientations=orientations,
            linkInertialFramePositions=inertial, linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(masses),
            linkParentIndices=parents, linkJointTypes=[pb.JOINT_PRISMATIC] * len(masses), linkJointAxis=axes,
            physicsClientId=c)
        self._fingers = list(range(N_SLIDES, N_SLIDES + n))
        for j in range(N_SLIDES + n):
            pb.changeDynamics(self._hand, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=c)
            pb.setJointMotorControl2(self._hand, j, pb.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=c)
        for j in self._fingers:
            kw: dict[str, float] = {}
            if s.contact_stiffness_n_m is not None and s.contact_damping_n_s_m is not None:
                kw = {"contactStiffness": s.contact_stiffness_n_m, "contactDamping": s.contact_damping_n_s_m}
            pb.changeDynamics(self._hand, j, lateralFriction=self._cm.mu, spinningFriction=self._cm.gamma,
                              rollingFriction=0.0, restitution=0.0, physicsClientId=c, **kw)
            # (passing collisionMargin for a link makes PyBullet 3.2.7 silently ignore the whole call)
        self._gears = []
        for j in self._fingers[1:]:
            gear = pb.createConstraint(self._hand, self._fingers[0], self._hand, j, jointType=pb.JOINT_GEAR,
                                       jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0],
                                       childFramePosition=[0, 0, 0], physicsClientId=c)
            self._gears.append(gear)
        self._offsets = np.zeros(len(self._gears))
        self._gears_on = False
        self._apply_coupling()
        self._drive_hand(np.zeros(3), np.zeros(3))

    def _apply_coupling(self) -> None:
        """Gear constraints finger 0 <-> finger k: ratio -1 holds q_0 - q_k at the stored offset (PyBullet's
        convention, measured); max force 0 switches the coupling off."""
        s = self.settings
        for gear, off in zip(self._gears, self._offsets):
            pb.changeConstraint(gear, gearRatio=-1, maxForce=s.coupling_force_n if self._gears_on else 0.0,
                                erp=s.coupling_erp, relativePositionTarget=float(off), physicsClientId=self._cid)

    def _engine_set_coupling(self, coupled: bool) -> None:
        if coupled:
            q = [pb.getJointState(self._hand, j, physicsClientId=self._cid)[0] for j in self._fingers]
            self._offsets = np.array([q[0] - qk for qk in q[1:]])
        self._gears_on = coupled
        self._apply_coupling()

    def _drive_hand(self, target: np.ndarray, velocity: np.ndarray) -> None:
        s = self.settings
        pb.setJointMotorControlArray(self._hand, [0, 1, 2], pb.POSITION_CONTROL, targetPositions=target.tolist(),
                                     targetVelocities=velocity.tolist(), forces=[s.hand_drive_force_n] * 3,
                                     positionGains=[s.hand_position_gain] * 3, velocityGains=[1.0] * 3,
                                     physicsClientId=self._cid)

    # ---- primitives ---------------------------------------------------------------------------------------
    def _engine_reset(self) -> None:
        if self.settings.rebuild_per_trial:
            self._build_world()
        else:
            pb.restoreState(self._initial_state, physicsClientId=self._cid)
            self._last_target, self._last_velocity = np.zeros(3), np.zeros(3)
            self._drive_hand(self._last_target, self._last_velocity)
            self._offsets, self._gears_on = np.zeros(len(self._gears)), False
            self._apply_coupling()

    def _engine_set_grip(self, force_n: float, closing_speed_m_s: float) -> None:
        n = len(self._fingers)
        pb.setJointMotorControlArray(self._hand, self._fingers, pb.VELOCITY_CONTROL,
                                     targetVelocities=[closing_speed_m_s] * n, forces=[force_n] * n,
                                     physicsClientId=self._cid)

    def _engine_set_mass(self, mass_kg: float, inertia_kg_m2: np.ndarray) -> None:
        diag = np.einsum("ji,jk,ki->i", self._principal, inertia_kg_m2, self._principal)
        pb.changeDynamics(self._body, -1, mass=mass_kg, localInertiaDiagonal=diag.tolist(), physicsClientId=self._cid)

    def _engine_set_gravity(self, gravity_m_s2: np.ndarray) -> None:
        pb.setGravity(*[float(x) for x in gravity_m_s2], physicsClientId=self._cid)

    def _engine_step(self, hand_targets_m: np.ndarray, force_n: np.ndarray | None) -> None:
        c = self._cid
        for target in hand_targets_m:
            velocity = (target - self._last_target) / self.dt
            if not (np.array_equal(target, self._last_target) and np.array_equal(velocity, self._last_velocity)):
                self._drive_hand(target, velocity)
                self._last_target, self._last_velocity = target.copy(), velocity
            if force_n is not None:
                com, _ = pb.getBasePositionAndOrientation(self._body, physicsClientId=c)
                pb.applyExternalForce(self._body, -1, force_n.tolist(), com, pb.WORLD_FRAME, physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)

    def _engine_save(self) -> Any:
        sid = pb.saveState(physicsClientId=self._cid)
        self._states.append(sid)
        return (self._generation, sid, self._last_target.copy(), self._last_velocity.copy(), self._gears_on,
                self._offsets.copy())

    def _engine_restore(self, state: Any) -> None:
        generation, sid, target, velocity, coupled, offsets = state
        if generation != self._generation:
            raise ValueError("this snapshot belongs to a world that has since been rebuilt (reset)")
        pb.restoreState(sid, physicsClientId=self._cid)
        # Motor targets are not part of PyBullet's saved state: put back exactly what was commanded.
        self._last_target, self._last_velocity = target.copy(), velocity.copy()
        self._drive_hand(self._last_target, self._last_velocity)
        self._gears_on, self._offsets = coupled, offsets.copy()
        self._apply_coupling()

    def _engine_observe(self) -> Observation:
        return Observation(object_pose=self._engine_object_pose(), hand_pose=self._engine_hand_pose(),
                           velocity=self._engine_object_velocity(), fingertips_m=self._engine_fingertips(),
                           contacts=self._engine_finger_contacts())

    def _engine_object_pose(self) -> Pose:
        pos, quat = pb.getBasePositionAndOrientation(self._body, physicsClientId=self._cid)
        com_world = Pose(np.asarray(pos, dtype=float), np.asarray(quat, dtype=float))
        return com_world * Pose(self._com, self._inertial_quat).inverse()

    def _engine_object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        v, w = pb.getBaseVelocity(self._body, physicsClientId=self._cid)
        return np.asarray(v, dtype=float), np.asarray(w, dtype=float)

    def _engine_hand_pose(self) -> Pose:
        st = pb.getLinkState(self._hand, N_SLIDES - 1, computeForwardKinematics=1, physicsClientId=self._cid)
        return Pose(np.asarray(st[4], dtype=float), np.asarray(st[5], dtype=float))

    def _engine_fingertips(self) -> np.ndarray:
        return np.array([pb.getLinkState(self._hand, j, computeForwardKinematics=1, physicsClientId=self._cid)[4]
                         for j in self._fingers], dtype=float)

    def _engine_finger_contacts(self) -> list[FingerContact]:
        out = []
        for j in self._fingers:
            pts = pb.getContactPoints(bodyA=self._hand, bodyB=self._body, linkIndexA=j, physicsClientId=self._cid)
            force = float(sum(p[9] for p in pts))
            depth = max([0.0] + [-p[8] for p in pts])
            out.append(FingerContact(normal_force_n=force, penetration_m=depth))
        return out

    def _engine_close(self) -> None:
        try:
            pb.disconnect(physicsClientId=self._cid)
        finally:
            self._tmp.cleanup()

    def __del__(self) -> None:  # best effort: a forgotten backend must not leak a physics server
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass
