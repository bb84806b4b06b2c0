"""The articulated Robotiq grippers in SAPIEN 3 (PhysX 5, CPU), built from their URDFs, on the parametric slides.

How the linkage is closed, the actuation and the inertials, and what was measured: docs/robotiq/sapien.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
import trimesh
from pydantic import Field

from advgrasp_xsim.backends.robotiq.hand import (HandContacts, HandParts, RobotiqHand, driver_torque_shares,
                                                 grasp_order, pad_speeds_per_rad)
from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
from advgrasp_xsim.backends.robotiq.placement import HandPlacement
from advgrasp_xsim.backends.sapien import (_FINGER_GROUP, _HAND_RANGE_M, _OBJECT_GROUP, _SLIDE_ROTATIONS,
                                           SapienBackend, SapienSettings, _wxyz, physx, sapien)
from advgrasp_xsim.errors import UserError

#: Upstream's commented-out CAD inertials of the 2F-85 (link name suffix -> CoM (m), mass (kg), ixx ixy ixz iyy
#: iyz izz (kg m^2)).
_CAD_INERTIALS: dict[str, tuple[tuple[float, float, float], float, tuple[float, ...]]] = {
    "outer_knuckle": ((-0.0002, 0.0199435877845359, 0.0292245259211331), 0.00853198276973456,
                      (2.89328108496468e-06, -1.57935047237397e-19, -1.93980378593255e-19, 1.86719750325683e-06,
                       -1.21858577871576e-06, 1.21905238907251e-06)),
    "outer_finger": ((0.00030115855001899, 0.0373907951953854, -0.0208027427000385), 0.022614240507152,
                     (1.52518312458174e-05, 9.76583423954399e-10, -5.43838577022588e-10, 6.17694243867776e-06,
                      6.78636130740228e-06, 1.16494917907219e-05)),
    "inner_finger": ((0.000299999999999317, 0.0160078233491243, -0.0136945669206257), 0.0104003125914103,
                     (2.71909453810972e-06, 1.35402465472579e-21, -7.1817349065269e-22, 7.69100314106116e-07,
                      6.74715432769696e-07, 2.30315190420171e-06)),
    "inner_knuckle": ((0.000123011831763771, 0.0507850843201817, 0.00103968640075166), 0.0271177346495152,
                      (2.61910379223783e-05, -2.43616858946494e-07, -6.37789906117123e-09, 2.8270243746167e-06,
                       -5.37200748039765e-07, 2.83695868220296e-05)),
}
#: The 2F-85 pad box has no inertial upstream: the MJCF pad's mass, as a uniform box.
_PAD_MASS_KG = 0.0035
#: The 3-Finger palm's <inertial>, which upstream's URDF places outside any <link> (parsers ignore it).
_PALM_3F = (1.3, np.array([[0.006012, 0.000079, -0.00024], [0.000079, 0.012892, 0.0], [-0.00024, 0.0, 0.002435]]))


class SapienRobotiqSettings(SapienSettings):
    """SAPIEN settings plus the articulated hand's own (docs/robotiq/sapien.md gives the measurements)."""

    armature_kg_m2: float = Field(1e-3, ge=0, description="armature of every revolute joint of the hand; "
                                                          "0 lets the first contact impulse fling a free block")
    mimic_stiffness_n_m_rad: float = Field(1e4, gt=0, description="2F-85: stiffness of the fixed tendon that "
                                                                  "makes the right outer knuckle follow finger_joint")
    mimic_damping_n_m_s_rad: float = Field(0.0, ge=0, description="2F-85: damping of that tendon")
    driver_saturation: float = Field(0.01, gt=0, le=1, description="a driven joint's velocity drive reaches the "
                                                                   "command torque this fraction below its speed")
    hold_stiffness_n_m_rad: float = Field(1e4, gt=0, description="3-Finger: position drives holding joint_2, "
                                                                 "joint_3 and the scissor joints")
    hold_damping_n_m_s_rad: float = Field(10.0, ge=0, description="3-Finger: damping of those drives")


