"""The Robotiq 2F-85 (from its MJCF) and 3-Finger (from its URDF) in MuJoCo, on the parametric hand's slides.

How the scene, linkage, actuation and contacts are built, and what was measured: docs/robotiq/mujoco.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field
from scipy.optimize import brentq, least_squares

from advgrasp_xsim.backends.base import Pose
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.backends.mujoco import MuJoCoBackend, MuJoCoSettings, _quat_wxyz
from advgrasp_xsim.backends.robotiq.hand import (PAD_SPEED_SAMPLES, HandContacts, HandParts, RobotiqHand,
                                                 closing_speed_per_rad, driver_torque_shares, grasp_order,
                                                 pad_speeds_per_rad)
from advgrasp_xsim.backends.robotiq.placement import HandPlacement
from advgrasp_xsim.errors import HandUnreachable, UserError
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject

import mujoco

#: prefix of every gripper element in the scene
PREFIX = "g_"
#: MJCF names, per finger in the model's finger order (finger 0 = left, as RobotiqModel.pad_links)
SIDES = ("left", "right")
LINKS = ("driver", "coupler", "spring_link", "follower", "pad")
PALM = ("base", "base_mount")
TENDON = "split"
#: the 3-Finger's fingers in its model order (RobotiqModel.pad_links)
FINGERS_3F = ("finger_1", "finger_2", "finger_middle")


class MuJoCoRobotiqSettings(MuJoCoSettings):
    """MuJoCo settings plus the articulated 2F-85's own (docs/robotiq/mujoco.md gives the measurements)."""

    grip_velocity_gain: float = Field(20.0, gt=1.0, description="grip servo gain in units of C / target rate: "
                                                                 "it saturates at C when the tendon is slower "
                                                                 "than (1 - 1/gain) of its target rate")
    spring_compensation: bool = Field(True, description="cancel the spring links' closing torque at the driver "
                                                        "(command 0 = no squeeze); the springs still preload "
                                                        "the followers against their stops")
    linkage_solref: tuple[float, float] = Field((0.005, 1.0), description="the MJCF's loop and driver "
                                                                          "equalities (its own values)")
    linkage_solimp: tuple[float, float, float, float, float] = Field((0.95, 0.99, 0.001, 0.5, 2.0),
                                                                     description="the MJCF's loop and driver "
                                                                                 "equalities (its own values)")
    finger3f_armature_kg_m2: float = Field(0.01, ge=0.0, description="3-Finger: reflected drive inertia on every "
                                                                      "finger joint (the URDF has none)")
    lock_solref: tuple[float, float] = Field((0.004, 1.0), description="3-Finger: the equalities holding joints 2, "
                                                                       "3 and the scissor joints at the start")
    lock_solimp: tuple[float, float, float, float, float] = Field((0.95, 0.99, 0.001, 0.5, 2.0),
                                                                  description="3-Finger: as lock_solref")
    gripper_gravcomp: float = Field(0.0, ge=0.0, le=1.0, description="gravity compensation of the gripper's bodies: "
                                                                     "0, the links' weight acts on the linkage, as "
                                                                     "in PyBullet and SAPIEN (1 changed MinGF by "
                                                                     "one 0.2 N step on the conformance boxes)")


# ------------------------------------------------------------------------------------------- the gripper spec

def _pairs_only(spec: mujoco.MjSpec, gravcomp: float) -> None:
    """A gripper model's geoms collide through explicit pairs only (contype = conaffinity = 0); its bodies'
    gravity compensation is `gravcomp` (0: the links' weight acts on the linkage, as in PyBullet and SAPIEN)."""
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    for body in spec.bodies:
        body.gravcomp = gravcomp

