"""The articulated Robotiq 2F-85 and 3-Finger in PyBullet: the URDF's links on the parametric hand's slides.

How the mimic joints, inertias, actuation and contacts are built, and what was measured: docs/robotiq/pybullet.md.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends.base import Pose
from advgrasp_xsim.backends.decomposition import ConvexPieces
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.backends.pybullet import N_SLIDES, PyBulletBackend, PyBulletSettings, pb
from advgrasp_xsim.backends.quiet import silenced_c_output
from advgrasp_xsim.backends.robotiq.hand import (HandContacts, HandParts, RobotiqHand, driver_torque_shares,
                                                 grasp_order, pad_speeds_per_rad)
from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
from advgrasp_xsim.backends.robotiq.models import RobotiqModel
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import RigidObject

#: the 2F-85's driver-side links (the MJCF's "driver" class) carry the driver armature; the other revolute
#: links the linkage armature
DRIVER_LINKS = ("left_outer_knuckle", "right_outer_knuckle")
#: the 3-Finger palm's mass: upstream's <inertial> for it lies outside any <link>, so parsers drop it
PALM_MASS_3F_KG = 1.3
#: links with no mass of their own (the 3-Finger's tool0 frame) get this, a point-like mass
FRAME_MASS_KG = 1e-3
#: PyBullet's URDF importer gives every convex mesh a collision margin of 1 mm (`gUrdfDefaultCollisionMargin`,
#: fixed; `changeDynamics(collisionMargin=...)` does not change it for links, measured), which inflates a hull
#: by that much on every side; boxes keep their margin inside
URDF_HULL_MARGIN_M = 0.001
#: the pads' face centres computed by PyBullet and by the placement's URDF kinematics must agree this well (m)
FK_AGREEMENT_M = 1e-6


class PyBulletRobotiqSettings(PyBulletSettings):
    """PyBullet settings of the articulated Robotiq hand (the engine's own fields as in `PyBulletSettings`)."""

    rebuild_per_trial: bool = Field(False, description="reset by restoring the built world's saved state (False, "
                                                       "measured identical to a rebuild and 30 ms cheaper: the "
                                                       "URDF load) or by rebuilding it (True)")
    preshape_torque_n_m: float = Field(100.0, gt=0, description="3-Finger: largest torque of the position drives "
                                                                "holding joints 2, 3 and the scissor joints "
                                                                "(the URDF's joint effort)")
    preshape_position_gain: float = Field(0.5, gt=0, le=1, description="3-Finger: position gain of those drives")
    gear_max_torque_n_m: float = Field(1000.0, gt=0, description="largest torque a mimic gear constraint applies")
    gear_erp: float = Field(1.0, gt=0, le=1, description="position error reduction of the mimic gears per step")
    driver_armature_kg_m2: float = Field(0.005, ge=0, description="rotor inertia added to the driver links "
                                                                  "(the MJCF's driver armature)")
    linkage_armature_kg_m2: float = Field(0.001, ge=0, description="rotor inertia added to the other revolute "
                                                                   "links (the MJCF's linkage armature)")
    pad_mass_kg: float = Field(0.0035, gt=0, description="mass of each pad (the MJCF's pad), a solid box")
    inset_link_hulls: bool = Field(True, description="shrink the links' collision hulls by PyBullet's 1 mm URDF "
                                                     "margin so that hull + margin is the model's surface")


# ------------------------------------------------------------------------------------------ the hand's URDF
def _commented_inertials(urdf: Path) -> dict[str, ET.Element]:
    """The <inertial> blocks upstream commented out, per link (the CAD values)."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.parse(urdf, parser=parser).getroot()
    out: dict[str, ET.Element] = {}
    for link in root.iter("link"):
        for child in link:
            if child.tag is ET.Comment and child.text and "<inertial" in child.text:
                out[link.get("name", "")] = ET.fromstring(child.text.strip())
    return out


@lru_cache(maxsize=32)
def inset_hull(path: str, scale: tuple[float, float, float], margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of a mesh file (scaled to metres) with every face moved `margin_m` inward (halfspace
    intersection): PyBullet's hull of these vertices plus its margin is the original hull (edges rounded)."""
    import trimesh
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    mesh = cast(trimesh.Trimesh, trimesh.load(path, force="mesh"))  # force="mesh": one Trimesh
    mesh.apply_scale(np.asarray(scale, dtype=float))
    hull = mesh.convex_hull
    normals = np.asarray(hull.face_normals, dtype=float)
    offsets = np.einsum("ij,ij->i", normals, hull.vertices[hull.faces[:, 0]])
    halfspaces = np.column_stack([normals, -(offsets - margin_m)])  # n.x - (d - m) <= 0
    points = HalfspaceIntersection(halfspaces, np.asarray(hull.vertices, dtype=float).mean(axis=0)).intersections
    inner = ConvexHull(points)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[inner.vertices] = np.arange(len(inner.vertices))
    return points[inner.vertices], remap[inner.simplices]


@lru_cache(maxsize=32)
def hull_inertia(path: str, scale: tuple[float, float, float], mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and inertia tensor (3, 3) about it of a mesh file's solid convex hull of mass `mass_kg`, in
    the mesh's frame and metres (uniform density)."""
    import trimesh

    mesh = cast(trimesh.Trimesh, trimesh.load(path, force="mesh"))  # force="mesh": one Trimesh
    mesh.apply_scale(np.asarray(scale, dtype=float))
    hull = mesh.convex_hull
    hull.density = mass_kg / float(hull.volume)
    return np.asarray(hull.center_mass, dtype=float), np.asarray(hull.moment_inertia, dtype=float)


def _link_hull_inertia(link: ET.Element, mass_kg: float) -> tuple[str, tuple[float, ...]]:
    """The inertial origin (xyz in the link frame) and tensor of a link's first collision mesh as a solid hull."""
    col = link.find("collision")
    mesh = col.find("geometry/mesh") if col is not None else None
    if col is None or mesh is None:
        i = FRAME_MASS_KG * 1e-4
        return "0 0 0", (i, 0.0, 0.0, i, 0.0, i)
    scale = tuple(float(x) for x in mesh.get("scale", "1 1 1").split())
    c, inertia = hull_inertia(mesh.get("filename", ""), scale, mass_kg)
    origin = col.find("origin")
    xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
    rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
    R = Rotation.from_euler("xyz", rpy).as_matrix()
    centre = R @ c + xyz
    rot = R @ inertia @ R.T
    return " ".join(repr(float(v)) for v in centre), (rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 1], rot[1, 2], rot[2, 2])


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def _inertia_element(parent: ET.Element, mass: float, xyz: str, tensor: tuple[float, ...]) -> None:
    inertial = ET.SubElement(parent, "inertial")
    ET.SubElement(inertial, "origin", xyz=xyz, rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    ixx, ixy, ixz, iyy, iyz, izz = (float(v) for v in tensor)
    ET.SubElement(inertial, "inertia", ixx=repr(ixx), ixy=repr(ixy), ixz=repr(ixz), iyy=repr(iyy), iyz=repr(iyz),
                  izz=repr(izz))


def hand_urdf(model: RobotiqModel, base_pose: Pose, slide_mass_kg: float, settings: PyBulletRobotiqSettings,
              work_dir: Path) -> str:
    """The URDF text of the slides plus the Robotiq model mounted at `base_pose`: visual mesh paths absolute
    (read in place), collision meshes the inset hulls written to `work_dir` (or the originals, absolute)."""
    src = ET.parse(model.urdf).getroot()
    folder = model.urdf.parent
    inertials = _commented_inertials(model.urdf)
    robot = ET.Element("robot", name=f"{model.key}_on_slides")
    ET.SubElement(robot, "link", name="world")
    parent = "world"
    for axis_name, axis in zip("xyz", ("1 0 0", "0 1 0", "0 0 1")):
        link = ET.SubElement(robot, "link", name=f"slide_{axis_name}")
        _inertia_element(link, slide_mass_kg, "0 0 0", (1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-3))
        joint = ET.SubElement(robot, "joint", name=f"slide_{axis_name}_joint", type="prismatic")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=f"slide_{axis_name}")
        ET.SubElement(joint, "axis", xyz=axis)
        ET.SubElement(joint, "limit", lower="-100", upper="100", effort="1e9", velocity="1e3")
        parent = f"slide_{axis_name}"
    mount = ET.SubElement(robot, "joint", name="mount", type="fixed")
    rpy = Rotation.from_quat(base_pose.quaternion).as_euler("xyz")  # URDF rpy: R = Rz(y) Ry(p) Rx(r)
    ET.SubElement(mount, "origin", xyz=" ".join(repr(float(v)) for v in base_pose.position),
                  rpy=" ".join(repr(float(v)) for v in rpy))
    ET.SubElement(mount, "parent", link=parent)
    ET.SubElement(mount, "child", link=model.base_link)

    joints = src.findall("joint")  # direct children only (a <transmission> names joints too)
    limits = {j.get("name"): j.find("limit") for j in joints}
    joint_of = {j.find("child").get("link"): j.get("name") for j in joints}  # type: ignore[union-attr]
    revolute_children = {j.find("child").get("link") for j in joints  # type: ignore[union-attr]
                         if j.get("type") in ("revolute", "continuous")}
    pad_w, pad_t, pad_l = model.pad_box_m
    for el in src:
        if el.tag == "link":
            name = el.get("name", "")
            for m in el.iter("mesh"):
                m.set("filename", str((folder / m.get("filename", "")).resolve()))
            if model.key == "robotiq_3f":
                # the URDF's tensors are placeholders (0.01 kg m^2 on a 50 g phalanx, breaking the triangle
                # inequality): its masses are kept, the inertia is the solid collision hull's
                old_inertial = el.find("inertial")
                mass_el = old_inertial.find("mass") if old_inertial is not None else None
                mass = (float(mass_el.get("value", "0")) if mass_el is not None
                        else PALM_MASS_3F_KG if name == model.base_link else FRAME_MASS_KG)
                if old_inertial is not None:
                    el.remove(old_inertial)
                xyz, tensor3 = _link_hull_inertia(el, mass)
                if name in revolute_children:
                    a = (settings.driver_armature_kg_m2 if joint_of[name] in model.actuated
                         else settings.linkage_armature_kg_m2)
                    tensor3 = (tensor3[0] + a, tensor3[1], tensor3[2], tensor3[3] + a, tensor3[4], tensor3[5] + a)
                _inertia_element(el, mass, xyz, tensor3)
            for k, col in enumerate(el.findall("collision")):
                mesh = col.find("geometry/mesh")
                if mesh is not None and settings.inset_link_hulls:
                    scale = tuple(float(x) for x in mesh.get("scale", "1 1 1").split())
                    v, f = inset_hull(mesh.get("filename", ""), scale, URDF_HULL_MARGIN_M)
                    out = work_dir / f"{name}_collision_{k}.obj"
                    _write_obj(out, v, f)
                    mesh.set("filename", str(out))
                    mesh.set("scale", "1 1 1")
            if el.find("inertial") is None:
                if name in inertials:
                    block = inertials[name]
                    origin = block.find("origin")
                    xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
                    mass = float(block.find("mass").get("value"))  # type: ignore[union-attr, arg-type]  # the URDF has both
                    i = block.find("inertia")
                    assert i is not None
                    tensor = [float(i.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
                elif name in model.pad_links:
                    m_pad = settings.pad_mass_kg
                    # the pad box (width along link x, thickness along y, length along z)
                    xyz, mass = "0 0 0", m_pad
                    tensor = [m_pad * (pad_t**2 + pad_l**2) / 12, 0.0, 0.0, m_pad * (pad_w**2 + pad_l**2) / 12, 0.0,
                              m_pad * (pad_w**2 + pad_t**2) / 12]
                else:
                    raise UserError(f"{model.urdf}: link {name} has no inertial and none is known for it")
                if name in revolute_children:
                    a = settings.driver_armature_kg_m2 if name in DRIVER_LINKS else settings.linkage_armature_kg_m2
                    tensor[0] += a
                    tensor[3] += a
                    tensor[5] += a
                _inertia_element(el, mass, xyz, tuple(tensor))
            robot.append(el)
        elif el.tag == "joint":
            name = el.get("name", "")
            if name in model.mimic:
                driver, mult, off = model.mimic[name]
                lo, hi = (float(limits[driver].get(k)) for k in ("lower", "upper"))  # type: ignore[union-attr, arg-type]  # both given
                a, b = sorted((mult * lo + off, mult * hi + off))
                lim = el.find("limit")
                assert lim is not None
                lim.set("lower", repr(a))
                lim.set("upper", repr(b))
            robot.append(el)
    return ET.tostring(robot, encoding="unicode")


# ------------------------------------------------------------------------------------------------ backend
class PyBulletRobotiqBackend(RobotiqHand, PyBulletBackend):
    """Grasp trials in PyBullet with the articulated Robotiq 2F-85 or 3-Finger (the command is the driver torque,
    the same on each of the 3-Finger's joint_1)."""

    command_unit: ClassVar[str] = ("N m at each driver joint (finger_joint; the 3-Finger's joint_1): torque cap of "
                                   "its velocity motor")
    #: driver torques the calibration measures: about 2-100 N at each pad over the stroke
    calibration_commands: ClassVar[tuple[float, ...]] = (0.25, 0.5, 1.0, 2.0, 4.0, 7.0, 10.0)
    settings: PyBulletRobotiqSettings

    def __init__(self, settings: PyBulletRobotiqSettings | None = None, **kwargs: Any):
        super().__init__(settings=settings, **kwargs)
        self._command: tuple[float, tuple[float, ...]] = (0.0, ())  # torque cap N m, driver target speeds rad/s

    @classmethod
    def default_settings(cls) -> PyBulletRobotiqSettings:
        return PyBulletRobotiqSettings()

    # ---- building -----------------------------------------------------------------------------------------
    def _engine_build(self, obj: RigidObject, gripper: GripperGeometry, pieces: ConvexPieces,
                      cm: ContactModel) -> None:
        p = self.placement
        if p is None:
            raise RuntimeError("the robotiq hand is built after its placement (RobotiqHand._place_hand)")
        self._model = p.model
        # a new file name per setup: PyBullet keeps what it read from a URDF path for the session
        self._builds = getattr(self, "_builds", 0) + 1
        self._urdf_path = Path(self._tmp.name) / f"robotiq_hand_{self._builds:04d}.urdf"
        self._urdf_path.write_text(hand_urdf(p.model, p.base_pose, gripper.hand_mass_kg / N_SLIDES, self.settings,
                                             Path(self._tmp.name)))
        self._rates = pad_speeds_per_rad(p)
        self._weights = driver_torque_shares(p)
        super()._engine_build(obj, gripper, pieces, cm)

    def _build_hand(self) -> None:
        c, s, p, cm = self._cid, self.settings, self.placement, self._cm
        assert p is not None
        with silenced_c_output():  # the URDF importer prints a warning per link without a visual material
            self._hand = pb.loadURDF(str(self._urdf_path), basePosition=[0, 0, 0], useFixedBase=True,
                                     flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        n = pb.getNumJoints(self._hand, physicsClientId=c)
        self._joint = {pb.getJointInfo(self._hand, j, physicsClientId=c)[1].decode(): j for j in range(n)}
        self._link = {pb.getJointInfo(self._hand, j, physicsClientId=c)[12].decode(): j for j in range(n)}
        self._link[p.model.base_link] = self._joint["mount"]
        kw: dict[str, float] = {}
        if s.contact_stiffness_n_m is not None and s.contact_damping_n_s_m is not None:
            kw = {"contactStiffness": s.contact_stiffness_n_m, "contactDamping": s.contact_damping_n_s_m}
        for j in range(n):
            pb.setJointMotorControl2(self._hand, j, pb.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=c)
            pb.changeDynamics(self._hand, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=c)
            if j >= N_SLIDES:
                pb.changeDynamics(self._hand, j, lateralFriction=cm.mu, spinningFriction=cm.gamma, rollingFriction=0.0,
                                  restitution=0.0, physicsClientId=c, **kw)
        for name, q in p.joints_start.items():
            pb.resetJointState(self._hand, self._joint[name], q, 0.0, physicsClientId=c)
        self._drivers = [self._joint[n] for n in p.model.actuated]
        # joints neither driven nor mimic (the 3-Finger's joints 2, 3 and scissors) hold the placement's pre-shape
        held = [n for n in p.joints_start if n not in p.model.actuated and n not in p.model.mimic]
        if held:
            pb.setJointMotorControlArray(self._hand, [self._joint[n] for n in held], pb.POSITION_CONTROL,
                                         targetPositions=[p.joints_start[n] for n in held],
                                         targetVelocities=[0.0] * len(held), forces=[s.preshape_torque_n_m] * len(held),
                                         positionGains=[s.preshape_position_gain] * len(held),
                                         velocityGains=[1.0] * len(held), physicsClientId=c)
        self._gears = []
        for name, (driver, mult, off) in p.model.mimic.items():
            gear = pb.createConstraint(self._hand, self._joint[driver], self._hand, self._joint[name],
                                       jointType=pb.JOINT_GEAR, jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0],
                                       childFramePosition=[0, 0, 0], physicsClientId=c)
            pb.changeConstraint(gear, gearRatio=-1.0 / mult, maxForce=s.gear_max_torque_n_m, erp=s.gear_erp,
                                relativePositionTarget=-off / mult, physicsClientId=c)
            self._gears.append(gear)
        # fingers in the grasp's order: model finger k executes grasp finger p.grasp_finger[k]
        order = grasp_order(p)
        self._pads = [self._link[p.model.pad_links[k]] for k in order]
        link = self._link
        self._parts = HandParts(p, [[link[n] for n in f] for f in p.model.finger_links],
                                [[link[n]] for n in p.model.pad_links], [link[n] for n in p.model.palm_links])
        # pad front-face centres in the pad links' frames (URDF kinematics), checked against the placement
        kin = UrdfKinematics(p.model)
        self._face_local = [kin.pad_face_local(p.model.pad_links[k])[0] for k in order]
        gap = float(np.max(np.linalg.norm(self._engine_fingertips() - np.asarray(p.pad_centres_m)[order], axis=1)))
        if gap > FK_AGREEMENT_M:
            raise RuntimeError(f"PyBullet's and the URDF kinematics' pad faces disagree by {gap * 1000:.3f} mm")
        self._fingers = self._pads  # what the parent's helpers read as finger links
        self._offsets = np.zeros(0)
        self._gears_on = False
        self._drive_hand(np.zeros(3), np.zeros(3))
        self._apply_command()

    def _apply_command(self) -> None:
        torque, speeds = self._command
        n = len(self._drivers)
        pb.setJointMotorControlArray(self._hand, self._drivers, pb.VELOCITY_CONTROL,
                                     targetVelocities=list(speeds) if speeds else [0.0] * n,
                                     forces=[torque * float(w) for w in self._weights],
                                     physicsClientId=self._cid)

    # ---- primitives ---------------------------------------------------------------------------------------
    def _engine_set_command(self, command: float, closing_speed_m_s: float) -> None:
        if not np.isfinite(command) or command < 0:
            raise UserError(f"the driver torque must be a finite non-negative number of N m, got {command}")
        self._command = (float(command), tuple(float(v) for v in float(closing_speed_m_s) / self._rates))
        self._apply_command()

    def _engine_set_coupling(self, coupled: bool) -> None:
        """Nothing to switch: the 2F-85 has one actuator whose linkage couples the fingers; each 3-Finger finger
        is its own torque-limited drive (as on the real hand), before and after closing."""
        self._gears_on = coupled

    def _apply_coupling(self) -> None:  # the parametric gears do not exist here
        pass

    def _engine_reset(self) -> None:
        if self.settings.rebuild_per_trial:
            self._command = (0.0, ())
            self._build_world()
        else:
            # snapshots die with the trial (Backend.restore refuses them after a reset): free their saved states
            for sid in self._states:
                pb.removeState(sid, physicsClientId=self._cid)
            self._states = []
            pb.restoreState(self._initial_state, physicsClientId=self._cid)
            self._last_target, self._last_velocity = np.zeros(3), np.zeros(3)
            self._drive_hand(self._last_target, self._last_velocity)
            self._command = (0.0, ())
            self._apply_command()

    def _engine_save(self) -> Any:
        sid = pb.saveState(physicsClientId=self._cid)
        self._states.append(sid)
        return (self._generation, sid, self._last_target.copy(), self._last_velocity.copy(), self._command)

    def _engine_restore(self, state: Any) -> None:
        generation, sid, target, velocity, command = state
        if generation != self._generation:
            raise ValueError("this snapshot belongs to a world that has since been rebuilt (reset)")
        pb.restoreState(sid, physicsClientId=self._cid)
        # Motor targets are not part of PyBullet's saved state: put back exactly what was commanded.
        self._last_target, self._last_velocity = target.copy(), velocity.copy()
        self._drive_hand(self._last_target, self._last_velocity)
        self._command = command
        self._apply_command()

    def _contacts_by_link(self) -> dict[int, tuple[float, float]]:
        """(summed normal force N, deepest penetration m) of the object on each hand link it touches."""
        out: dict[int, tuple[float, float]] = {}
        for pt in pb.getContactPoints(bodyA=self._hand, bodyB=self._body, physicsClientId=self._cid):
            f, d = out.get(pt[3], (0.0, 0.0))
            out[pt[3]] = (f + float(pt[9]), max(d, -float(pt[8])))
        return out

    def _engine_contacts(self) -> HandContacts:
        return self._parts.sum((link, f, d) for link, (f, d) in self._contacts_by_link().items())

    def _engine_fingertips(self) -> np.ndarray:
        states = pb.getLinkStates(self._hand, self._pads, computeForwardKinematics=1, physicsClientId=self._cid)
        return np.array([Pose(np.asarray(st[4], dtype=float), np.asarray(st[5], dtype=float)).apply(local)
                         for st, local in zip(states, self._face_local)], dtype=float)

    def joint_positions(self) -> dict[str, float]:
        """Every moving joint of the Robotiq model now (rad), by URDF name."""
        assert self.placement is not None
        return {name: float(pb.getJointState(self._hand, self._joint[name], physicsClientId=self._cid)[0])
                for name in self.placement.joints_start}

    def mimic_errors(self) -> dict[str, float]:
        """How far each mimic joint is from multiplier x driver + offset now (rad)."""
        assert self.placement is not None
        q = self.joint_positions()
        return {name: q[name] - (mult * q[driver] + off)
                for name, (driver, mult, off) in self.placement.model.mimic.items()}