@dataclass(frozen=True)
class _UrdfLink:
    """A URDF link as the hand builds it: which PhysX link carries it and where (4x4, that link's frame)."""

    body: str
    in_body: np.ndarray


@lru_cache(maxsize=2)
def _urdf(path: Path):
    import yourdfpy

    return yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False, load_collision_meshes=False,
                              build_collision_scene_graph=False)


@lru_cache(maxsize=32)
def _hull(path: str, scale: tuple[float, float, float]) -> trimesh.Trimesh:
    """Convex hull of a collision mesh (PhysX dynamic links take convex shapes only; the Robotiq meshes are
    convex already: hull volume = mesh volume)."""
    m = cast(trimesh.Trimesh, trimesh.load(path, force="mesh", process=False))  # force="mesh": one Trimesh
    m.apply_scale(np.asarray(scale, dtype=float))
    return m.convex_hull


def _cad_inertial(name: str) -> tuple[float, np.ndarray, np.ndarray] | None:
    for suffix, (com, mass, (ixx, ixy, ixz, iyy, iyz, izz)) in _CAD_INERTIALS.items():
        if name.endswith(suffix):
            return mass, np.asarray(com), np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return None


def _box_tensor(mass: float, size: np.ndarray) -> np.ndarray:
    a, b, c = (float(s) for s in size)
    return np.diag([mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12])


def _pose(T: np.ndarray) -> Any:
    return sapien.Pose(T[:3, 3].tolist(), _wxyz(T[:3, :3]))


def _axis_frame(axis: np.ndarray) -> np.ndarray:
    """4x4 rotation whose x axis is `axis` (PhysX revolute joints turn about the joint frame's x)."""
    x = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    return T


def _merged_tree(urdf, base_link: str, by_child: dict) -> tuple[list[str], dict[str, _UrdfLink]]:
    """The URDF's links breadth first from the base, and where each sits: a fixed joint merges the child into its
    parent's body (PhysX tendons cannot span a fixed joint)."""
    order = [base_link]
    for name in order:
        order.extend(j.child for j in urdf.joint_map.values() if j.parent == name)
    where: dict[str, _UrdfLink] = {}
    for name in order:
        j = by_child.get(name)
        if j is not None and j.type == "fixed":
            up = where[j.parent]
            where[name] = _UrdfLink(up.body, up.in_body @ np.asarray(j.origin, dtype=float))
        else:
            where[name] = _UrdfLink(name, np.eye(4))
    return order, where