def _gripper_spec(mjcf: Path, gravcomp: float = 0.0) -> mujoco.MjSpec:
    """The MJCF with its actuator and visual geoms removed and every geom out of dynamic collision."""
    spec = mujoco.MjSpec.from_file(str(mjcf))
    for a in list(spec.actuators):
        spec.delete(a)
    for body in spec.bodies:
        for g in list(body.geoms):
            if g.contype == 0 and g.conaffinity == 0:  # the MJCF's visual class
                spec.delete(g)
    _pairs_only(spec, gravcomp)
    # Name the collision geoms after their body (the MJCF leaves the links' meshes unnamed).
    for body in spec.bodies:
        for k, g in enumerate(body.geoms):
            if not g.name:
                g.name = f"{body.name}_collision{k}"
    return spec


def _pad_face_local(spec: mujoco.MjSpec, side: str) -> np.ndarray:
    """The front-face centre of a finger's two pad boxes, in the pad body's frame (their common inner face
    -y, centred over the length they span together)."""
    boxes = [g for g in spec.body(f"{side}_pad").geoms if g.type == mujoco.mjtGeom.mjGEOM_BOX]
    if not boxes:
        raise UserError("the 2F-85 MJCF has no pad boxes (not the mujoco_menagerie model)")
    pos = np.array([np.asarray(g.pos, dtype=float) for g in boxes])
    size = np.array([np.asarray(g.size, dtype=float) for g in boxes])
    z_lo, z_hi = float(np.min(pos[:, 2] - size[:, 2])), float(np.max(pos[:, 2] + size[:, 2]))
    return np.array([float(np.mean(pos[:, 0])), float(np.min(pos[:, 1] - size[:, 1])), 0.5 * (z_lo + z_hi)])


@dataclass(frozen=True)
class MjcfKinematics:
    """The MJCF gripper's pads over the driver's range, by MuJoCo's own kinematics, in the gripper's root frame
    (the frame the MJCF's base_mount hangs from; +z is the approach, the fingers point along it).

    `joints[i]` are all hinge values (MJCF joint order, names in `joint_names`) at `driver[i]`; `faces[i]` the
    pad front-face centres (2, 3) in finger order (left, right)."""

    driver: np.ndarray
    joint_names: tuple[str, ...]
    joints: np.ndarray
    faces: np.ndarray
    face_local: np.ndarray  # (2, 3): each pad's front-face centre in its pad body frame
    rate_to_speed_m: float  # the pads' closing speed per driver radian (hand.closing_speed_per_rad), m/rad
    spring_fit: tuple[float, float]  # tendon force (N m) cancelling both springs: a + b x tendon length

    def separation(self, q: float) -> float:
        f = self.faces_at(q)
        return float(np.linalg.norm(f[1] - f[0]))

    def faces_at(self, q: float) -> np.ndarray:
        return np.array([[np.interp(q, self.driver, self.faces[:, k, i]) for i in range(3)] for k in range(2)])

    def joints_at(self, q: float) -> np.ndarray:
        return np.array([np.interp(q, self.driver, self.joints[:, j]) for j in range(self.joints.shape[1])])

    def driver_for(self, separation_m: float) -> float:
        """The driver angle at which the pads' front faces are `separation_m` apart (clipped to the range)."""
        s = np.linalg.norm(self.faces[:, 1] - self.faces[:, 0], axis=1)  # falls over the range
        if separation_m >= s[0]:
            return float(self.driver[0])
        if separation_m <= s[-1]:
            return float(self.driver[-1])
        return float(brentq(lambda q: self.separation(q) - separation_m, self.driver[0], self.driver[-1],
                            xtol=1e-10))


