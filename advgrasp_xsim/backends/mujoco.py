"""MuJoCo backend: the engine-neutral grasp trial in MuJoCo (package `mujoco`), soft contacts made rigid enough.

Scene (world frame = object frame at the start of a trial, gravity along -z):
- the object is a free body with one mesh geom per convex piece; its mass, CoM and full inertia are set
  explicitly from the RigidObject (`<inertial>`), never from the hulls;
- the hand is a body on three slide joints (x, y, z) held by stiff position servos (a servo, not mocap:
  a mocap body has zero velocity in the contact Jacobians, so friction could not carry the object during the
  lift). Hand and fingers are gravity-compensated (the arm carries them);
- each finger is a child body on a slide joint along its closing direction, driven by a velocity servo
  toward the closing speed limit with its force clamped to [-F, F]: it saturates, i.e. pushes with exactly
  F, whenever the finger presses on the object. The fingers close independently; at the end of closing
  joint equalities lock their relative travel (q_k = offset_k + q_0), so afterwards they move together;
- the trial runs under the `discrete` integrator, which solves the contacts in the same metric as the
  implicit step; with `implicitfast` the stiff servos' damping made pads chatter and the hold slip;
- every fingertip/piece pair is an explicit `<pair>` (all geoms have contype = conaffinity = 0), so the
  contact gets exactly the ContactModel: condim 4, friction (mu, mu, gamma), nothing mixed from geoms.

Torsional friction: with condim 4 and the elliptic cone MuJoCo's friction cone is
f_n^2 >= (f_t1^2 + f_t2^2) / mu^2 + tau^2 / gamma_mj^2, so the torsional coefficient is a length and
the largest twisting torque at zero tangential force is gamma_mj f_n: gamma_mj = ContactModel.gamma.
Unlike the analytic model (||f_t|| <= mu f_n and |tau| <= gamma f_n, decoupled), the two limits share
one ellipsoid; they agree whenever either the tangential force or the torque is zero.

Settings and measured values: docs/ENGINES.md, section MuJoCo. The engine is imported only here, and this
module is only imported through the registry.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from advgrasp_xsim.backends.base import Backend, EngineSettings, FingerContact, Observation, Pose
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject

try:
    import mujoco
except ImportError:  # pragma: no cover - exercised only where the package is missing
    from advgrasp_xsim.backends.registry import not_installed_message

    raise UserError(not_installed_message("mujoco")) from None


#: MuJoCo warnings that mean the simulation has gone bad (NaN, inf or huge values in the state or control).
_BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)

#: Finger velocity-servo gain in units of F / v_limit (see `_engine_set_grip`).
VELOCITY_GAIN = 20.0


class MuJoCoSettings(EngineSettings):
    """MuJoCo engine settings (docs/ENGINES.md explains each choice and the measurements behind it)."""

    timestep_s: float = Field(0.001, gt=0.0, le=0.01, description="simulation step in seconds")
    integrator: Literal["discrete", "implicitfast", "implicit", "Euler"] = "discrete"
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    iterations: int = Field(100, ge=1, description="main solver iteration cap")
    tolerance: float = Field(1e-10, gt=0.0, description="main solver tolerance")
    noslip_iterations: int = Field(20, ge=0, description="NoSlip post-pass sweeps (removes soft-friction creep)")
    noslip_tolerance: float = Field(1e-8, gt=0.0)
    impratio: float = Field(10.0, gt=0.0, description="friction-to-normal impedance ratio (elliptic cones)")
    contact_solref: tuple[float, float] = Field((0.004, 1.0), description="finger contacts: (time constant s, "
                                                                          "damping ratio)")
    contact_solimp: tuple[float, float, float, float, float] = Field(
        (0.95, 0.99, 0.001, 0.5, 2.0), description="finger contacts: (d0, dwidth, width m, midpoint, power)")
    coupling_solref: tuple[float, float] = Field((0.004, 1.0), description="finger coupling equalities")
    coupling_solimp: tuple[float, float, float, float, float] = Field((0.95, 0.99, 0.001, 0.5, 2.0),
                                                                      description="finger coupling equalities")
    hand_kp_n_m: float = Field(1e7, gt=0.0, description="hand position-servo stiffness, N/m")
    hand_dampratio: float = Field(1.0, gt=0.0, description="hand servo damping as a fraction of critical")
    finger_armature_kg: float = Field(1.0, ge=0.0, description="reflected drive inertia on each finger slide, kg")
    finger_damping_n_s_m: float = Field(0.0, ge=0.0, description="passive viscous damping on each finger slide")
    multiccd: bool = Field(True, description="several contacts per flat pad/face pair (pads get their corners)")
    diagexact: bool = Field(True, description="exact constraint-space diagonal (the object's mass changes at run time)")


def _fmt(values: Any) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def _principal(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and the (w, x, y, z) quaternion of the principal axes of a symmetric inertia."""
    sym = 0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia, dtype=float).T)
    vals, vecs = np.linalg.eigh(sym)
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] = -vecs[:, 0]
    return np.maximum(vals, 1e-12), _quat_wxyz(vecs)