class SapienRobotiqBackend(RobotiqHand, SapienBackend):
    """Grasp trials in SAPIEN with the articulated Robotiq 2F-85 or 3-Finger instead of the parametric fingertips."""

    settings: SapienRobotiqSettings
    command_unit: ClassVar[str] = "N m at each driven joint (2F-85: finger_joint; 3-Finger: every joint_1)"
    calibration_commands: ClassVar[tuple[float, ...]] = (0.25, 1.0, 2.5, 5.0, 10.0)

    @classmethod
    def default_settings(cls) -> SapienRobotiqSettings:
        return SapienRobotiqSettings()

    # ---- building -----------------------------------------------------------------------------------------
    def _engine_build(self, obj, gripper, pieces, cm) -> None:
        p = self.placement
        if p is None:
            raise RuntimeError("the robotiq hand is placed by setup() before it is built")
        self._kin = UrdfKinematics(p.model)
        self._drivers = [f"{f}_joint_1" for f in ("finger_1", "finger_2", "finger_middle")] \
            if p.model.key == "robotiq_3f" else [p.model.actuated[0]]
        self._omega_per_speed = [1.0 / v for v in pad_speeds_per_rad(p)]
        self._torque_share = driver_torque_shares(p).tolist()
        # model finger k reports as grasp finger grasp_finger[k]: out = value[self._to_grasp]
        self._to_grasp = grasp_order(p)
        self._command_key: tuple[float, float] | None = None
        super()._engine_build(obj, gripper, pieces, cm)

    def _build_scene(self) -> None:
        super()._build_scene()
        self._command_key = None

    def _link_inertial(self, urdf, name: str, model) -> tuple[float, np.ndarray, np.ndarray] | None:
        """Mass (kg), CoM (m) and inertia about the CoM (kg m^2) of a URDF link in its frame (module docstring)."""
        link = urdf.link_map[name]
        if model.key == "robotiq_2f85":
            if name in model.pad_links:
                box = np.asarray(link.collisions[0].geometry.box.size, dtype=float)
                return _PAD_MASS_KG, np.zeros(3), _box_tensor(_PAD_MASS_KG, box)
            cad = _cad_inertial(name)
            if cad is not None:
                return cad
        elif name == model.base_link:
            return _PALM_3F[0], np.zeros(3), _PALM_3F[1]
        if link.inertial is None:
            return None
        mass = float(link.inertial.mass)
        if model.key == "robotiq_3f" and link.collisions and link.collisions[0].geometry.mesh is not None:
            hull = self._collision_hull(model, link.collisions[0])
            origin = np.asarray(link.collisions[0].origin if link.collisions[0].origin is not None else np.eye(4))
            hull = hull.copy().apply_transform(origin)
            tensor = np.asarray(hull.moment_inertia, dtype=float) * (mass / hull.mass)
            return mass, np.asarray(hull.center_mass, dtype=float), tensor
        origin = np.asarray(link.inertial.origin if link.inertial.origin is not None else np.eye(4), dtype=float)
        tensor = origin[:3, :3] @ np.asarray(link.inertial.inertia, dtype=float) @ origin[:3, :3].T
        return mass, origin[:3, 3], tensor

    @staticmethod
    def _collision_hull(model, collision) -> trimesh.Trimesh:
        g = collision.geometry.mesh
        scale = tuple(float(x) for x in (g.scale if g.scale is not None else (1, 1, 1)))
        return _hull(str(model.urdf.parent / g.filename), scale)

    def _build_hand(self) -> None:
        """Slides as the parametric hand's, the URDF tree (fixed joints merged), then the model's actuation."""
        p = self.placement
        assert p is not None
        model = p.model
        urdf = _urdf(model.urdf)
        root, slides = self._slide_links()
        by_child = {j.child: j for j in urdf.joint_map.values()}
        order, where = _merged_tree(urdf, model.base_link, by_child)
        bodies = [n for n in order if where[n].body == n]
        self._urdf_where = where
        self._shape_owner: dict[int, str] = {}
        self._shape_refs: list[Any] = []  # keeps the Python wrappers alive: contacts then return the same objects
        comps: dict[str, Any] = {}
        for b in bodies:
            j = by_child.get(b)
            parent = slides[-1] if j is None else comps[where[j.parent].body]
            comps[b] = self._body_link(parent, b, order, where, urdf, model)
        links = [root, *slides, *[comps[b] for b in bodies]]
        self._set_joints(root, slides, comps, bodies, by_child, where, model, p)
        art = self._add_articulation(links, root, slides)
        if model.key == "robotiq_2f85":
            self._couple_2f85(urdf, model, comps, art)
            self._close_four_bars(urdf, model, comps)
        else:
            self._hold_preshape(urdf, comps, p)
        self._keep_hand(art, links, slides, comps, where, urdf, model, p)

    def _slide_links(self) -> tuple[Any, list[Any]]:
        """The root and the three slide links (x, y, z), as the parametric hand's."""
        g = self._gripper
        root = physx.PhysxArticulationLinkComponent(None)
        root.set_mass(g.hand_mass_kg)
        root.set_inertia([1e-3] * 3)
        slides = []
        parent = root
        for _ in range(3):
            link = physx.PhysxArticulationLinkComponent(parent)
            link.set_mass(g.hand_mass_kg / 3.0)
            link.set_inertia([1e-3] * 3)
            slides.append(link)
            parent = link
        return root, slides

    def _body_link(self, parent: Any, b: str, order: list[str], where: dict[str, _UrdfLink], urdf, model) -> Any:
        """One PhysX link for the merged body `b`: every merged URDF link's collision shapes and combined inertia."""
        s = self.settings
        material = self._material
        twist = self._cm.gamma / self._cm.mu if s.torsion == "min_patch_radius" else 0.0
        link = physx.PhysxArticulationLinkComponent(parent)
        parts = []
        for name in order:
            if where[name].body != b:
                continue
            T = where[name].in_body
            for c in urdf.link_map[name].collisions:
                origin = np.asarray(c.origin if c.origin is not None else np.eye(4), dtype=float)
                geo = c.geometry
                if geo.box is not None:
                    shape = physx.PhysxCollisionShapeBox((np.asarray(geo.box.size) / 2).tolist(), material)
                elif geo.mesh is not None:
                    verts = np.ascontiguousarray(self._collision_hull(model, c).vertices, dtype=np.float32)
                    shape = physx.PhysxCollisionShapeConvexMesh(verts, [1.0, 1.0, 1.0], material)
                else:  # pragma: no cover - the Robotiq models have boxes and meshes only
                    raise UserError(f"{model.urdf}: link {name} has a collision shape SAPIEN's hand cannot build")
                shape.set_local_pose(_pose(T @ origin))
                self._shape_setup(shape, _FINGER_GROUP, _OBJECT_GROUP)
                # as the parametric pads: twisting friction gamma*f_n on single-anchor patches (docs/ENGINES.md)
                shape.set_patch_radius(0.0)
                shape.set_min_patch_radius(twist)
                link.attach(shape)
                self._shape_owner[id(shape)] = name
                self._shape_refs.append(shape)
            inertial = self._link_inertial(urdf, name, model)
            if inertial is not None:
                mass, com, tensor = inertial
                parts.append((mass, T[:3, :3] @ com + T[:3, 3], T[:3, :3] @ tensor @ T[:3, :3].T))
        total = sum(m for m, _, _ in parts)
        centre = sum(m * c for m, c, _ in parts) / total
        inertia = sum(part + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
                      for m, c, part in parts for d in [c - centre])
        evals, evecs = np.linalg.eigh(inertia)
        if np.linalg.det(evecs) < 0:
            evecs[:, 0] = -evecs[:, 0]
        link.set_mass(total)
        link.set_cmass_local_pose(sapien.Pose(centre.tolist(), _wxyz(evecs)))
        link.set_inertia(np.maximum(evals, 1e-9).tolist())
        return link

    def _set_joints(self, root: Any, slides: list[Any], comps: dict[str, Any], bodies: list[str], by_child: dict,
                    where: dict[str, _UrdfLink], model, p: HandPlacement) -> None:
        """The slides prismatic, the base fixed at the placement's pose, every other body on its revolute joint."""
        s = self.settings
        root.joint.type = "fixed"
        for k, (link, rot) in enumerate(zip(slides, _SLIDE_ROTATIONS)):
            q = _wxyz(rot)
            link.joint.type = "prismatic"
            link.joint.pose_in_parent = sapien.Pose([0.0, 0.0, 0.0], q)
            link.joint.pose_in_child = sapien.Pose([0.0, 0.0, 0.0], q)
            link.joint.limit = [[-_HAND_RANGE_M, _HAND_RANGE_M]]
            link.joint.set_name(f"slide_{'xyz'[k]}")
        base = comps[model.base_link]
        base.joint.type = "fixed"
        base.joint.pose_in_parent = _pose(p.base_matrix())
        base.joint.pose_in_child = sapien.Pose()
        for b in bodies[1:]:
            j = by_child[b]
            if j.type not in ("revolute", "continuous"):
                raise UserError(f"{model.urdf}: joint {j.name} is {j.type}; the SAPIEN hand builds revolute joints")
            link = comps[b]
            link.joint.type = "revolute"
            frame = _axis_frame(np.asarray(j.axis, dtype=float))
            link.joint.pose_in_parent = _pose(where[j.parent].in_body @ np.asarray(j.origin, dtype=float) @ frame)
            link.joint.pose_in_child = _pose(frame)
            if j.name in model.mimic:  # the URDF's limits on the -1 mimics contradict their multiplier
                link.joint.limit = [[-np.pi, np.pi]]
            else:
                link.joint.limit = [[float(j.limit.lower), float(j.limit.upper)]]
            link.joint.set_armature([s.armature_kg_m2])
            link.joint.set_name(j.name)

    def _hold_preshape(self, urdf, comps: dict[str, Any], p: HandPlacement) -> None:
        """3-Finger: every joint but the drivers held where the placement put it."""
        s = self.settings
        for jn, v in p.joints_start.items():
            if jn not in self._drivers:
                joint = comps[urdf.joint_map[jn].child].joint
                joint.set_drive_properties(s.hold_stiffness_n_m_rad, s.hold_damping_n_m_s_rad, 1e9, "force")
                joint.set_drive_target(float(v))
                joint.set_drive_velocity_target(0.0)

    def _keep_hand(self, art: Any, links: list[Any], slides: list[Any], comps: dict[str, Any],
                   where: dict[str, _UrdfLink], urdf, model, p: HandPlacement) -> None:
        """What the trial reads later: the articulation, its dofs and joints, pads, palm, and the start pose."""
        self._art, self._links, self._slides = art, links, slides
        self._fingers = [comps[where[pad].body] for pad in model.pad_links]  # the links carrying the pads
        self._slide_joints = [link.joint for link in slides]
        names = [jt.get_name() for jt in art.get_active_joints()]
        self._finger_dofs = np.array([], dtype=int)
        self._driver_joints = [comps[urdf.joint_map[d].child].joint for d in self._drivers]
        self._driver_dofs = [names.index(d) for d in self._drivers]
        self._joint_names = names
        qpos = np.zeros(len(names), dtype=np.float32)
        for jn, v in p.joints_start.items():
            if jn in names:
                qpos[names.index(jn)] = v
        art.set_qpos(qpos)
        self._pad_bodies = [comps[where[pad].body] for pad in model.pad_links]
        self._pad_faces_in_body = [(where[pad].in_body @ np.r_[self._kin.pad_face_local(pad)[0], 1.0])[:3]
                                   for pad in model.pad_links]
        self._parts = HandParts(p, model.finger_links, [[pad] for pad in model.pad_links], model.palm_links)

    def _couple_2f85(self, urdf, model, comps, art) -> None:
        """The single actuator couples both fingers: the right outer knuckle follows finger_joint (sibling tendon)."""
        s = self.settings
        driver = self._drivers[0]
        drv_link = comps[urdf.joint_map[driver].child]
        for jn, (mdriver, mult, offset) in model.mimic.items():
            j = urdf.joint_map[jn]
            if mdriver != driver or j.parent != urdf.joint_map[driver].parent or jn.endswith("inner_knuckle_joint"):
                continue  # inner knuckles and inner fingers: closed by the four-bars
            art.create_fixed_tendon([drv_link.parent, drv_link, comps[j.child]], [0.0, -mult, 1.0],
                                    [0.0, -1.0 / mult, 1.0], rest_length=offset,
                                    stiffness=s.mimic_stiffness_n_m_rad, damping=s.mimic_damping_n_m_s_rad)

    def _close_four_bars(self, urdf, model, comps) -> None:
        """Pin each inner knuckle's far pivot to its inner finger (PhysX D6: translations locked, rotations free).

        The pivot on the knuckle is where the outer finger carries the inner finger's joint (the parallelogram's
        equal side); on the inner finger it is the same world point at the open hand (all joints 0).
        """
        kin = self._kin
        open_cfg = kin.configure({self._drivers[0]: 0.0})
        for side in ("left", "right"):
            knuckle, finger = f"{side}_inner_knuckle", f"{side}_inner_finger"
            outer = urdf.joint_map[f"{side}_outer_finger_joint"]
            inner = urdf.joint_map[f"{side}_inner_finger_joint"]
            pivot = (np.asarray(outer.origin, dtype=float) @ np.asarray(inner.origin, dtype=float))[:3, 3]
            T = kin.transforms(open_cfg, [knuckle, finger])
            on_finger = (np.linalg.inv(T[finger]) @ (T[knuckle] @ np.r_[pivot, 1.0]))[:3]
            kb, fb = self._urdf_where[knuckle], self._urdf_where[finger]
            drive = physx.PhysxDriveComponent(comps[fb.body])
            drive.parent = comps[kb.body]
            drive.pose_in_parent = sapien.Pose((kb.in_body @ np.r_[pivot, 1.0])[:3].tolist())
            drive.pose_in_child = sapien.Pose((fb.in_body @ np.r_[on_finger, 1.0])[:3].tolist())
            drive.set_limit_x(0.0, 0.0)
            drive.set_limit_y(0.0, 0.0)
            drive.set_limit_z(0.0, 0.0)
            comps[fb.body].entity.add_component(drive)

    # ---- commands -----------------------------------------------------------------------------------------
    def _engine_set_command(self, command: float, closing_speed_m_s: float) -> None:
        if not np.isfinite(command) or command < 0:
            raise UserError(f"the Robotiq command is a torque >= 0 (N m), got {command}")
        key = (float(command), float(closing_speed_m_s))
        if key != self._command_key:  # unchanged: not re-applied (a restore must not disturb the state)
            self._command_key = key
            self._command(("command", *key))

    def _apply(self, cmd: tuple[Any, ...]) -> None:
        if cmd[0] == "command":
            _, torque, speed = cmd
            for joint, per, share in zip(self._driver_joints, self._omega_per_speed, self._torque_share):
                omega, tau = speed * per, torque * share
                joint.set_drive_properties(0.0, tau / (self.settings.driver_saturation * omega), tau, "force")
                joint.set_drive_velocity_target(omega)
        else:
            super()._apply(cmd)

    def _sync_keys(self) -> None:
        super()._sync_keys()
        for cmd in self._commands:
            if cmd[0] == "command":
                self._command_key = (cmd[1], cmd[2])

    def _engine_set_coupling(self, coupled: bool) -> None:
        """2F-85: the linkage and the tendon couple the fingers at all times; 3-Finger: one motor per finger."""

    # ---- observation --------------------------------------------------------------------------------------
    def _engine_fingertips(self) -> np.ndarray:
        tips = np.array([(b.entity.pose.to_transformation_matrix() @ np.r_[f, 1.0])[:3]
                         for b, f in zip(self._pad_bodies, self._pad_faces_in_body)], dtype=float)
        return tips[self._to_grasp]

    def _engine_contacts(self) -> HandContacts:
        """Each contact of the object with a hand link: its normal force (impulse over the step) and depth."""
        dt = self.settings.timestep_s
        owner = self._shape_owner
        hits = []
        for c in self._system.get_contacts():
            s0, s1 = c.shapes
            name = owner.get(id(s0)) or owner.get(id(s1))
            if name is None or not (c.bodies[0] is self._body or c.bodies[1] is self._body):
                continue
            f = sum(abs(float(np.dot(pt.impulse, pt.normal))) for pt in c.points) / dt
            hits.append((name, f, max((-float(pt.separation) for pt in c.points), default=0.0)))
        return self._parts.sum(hits)

    def joint_positions(self) -> dict[str, float]:
        """Every moving URDF joint of the hand now (rad), by its URDF name."""
        q = np.asarray(self._art.get_qpos(), dtype=float)
        return {n: float(v) for n, v in zip(self._joint_names, q) if not n.startswith("slide_")}

    def _coupling_stretch(self) -> float:
        return 0.0  # no parametric coupling tendons on this hand