@lru_cache(maxsize=2)
def mjcf_kinematics(mjcf: Path, samples: int = PAD_SPEED_SAMPLES) -> MjcfKinematics:
    """Close each finger's loop (connect equality residual = 0, coupler on its upper stop) at `samples` driver
    angles with `mj_kinematics`; the tables are smooth, so linear interpolation is good to well below 1 um."""
    spec = _gripper_spec(mjcf)
    face_local = np.array([_pad_face_local(spec, s) for s in SIDES])
    m = spec.compile()
    d = mujoco.MjData(m)
    names = tuple(m.joint(j).name for j in range(m.njnt))
    adr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in names}
    lo, hi = m.jnt_range[m.joint("left_driver_joint").id]
    connects = [i for i in range(m.neq) if m.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT]

    def residual(u: np.ndarray, q: float) -> np.ndarray:
        for s in SIDES:
            d.qpos[adr[f"{s}_driver_joint"]] = q
            d.qpos[adr[f"{s}_coupler_joint"]] = m.jnt_range[m.joint(f"{s}_coupler_joint").id][1]
            d.qpos[adr[f"{s}_spring_link_joint"]] = u[0]
            d.qpos[adr[f"{s}_follower_joint"]] = u[1]
        mujoco.mj_kinematics(m, d)
        out = []
        for e in connects:
            b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
            p1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[e, 0:3]
            p2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[e, 3:6]
            out.append(p1 - p2)
        return np.concatenate(out)

    qs = np.linspace(lo, hi, samples)
    joints, faces, normals = [], [], []
    u = np.zeros(2)
    pads = [m.body(f"{s}_pad").id for s in SIDES]
    for q in qs:
        sol = least_squares(residual, u, args=(q,), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if float(np.max(np.abs(sol.fun))) > 1e-7:
            raise UserError(f"{mjcf}: the 2F-85 loop does not close at driver {q:.3f} rad")
        u = sol.x
        residual(u, q)
        joints.append(d.qpos[[adr[n] for n in names]].copy())
        faces.append([d.xpos[b] + d.xmat[b].reshape(3, 3) @ face_local[k] for k, b in enumerate(pads)])
        normals.append([d.xmat[b].reshape(3, 3) @ np.array([0.0, -1.0, 0.0]) for b in pads])  # the face's -y
    faces_a, joints_a = np.array(faces), np.array(joints)
    speed = closing_speed_per_rad(qs, faces_a, np.array(normals))
    # Springs: torque k (springref - q_s) on each spring link; its tendon equivalent through the loop is
    # 2 k (springref - q_s) dq_s/dq (the tendon length is the driver angle).
    js = m.joint("left_spring_link_joint").id
    k_s, ref = float(m.jnt_stiffness[js]), float(m.qpos_spring[m.jnt_qposadr[js]])
    q_s = joints_a[:, names.index("left_spring_link_joint")]
    equiv = 2.0 * k_s * (ref - q_s) * np.gradient(q_s, qs)
    b, a = np.polyfit(qs, equiv, 1)
    return MjcfKinematics(driver=qs, joint_names=names, joints=joints_a, faces=faces_a, face_local=face_local,
                          rate_to_speed_m=float(speed), spring_fit=(float(a), float(b)))


def mount_pose(kin: MjcfKinematics, placement: HandPlacement) -> tuple[Pose, float, float]:
    """The gripper root's pose (object frame), its start driver angle and start clearance (m).

    The driver angle opens the MJCF's pads to the placement's start separation (width + 2 clearance) or as far
    as they go; the root is posed so that their front-face midpoint is the placement's, closing along finger
    0's closing direction, the fingers along the approach.
    """
    target = placement.width_m + 2.0 * placement.clearance_m
    q = kin.driver_for(target)
    faces = kin.faces_at(q)
    centres = np.asarray(placement.pad_centres_m, dtype=float)
    closing0 = np.asarray(placement.closing[0], dtype=float)  # model order
    approach = np.asarray(placement.approach, dtype=float)
    approach = approach - closing0 * float(approach @ closing0)
    approach /= np.linalg.norm(approach)
    cg = (faces[1] - faces[0]) / np.linalg.norm(faces[1] - faces[0])
    ag = np.array([0.0, 0.0, 1.0])
    ag = ag - cg * float(ag @ cg)
    ag /= np.linalg.norm(ag)
    Rg = np.column_stack([cg, ag, np.cross(cg, ag)])
    Rw = np.column_stack([closing0, approach, np.cross(closing0, approach)])
    R = Rw @ Rg.T
    t = centres.mean(axis=0) - R @ faces.mean(axis=0)
    from scipy.spatial.transform import Rotation

    clearance = 0.5 * (kin.separation(q) - placement.width_m)
    return Pose(t, Rotation.from_matrix(R).as_quat()), q, float(clearance)


# ------------------------------------------------------------------------------------------------ the backend
@dataclass
class _Hand:
    """What the scene needs to know about one mounted hand, per model finger (RobotiqModel.pad_links order)."""

    finger_geoms: list[list[str]]
    pad_geoms: list[list[str]]
    palm_geoms: list[str]
    pad_bodies: list[str]
    face_local: np.ndarray
    joints_start: dict[str, float]  # scene joint name -> angle at the start opening
    grip_actuators: list[str]
    rate_to_speed_m: np.ndarray  # per grip actuator: largest pad-face speed per unit of its joint's rate, m/rad
    command_unit: str


def _collision_geoms(spec: mujoco.MjSpec, body_names: list[str]) -> list[str]:
    out = []
    for name in body_names:
        for k, g in enumerate(spec.body(name).geoms):
            if not g.name:
                g.name = f"{name}_collision{k}"
            out.append(g.name)
    return out


class MuJoCoRobotiqBackend(RobotiqHand, MuJoCoBackend):
    """The grasp trial in MuJoCo with the articulated Robotiq 2F-85 (MJCF) or 3-Finger (URDF); module docstring
    and docs/robotiq/mujoco.md."""

    command_unit: ClassVar[str] = "N m on the MJCF's split tendon (sum of the two driver torques)"
    #: the 2F-85's tendon torques and the 3-Finger's joint_1 torques (both N m) span about 2-100 N at the pads
    calibration_commands: ClassVar[tuple[float, ...]] = (0.25, 0.5, 1.0, 2.0, 4.0, 7.0, 10.0)

    @classmethod
    def default_settings(cls) -> MuJoCoRobotiqSettings:
        return MuJoCoRobotiqSettings()

    # ---- scene ------------------------------------------------------------------------------------------
    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        placement = self.placement
        if placement is None:
            raise RuntimeError("the robotiq backend builds after the hand's placement (RobotiqHand.setup)")
        s: MuJoCoRobotiqSettings = self.settings  # type: ignore[assignment]
        spec = mujoco.MjSpec.from_string(self._xml(obj, gripper, pieces, cm))
        for p in list(spec.pairs):
            spec.delete(p)
        for e in list(spec.equalities):
            spec.delete(e)
        for a in list(spec.actuators):
            if a.name.startswith("finger"):
                spec.delete(a)
        for k in range(gripper.n_fingers):
            spec.delete(spec.body(f"finger{k}"))
        if placement.model.key == "robotiq_2f85":
            hand = self._mount_2f85(spec, placement, s)
        else:
            hand = self._mount_3f(spec, placement, s)
        self.command_unit = hand.command_unit  # type: ignore[misc]

        friction = [cm.mu, cm.mu, max(cm.gamma, 1e-9), 0.0, 0.0]
        for gname in [*[g for f in hand.finger_geoms for g in f], *hand.palm_geoms]:
            for p in range(len(pieces.hulls)):
                spec.add_pair(geomname1=gname, geomname2=f"piece{p}", condim=4, friction=friction,
                              solref=list(s.contact_solref), solimp=list(s.contact_solimp), margin=0.0, gap=0.0)
        try:
            m = spec.compile()
        except ValueError as err:
            raise UserError(f"{obj.name}: MuJoCo could not compile the Robotiq scene ({err})") from None
        self._m = m
        self._d = mujoco.MjData(m)
        # Hand servos: critical damping for the hand's bodies and the object at its nominal mass.
        load = float(m.body_subtreemass[m.body("hand").id]) + obj.mass
        kv = 2.0 * s.hand_dampratio * math.sqrt(s.hand_kp_n_m * load)
        self._hand_act = np.array([m.actuator(n).id for n in ("hand_x", "hand_y", "hand_z")])
        m.actuator_biasprm[self._hand_act, 2] = -kv

        # The parent's bookkeeping (object, hand slides, snapshots), as its _engine_build sets it up.
        self._obj_body = m.body("object").id
        self._obj_qadr = m.jnt_qposadr[m.joint("object").id]
        self._obj_vadr = m.jnt_dofadr[m.joint("object").id]
        self._hand_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("hand_x", "hand_y", "hand_z")])
        self._piece_geoms = {m.geom(f"piece{p}").id for p in range(len(pieces.hulls))}
        m.geom_sameframe[list(self._piece_geoms)] = 0
        m.body_sameframe[self._obj_body] = 0
        self._com = np.asarray(obj.com, dtype=float).copy()
        # Coupling (3-Finger only): the parent's joint equalities q_k = offset_k + q_0 on each joint_1.
        couplings = [i for i in range(m.neq) if m.equality(i).name.startswith("coupling")]
        self._eq = np.array(couplings, dtype=int)
        if len(couplings):
            self._finger_qadr = np.array([m.jnt_qposadr[m.joint(f"{PREFIX}{f}_joint_1").id] for f in FINGERS_3F])
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._state_size = mujoco.mj_stateSize(m, self._state_spec)
        self._force6 = np.zeros(6)
        self._diverged = False

        # The hand: its actuators, joints at the start opening, which geoms belong to which grasp finger.
        self._grip_act = np.array([m.actuator(a).id for a in hand.grip_actuators])
        self._rate_to_speed = np.asarray(hand.rate_to_speed_m, dtype=float)
        # per actuator, the factor on the command that balances the pads (3-Finger side by side: the lone finger
        # pushes the pair's sum); the 2F-85's one actuator: 1
        self._shares = driver_torque_shares(placement) if len(self._grip_act) > 1 else np.ones(len(self._grip_act))
        def ids(names: list[str]) -> list[int]:
            return [m.geom(g).id for g in names]

        self._parts = HandParts(placement, [ids(f) for f in hand.finger_geoms], [ids(f) for f in hand.pad_geoms],
                                ids(hand.palm_geoms))
        inverse = grasp_order(placement)
        self._pad_body = np.array([m.body(hand.pad_bodies[k]).id for k in inverse])
        self._face_local = hand.face_local[inverse]
        self._qpos_start = self._d.qpos.copy()
        for name, v in hand.joints_start.items():
            self._qpos_start[m.jnt_qposadr[m.joint(name).id]] = v
        self._check_start_clear(obj)

    def _mount_2f85(self, spec: mujoco.MjSpec, placement: HandPlacement, s: MuJoCoRobotiqSettings) -> _Hand:
        """The MJCF 2F-85 on the hand body, its velocity servo and spring compensation on the `split` tendon."""
        if placement.model.mjcf is None:
            raise UserError("the Robotiq 2F-85 MJCF is missing from the gripper models")
        kin = mjcf_kinematics(placement.model.mjcf)
        self._kin = kin
        root, q_start, clearance = mount_pose(kin, placement)
        self._mount_clearance_m = clearance
        hand = spec.body("hand")
        hand.mass = 0.0  # the gripper's own bodies carry its mass
        hand.inertia = [0.0, 0.0, 0.0]
        gs = _gripper_spec(placement.model.mjcf, s.gripper_gravcomp)
        for e in gs.equalities:
            e.solref = list(s.linkage_solref)
            e.solimp = list(s.linkage_solimp)
        frame = hand.add_frame(pos=root.position, quat=_quat_wxyz(root.rotation().as_matrix()))
        frame.attach_body(gs.body("base_mount"), PREFIX, "")
        tendon = PREFIX + TENDON
        spec.add_actuator(name="grip", target=tendon, trntype=mujoco.mjtTrn.mjTRN_TENDON,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[0.0] * 10, biasprm=[0.0] * 10, forcelimited=True, forcerange=[-1.0, 1.0])
        a, b = kin.spring_fit if s.spring_compensation else (0.0, 0.0)
        spec.add_actuator(name="spring_comp", target=tendon, trntype=mujoco.mjtTrn.mjTRN_TENDON,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[0.0] * 10, biasprm=[-a, -b] + [0.0] * 8)
        fingers = [[PREFIX + f"{side}_{link}" for link in LINKS] for side in SIDES]
        return _Hand(
            finger_geoms=[_collision_geoms(spec, f) for f in fingers],
            pad_geoms=[_collision_geoms(spec, [PREFIX + f"{side}_pad"]) for side in SIDES],
            palm_geoms=_collision_geoms(spec, [PREFIX + p for p in PALM]),
            pad_bodies=[PREFIX + f"{side}_pad" for side in SIDES], face_local=kin.face_local,
            joints_start={PREFIX + n: float(v) for n, v in zip(kin.joint_names, kin.joints_at(q_start))},
            grip_actuators=["grip"], rate_to_speed_m=np.array([kin.rate_to_speed_m]),
            command_unit=type(self).command_unit)

    def _mount_3f(self, spec: mujoco.MjSpec, placement: HandPlacement, s: MuJoCoRobotiqSettings) -> _Hand:
        """The 3-Finger from its URDF on the hand body: each joint_1 driven by a velocity servo with force range
        [-C, C]; joints 2 and 3 and the scissor joints locked at the placement's start by joint equalities."""
        from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics

        model = placement.model
        gs = mujoco.MjSpec.from_file(str(model.urdf))
        gs.compiler.balanceinertia = True  # some finger inertias break the triangle inequality
        gs.compiler.discardvisual = True
        gs.compiler.fusestatic = False  # keep the palm and every link_0 as bodies
        _pairs_only(gs, s.gripper_gravcomp)
        for j in gs.joints:
            j.armature = s.finger3f_armature_kg_m2
        pose = placement.base_pose
        frame = spec.body("hand").add_frame(pos=pose.position, quat=_quat_wxyz(pose.rotation().as_matrix()))
        frame.attach_body(gs.body(model.base_link), PREFIX, "")
        kin = UrdfKinematics(model)
        grip = []
        for k, finger in enumerate(FINGERS_3F):
            j1 = f"{finger}_joint_1"
            name = f"grip{k}"
            spec.add_actuator(name=name, target=PREFIX + j1, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                              gainprm=[0.0] * 10, biasprm=[0.0] * 10, forcelimited=True, forcerange=[-1.0, 1.0])
            grip.append(name)
        held = [j for j in placement.joints_start if not j.endswith("_joint_1")]
        for j in held:
            spec.add_equality(name=f"lock_{j}", type=mujoco.mjtEq.mjEQ_JOINT, name1=PREFIX + j,
                              data=[float(placement.joints_start[j])] + [0.0] * 11,
                              solref=list(s.lock_solref), solimp=list(s.lock_solimp))
        # As the parametric fingers: independent while closing, then their joint_1 angles locked relative to
        # finger 0's (offsets set when coupling) so that a push moves them together.
        for k in range(1, len(FINGERS_3F)):
            spec.add_equality(name=f"coupling{k}", type=mujoco.mjtEq.mjEQ_JOINT,
                              name1=f"{PREFIX}{FINGERS_3F[k]}_joint_1", name2=f"{PREFIX}{FINGERS_3F[0]}_joint_1",
                              data=[0.0, 1.0] + [0.0] * 10, active=False, solref=list(s.coupling_solref),
                              solimp=list(s.coupling_solimp))
        bodies = [[PREFIX + link for link in links] for links in model.finger_links]
        return _Hand(
            finger_geoms=[_collision_geoms(spec, f) for f in bodies],
            pad_geoms=[_collision_geoms(spec, [PREFIX + p]) for p in model.pad_links],
            palm_geoms=_collision_geoms(spec, [PREFIX + p for p in model.palm_links]),
            pad_bodies=[PREFIX + p for p in model.pad_links],
            face_local=np.array([kin.pad_face_local(p)[0] for p in model.pad_links]),
            joints_start={PREFIX + n: float(v) for n, v in placement.joints_start.items()},
            grip_actuators=grip, rate_to_speed_m=pad_speeds_per_rad(placement),
            command_unit="N m at each finger's joint_1")

    def _check_start_clear(self, obj: RigidObject) -> None:
        """MuJoCo's own collision test at the start opening: any hand geom into the object is an error."""
        m, d = self._m, self._d
        d.qpos[:] = self._qpos_start
        mujoco.mj_forward(m, d)
        fromto = np.zeros(6)
        hits: list[str] = []
        for g in sorted(self._parts.keys()):  # type: ignore[type-var]
            for p in self._piece_geoms:
                if mujoco.mj_geomDistance(m, d, g, p, 0.01, fromto) < 0.0:
                    body = m.body(int(m.geom_bodyid[g])).name[len(PREFIX):]
                    if body not in hits:
                        hits.append(body)
        if hits:
            assert self.placement is not None
            raise HandUnreachable(f"{obj.name}: the {self.placement.model.key} hand at its start opening collides with "
                            f"the object in MuJoCo: {', '.join(hits)}")

    def _engine_reset(self) -> None:
        mujoco.mj_resetData(self._m, self._d)
        self._d.qpos[:] = self._qpos_start
        mujoco.mj_forward(self._m, self._d)
        self._diverged = False

    # ---- the hand's primitives --------------------------------------------------------------------------
    def _engine_set_command(self, command: float, closing_speed_m_s: float) -> None:
        # Velocity servos toward the rate that moves the pads at the speed limit, force in [-C, C].
        if not (math.isfinite(command) and command >= 0):
            raise UserError(f"the grip command must be a finite non-negative number ({self.command_unit}), "
                            f"got {command}")
        s: MuJoCoRobotiqSettings = self.settings  # type: ignore[assignment]
        m, a = self._m, self._grip_act
        rate = closing_speed_m_s / self._rate_to_speed
        cap = command * self._shares
        kv = s.grip_velocity_gain * cap / rate
        m.actuator_gainprm[a, 0] = kv
        m.actuator_biasprm[a, 2] = -kv
        m.actuator_forcerange[a, 0] = -cap
        m.actuator_forcerange[a, 1] = cap
        self._d.ctrl[a] = rate

    def _engine_set_coupling(self, coupled: bool) -> None:
        """The 2F-85: nothing to do (one actuator; its linkage couples the fingers). The 3-Finger: the parametric
        backend's coupling on the joint_1 angles (`MuJoCoBackend._engine_set_coupling`)."""
        if len(self._eq):
            super()._engine_set_coupling(coupled)

    def _engine_contacts(self) -> HandContacts:
        return self._parts.sum(self._contact_hits())

    def _contact_hits(self) -> list[tuple[int, float, float]]:
        """(hand geom, normal force N, penetration m) of each contact of the object with the hand."""
        m, d = self._m, self._d
        hits = []
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            hand_g = g1 if g2 in self._piece_geoms else (g2 if g1 in self._piece_geoms else -1)
            if hand_g < 0:
                continue
            f = 0.0
            if con.efc_address >= 0:
                mujoco.mj_contactForce(m, d, i, self._force6)
                f = float(self._force6[0])
            hits.append((hand_g, f, -float(con.dist)))
        return hits

    def _engine_fingertips(self) -> np.ndarray:
        d = self._d
        return np.array([d.xpos[b] + d.xmat[b].reshape(3, 3) @ c for b, c in zip(self._pad_body, self._face_local)])