def _box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    a, b, c = size
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


class MuJoCoBackend(Backend):
    """The grasp trial in MuJoCo; see the module docstring for the scene and docs/ENGINES.md for settings."""

    name: ClassVar[str] = "mujoco"
    package: ClassVar[str] = "mujoco"

    @classmethod
    def default_settings(cls) -> MuJoCoSettings:
        return MuJoCoSettings()

    @property
    def version(self) -> str:
        return f"mujoco {mujoco.__version__}"

    # ---- scene ------------------------------------------------------------------------------------------
    def _xml(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces, cm: ContactModel) -> str:
        s: MuJoCoSettings = self.settings  # type: ignore[assignment]
        flags = [f'multiccd="{"enable" if s.multiccd else "disable"}"',
                 f'diagexact="{"enable" if s.diagexact else "disable"}"', 'autoreset="disable"']
        out = [
            '<mujoco model="advgrasp_trial">',
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
            f'  <option timestep="{s.timestep_s!r}" integrator="{s.integrator}" solver="{s.solver}" '
            f'cone="{s.cone}" iterations="{s.iterations}" tolerance="{s.tolerance!r}" '
            f'noslip_iterations="{s.noslip_iterations}" noslip_tolerance="{s.noslip_tolerance!r}" '
            f'impratio="{s.impratio!r}" gravity="0 0 0">',
            f'    <flag {" ".join(flags)}/>',
            "  </option>",
            "  <asset>",
        ]
        for k, (verts, _faces) in enumerate(pieces.hulls):
            out.append(f'    <mesh name="piece{k}" vertex="{_fmt(verts)}"/>')
        out.append("  </asset>")
        out.append("  <worldbody>")
        # Object: free body, mass properties from the watertight mesh.
        i = obj.inertia
        out.append('    <body name="object" pos="0 0 0">')
        out.append('      <freejoint name="object"/>')
        out.append(f'      <inertial pos="{_fmt(obj.com)}" mass="{obj.mass!r}" '
                   f'fullinertia="{_fmt([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/>')
        for k in range(len(pieces.hulls)):
            out.append(f'      <geom name="piece{k}" type="mesh" mesh="piece{k}" contype="0" conaffinity="0" '
                       'group="1"/>')
        out.append("    </body>")
        # Hand: three slide joints under stiff servos; fingers on slide joints along their closing lines.
        hand_inertia = _box_inertia(gripper.hand_mass_kg, (0.08, 0.08, 0.08))
        out.append('    <body name="hand" pos="0 0 0" gravcomp="1">')
        for ax, name in zip(("1 0 0", "0 1 0", "0 0 1"), ("hand_x", "hand_y", "hand_z")):
            out.append(f'      <joint name="{name}" type="slide" axis="{ax}"/>')
        out.append(f'      <inertial pos="{_fmt(gripper.centre_m)}" mass="{gripper.hand_mass_kg!r}" '
                   f'diaginertia="{_fmt(hand_inertia)}"/>')
        t = gripper.pad_size_m[2]
        for k, f in enumerate(gripper.fingers):
            quat = _quat_wxyz(f.rotation())
            out.append(f'      <body name="finger{k}" pos="{_fmt(f.tip_start_m)}" quat="{_fmt(quat)}" gravcomp="1">')
            out.append(f'        <joint name="finger{k}" type="slide" axis="1 0 0" armature="{s.finger_armature_kg!r}" '
                       f'damping="{s.finger_damping_n_s_m!r}"/>')
            fi = _box_inertia(gripper.finger_mass_kg, (t, gripper.pad_size_m[0], gripper.pad_size_m[1]))
            out.append(f'        <inertial pos="{-t / 2!r} 0 0" mass="{gripper.finger_mass_kg!r}" '
                       f'diaginertia="{_fmt(fi)}"/>')
            if gripper.fingertip == "pad":
                half = (t / 2, gripper.pad_size_m[0] / 2, gripper.pad_size_m[1] / 2)
                out.append(f'        <geom name="tip{k}" type="box" pos="{-t / 2!r} 0 0" size="{_fmt(half)}" '
                           'contype="0" conaffinity="0"/>')
            else:
                r = gripper.point_radius_m
                out.append(f'        <geom name="tip{k}" type="sphere" pos="{-r!r} 0 0" size="{r!r}" '
                           'contype="0" conaffinity="0"/>')
            out.append("      </body>")
        out.append("    </body>")
        out.append("  </worldbody>")
        out.append("  <contact>")
        friction = _fmt([cm.mu, cm.mu, max(cm.gamma, 1e-9), 0.0, 0.0])
        for k in range(gripper.n_fingers):
            for p in range(len(pieces.hulls)):
                out.append(f'    <pair geom1="tip{k}" geom2="piece{p}" condim="4" friction="{friction}" '
                           f'solref="{_fmt(s.contact_solref)}" solimp="{_fmt(s.contact_solimp)}" '
                           'margin="0" gap="0"/>')
        out.append("  </contact>")
        out.append("  <equality>")
        for k in range(1, gripper.n_fingers):
            out.append(f'    <joint name="coupling{k}" joint1="finger{k}" joint2="finger0" polycoef="0 1 0 0 0" '
                       f'active="false" solref="{_fmt(s.coupling_solref)}" solimp="{_fmt(s.coupling_solimp)}"/>')
        out.append("  </equality>")
        out.append("  <actuator>")
        # Critical damping for the hand with its fingers and the object (nominal mass).
        load = gripper.hand_mass_kg + gripper.n_fingers * gripper.finger_mass_kg + obj.mass
        kv = 2.0 * s.hand_dampratio * math.sqrt(s.hand_kp_n_m * load)
        for name in ("hand_x", "hand_y", "hand_z"):
            out.append(f'    <position name="{name}" joint="{name}" kp="{s.hand_kp_n_m!r}" kv="{kv!r}"/>')
        for k in range(gripper.n_fingers):
            out.append(f'    <velocity name="finger{k}" joint="finger{k}" kv="1" forcerange="-1 1"/>')
        out.append("  </actuator>")
        out.append("</mujoco>")
        return "\n".join(out)

    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        xml = self._xml(obj, gripper, pieces, cm)
        try:
            self._m = mujoco.MjModel.from_xml_string(xml)
        except ValueError as err:
            raise UserError(f"{obj.name}: MuJoCo could not compile the trial scene ({err})") from None
        self._d = mujoco.MjData(self._m)
        m = self._m
        self._obj_body = m.body("object").id
        self._obj_qadr = m.jnt_qposadr[m.joint("object").id]
        self._obj_vadr = m.jnt_dofadr[m.joint("object").id]
        self._hand_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("hand_x", "hand_y", "hand_z")])
        self._hand_act = np.array([m.actuator(n).id for n in ("hand_x", "hand_y", "hand_z")])
        n = gripper.n_fingers
        self._finger_qadr = np.array([m.jnt_qposadr[m.joint(f"finger{k}").id] for k in range(n)])
        self._finger_dof = np.array([m.jnt_dofadr[m.joint(f"finger{k}").id] for k in range(n)])
        self._finger_act = np.array([m.actuator(f"finger{k}").id for k in range(n)])
        self._tip_geom = {m.geom(f"tip{k}").id: k for k in range(n)}
        self._piece_geoms = {m.geom(f"piece{p}").id for p in range(len(pieces.hulls))}
        # The compiler marks geoms (and bodies) whose frame equals the body's inertial frame and then places
        # them from the inertial frame; the object's inertia is changed at run time, so place them explicitly.
        m.geom_sameframe[list(self._piece_geoms)] = 0
        m.body_sameframe[self._obj_body] = 0
        self._tip_start = np.array([f.tip_start_m for f in gripper.fingers])
        self._closing = np.array([f.closing for f in gripper.fingers])
        self._com = np.asarray(obj.com, dtype=float).copy()
        self._eq = np.array([m.equality(f"coupling{k}").id for k in range(1, n)], dtype=int)
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._state_size = mujoco.mj_stateSize(m, self._state_spec)
        self._force6 = np.zeros(6)
        self._diverged = False

    def _engine_reset(self) -> None:
        mujoco.mj_resetData(self._m, self._d)
        mujoco.mj_forward(self._m, self._d)
        self._diverged = False

    def _engine_set_grip(self, force_n: float, closing_speed_m_s: float) -> None:
        # Velocity servo toward the closing speed with its force clamped to [-F, F]: it saturates at F as
        # soon as the finger is slower than (1 - 1/VELOCITY_GAIN) of the limit, i.e. whenever it presses.
        m = self._m
        kv = VELOCITY_GAIN * force_n / closing_speed_m_s
        acts = self._finger_act
        m.actuator_gainprm[acts, 0] = kv
        m.actuator_biasprm[acts, 2] = -kv
        m.actuator_forcerange[acts, 0] = -force_n
        m.actuator_forcerange[acts, 1] = force_n
        self._d.ctrl[acts] = closing_speed_m_s

    def _engine_set_mass(self, mass_kg: float, inertia_kg_m2: np.ndarray) -> None:
        moments, iquat = _principal(inertia_kg_m2)
        self._m.body_mass[self._obj_body] = mass_kg
        self._m.body_inertia[self._obj_body] = moments
        self._m.body_iquat[self._obj_body] = iquat

    def _engine_set_gravity(self, gravity_m_s2: np.ndarray) -> None:
        self._m.opt.gravity[:] = gravity_m_s2

    def _engine_set_coupling(self, coupled: bool) -> None:
        # Joint equality q_k = offset_k + q_0, with offset_k the travel difference reached now; the
        # offsets live in the model (eq_data) and are saved with every snapshot, the flags in the state.
        if len(self._eq) == 0:
            return
        d = self._d
        if coupled:
            q = d.qpos[self._finger_qadr]
            self._m.eq_data[self._eq, 0] = q[1:] - q[0]
        d.eq_active[self._eq] = 1 if coupled else 0

    def _engine_step(self, hand_targets_m: np.ndarray, force_n: np.ndarray | None) -> None:
        m, d = self._m, self._d
        xfrc = d.xfrc_applied[self._obj_body]
        xfrc[:] = 0.0
        if force_n is not None:
            if not np.all(np.isfinite(force_n)):
                # With active contacts the solver silently drops a non-finite force; report it instead.
                self._diverged = True
            xfrc[:3] = force_n
        ctrl = d.ctrl
        act = self._hand_act
        for target in hand_targets_m:
            ctrl[act] = target
            mujoco.mj_step(m, d)
        xfrc[:] = 0.0
        if (not self._diverged and (any(d.warning[w].number > 0 for w in _BAD_WARNINGS)
                                    or not np.all(np.isfinite(d.qacc)) or not np.all(np.isfinite(d.qpos)))):
            self._diverged = True

    def _engine_save(self) -> Any:
        state = np.empty(self._state_size)
        mujoco.mj_getState(self._m, self._d, state, self._state_spec)
        return state, self._m.eq_data[self._eq, 0].copy()

    def _engine_restore(self, saved: Any) -> None:
        state, offsets = saved
        self._m.eq_data[self._eq, 0] = offsets
        mujoco.mj_setState(self._m, self._d, state, self._state_spec)
        mujoco.mj_forward(self._m, self._d)  # contacts and poses for observation
        mujoco.mj_setState(self._m, self._d, state, self._state_spec)  # warm start exactly as saved
        self._diverged = False

    # ---- observation -------------------------------------------------------------------------------------
    def _engine_observe(self) -> Observation:
        return Observation(object_pose=self._engine_object_pose(), hand_pose=self._engine_hand_pose(),
                           velocity=self._engine_object_velocity(), fingertips_m=self._engine_fingertips(),
                           contacts=self._engine_finger_contacts())

    def _engine_object_pose(self) -> Pose:
        if self._diverged:  # the engine met NaN/huge values: the position reads as non-finite (the
            return Pose(np.full(3, np.nan), np.array([0.0, 0.0, 0.0, 1.0]))  # unit quaternion keeps Pose usable)
        q = self._d.qpos[self._obj_qadr:self._obj_qadr + 7]
        return Pose(np.array(q[:3]), np.array([q[4], q[5], q[6], q[3]]))

    def _engine_object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        if self._diverged:
            return np.full(3, np.nan), np.full(3, np.nan)
        d, a = self._d, self._obj_vadr
        quat = d.qpos[self._obj_qadr + 3:self._obj_qadr + 7]
        w, r = np.empty(3), np.empty(3)
        mujoco.mju_rotVecQuat(w, d.qvel[a + 3:a + 6], quat)  # free-joint angular velocity is in the body frame
        mujoco.mju_rotVecQuat(r, self._com, quat)
        v = d.qvel[a:a + 3] + (w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0])
        return v, w

    def _engine_hand_pose(self) -> Pose:
        return Pose(np.array(self._d.qpos[self._hand_qadr]), np.array([0.0, 0.0, 0.0, 1.0]))

    def _engine_fingertips(self) -> np.ndarray:
        travel = np.array(self._d.qpos[self._finger_qadr])
        return self._engine_hand_pose().position + self._tip_start + travel[:, None] * self._closing

    def _engine_finger_contacts(self) -> list[FingerContact]:
        m, d = self._m, self._d
        n = len(self._tip_geom)
        force = np.zeros(n)
        depth = np.zeros(n)
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            k = self._tip_geom.get(g1, self._tip_geom.get(g2))
            if k is None or (g1 not in self._piece_geoms and g2 not in self._piece_geoms):
                continue
            depth[k] = max(depth[k], -float(con.dist))
            if con.efc_address >= 0:
                mujoco.mj_contactForce(m, d, i, self._force6)
                force[k] += float(self._force6[0])
        return [FingerContact(normal_force_n=float(f), penetration_m=float(max(p, 0.0)))
                for f, p in zip(force, depth)]

    def _engine_close(self) -> None:
        self._m = None
        self._d = None
