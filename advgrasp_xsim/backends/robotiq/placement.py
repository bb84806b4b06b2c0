"""The Robotiq hand's pose for a grasp: pads' centres on the closing lines, approach along the grasp's, at the
opening the width needs; collision of any hand link with the object at that start is an error.

Two-finger (2F-85): the base link's +y is finger 0's closing direction (the left pad's inward normal), its +z
the approach (the fingers point along +z). The driver angle at contact makes the pads' front faces exactly
`width_m` apart; the base is placed so that at that angle the faces' centres sit on the first contacts the
parametric geometry found (`GripperGeometry`, measured on the collision pieces). The hand starts
`clearance_m` wider on each side, at the same base pose: the pads ride up by a few millimetres while they
close (the linkage), as on the real gripper.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from advgrasp_xsim.backends.base import Pose
from advgrasp_xsim.backends.grippers import GripperGeometry
from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
from advgrasp_xsim.backends.robotiq.models import RobotiqModel
from advgrasp_xsim.errors import HandUnreachable, UserError
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

#: Placement solves the driver angle to this tolerance in pad separation (m).
SEPARATION_TOL_M = 1e-6


@dataclass(frozen=True)
class HandPlacement:
    """Where the articulated hand starts for one grasp (object frame = world frame at the start; SI units)."""

    model: RobotiqModel
    base_pose: Pose
    approach: np.ndarray
    joints_start: dict[str, float]
    joints_contact: dict[str, float]
    pad_centres_m: np.ndarray
    closing: np.ndarray
    width_m: float
    clearance_m: float
    #: model finger k (RobotiqModel.pad_links order) executes grasp finger grasp_finger[k]; engines report
    #: fingertips and contacts in the grasp's order (the health checks and results use it)
    grasp_finger: tuple[int, ...] = (0, 1)
    #: links other than the pads that touch the object at the contact opening (`links_at_contact`)
    links_at_contact: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=())

    def base_matrix(self) -> np.ndarray:
        """4x4 object <- base link transform."""
        T = np.eye(4)
        T[:3, :3] = self.base_pose.rotation().as_matrix()
        T[:3, 3] = self.base_pose.position
        return T


def _separation(kin: UrdfKinematics, driver: str, q: float) -> float:
    f = kin.pad_faces(kin.configure({driver: q}))
    return float((f.centres_m[1] - f.centres_m[0]) @ f.normals[0])


def driver_for_separation(kin: UrdfKinematics, separation_m: float) -> float:
    """The 2F-85 driver angle (rad) at which the pads' front faces are `separation_m` apart (bisection: the
    separation falls monotonically over the joint range); HandUnreachable outside the stroke."""
    driver = kin.model.actuated[0]
    lo, hi = kin.joint_limits[driver]
    s_lo, s_hi = _separation(kin, driver, lo), _separation(kin, driver, hi)
    if not (s_hi - SEPARATION_TOL_M <= separation_m <= s_lo + SEPARATION_TOL_M):
        raise HandUnreachable(f"the Robotiq 2F-85 pads open {s_hi * 1000:.1f}-{s_lo * 1000:.1f} mm; the grasp needs "
                        f"{separation_m * 1000:.1f} mm")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _separation(kin, driver, mid) > separation_m:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-9:
            break
    return 0.5 * (lo + hi)


def first_contacts(gripper: GripperGeometry) -> np.ndarray:
    """Where each parametric fingertip first touches the collision geometry (n, 3)."""
    return np.array([f.tip_start_m + gripper.clearance_m * f.closing for f in gripper.fingers])


def place_two_finger(obj: RigidObject, grasp: Grasp, gripper: GripperGeometry, model: RobotiqModel) -> HandPlacement:
    kin = UrdfKinematics(model)
    driver = model.actuated[0]
    first = first_contacts(gripper)
    closing = np.array([f.closing for f in gripper.fingers])
    width = float((first[0] - first[1]) @ closing[1])
    q_contact = driver_for_separation(kin, width)
    lo = kin.joint_limits[driver][0]
    open_sep = _separation(kin, driver, lo)
    clearance = min(gripper.clearance_m, (open_sep - width) / 2)
    q_start = driver_for_separation(kin, width + 2 * clearance)

    approach = grasp.approach_array()
    y = closing[0]
    z = approach - y * float(approach @ y)
    if np.linalg.norm(z) < 1e-6:
        raise HandUnreachable("the approach direction is along the closing line; a parallel jaw cannot approach "
                              "that way")
    z /= np.linalg.norm(z)
    R = np.column_stack([np.cross(y, z), y, z])
    faces_contact = kin.pad_faces(kin.configure({driver: q_contact}))
    t = first.mean(axis=0) - R @ faces_contact.centres_m.mean(axis=0)
    base = Pose(t, Rotation.from_matrix(R).as_quat())
    faces_start = kin.pad_faces(kin.configure({driver: q_start}))
    placement = HandPlacement(
        model=model, base_pose=base, approach=z, joints_start=kin.configure({driver: q_start}),
        joints_contact=kin.configure({driver: q_contact}), pad_centres_m=base.apply(faces_start.centres_m),
        closing=closing, width_m=width, clearance_m=float(clearance))
    return placement


def links_at_contact(obj: RigidObject, placement: HandPlacement, kin: UrdfKinematics | None = None,
                     obj_bvh: Any = None) -> list[str]:
    """Links other than the pads that touch the object when the pads reach the contacts: there the linkage
    (the 2F-85's inner knuckles, the 3-Finger's medial phalanges) takes part of the squeeze, as on the real hand,
    and the pads carry less than the grip force (measured: nothing at all on the conformance box)."""
    hits = colliding_links(obj, placement, kin, joints=placement.joints_contact, obj_bvh=obj_bvh)
    return [link for link in hits if link not in placement.model.pad_links]


def object_bvh(obj: RigidObject) -> Any:
    """The object mesh as a coal BVH, built once for the collision queries of one placement."""
    import coal

    return _bvh(coal, obj.mesh.vertices, obj.mesh.faces)


def colliding_links(obj: RigidObject, placement: HandPlacement, kin: UrdfKinematics | None = None,
                    joints: dict[str, float] | None = None, obj_bvh: Any = None) -> list[str]:
    """Links of the hand at `joints` (default: its start opening) that touch or lie inside the object mesh
    (coal BVH queries; `obj_bvh` from `object_bvh`, built here when not given)."""
    import coal

    kin = kin if kin is not None else UrdfKinematics(placement.model)
    obj_bvh = obj_bvh if obj_bvh is not None else object_bvh(obj)
    identity = coal.Transform3s()
    T = placement.base_matrix()
    hits: list[str] = []
    meshes = kin.collision_meshes(placement.joints_start if joints is None else joints)
    for link, mesh in meshes:
        if link in hits:
            continue
        v = mesh.vertices @ T[:3, :3].T + T[:3, 3]
        res = coal.CollisionResult()
        if coal.collide(_bvh(coal, v, mesh.faces), identity, obj_bvh, identity, coal.CollisionRequest(), res):
            hits.append(link)
        elif bool(obj.mesh.contains(v.mean(axis=0)[None, :])[0]):
            hits.append(link)
    return hits


def _bvh(coal, vertices: np.ndarray, faces: np.ndarray):
    m = coal.BVHModelOBBRSS()
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    m.beginModel(len(f), len(v))
    m.addVertices(v)
    m.addTriangles(f)
    m.endModel()
    return m


def place_hand(obj: RigidObject, grasp: Grasp, gripper: GripperGeometry, model: RobotiqModel,
               check_collision: bool = True) -> HandPlacement:
    """The start pose and opening of `model` for `grasp` (HandUnreachable: out of reach, or colliding); its notes say
    which links other than the pads will touch the object at the contact opening."""
    if model.gripper != grasp.gripper:
        raise UserError(f"the {model.key} model executes {model.gripper} grasps, not {grasp.gripper}")
    if grasp.gripper == "two_finger":
        p = place_two_finger(obj, grasp, gripper, model)
        name = f"Robotiq 2F-85 at its start opening ({(p.width_m + 2 * p.clearance_m) * 1000:.1f} mm)"
    else:
        p = place_three_finger(obj, grasp, gripper, model)
        name = "Robotiq 3-Finger at its start opening"
    kin, bvh = UrdfKinematics(model), object_bvh(obj)
    if check_collision:
        hits = colliding_links(obj, p, kin, obj_bvh=bvh)
        if hits:
            raise HandUnreachable(f"{obj.name}: the {name} collides with the object: {', '.join(hits)}")
    touching = links_at_contact(obj, p, kin, obj_bvh=bvh)
    if touching:
        p = dataclasses.replace(p, links_at_contact=tuple(touching), notes=p.notes + (
            f"at the contact opening {', '.join(touching)} also touch the object: the pads share the squeeze",))
    return p


def three_finger_closing_directions(model: RobotiqModel) -> np.ndarray:
    """Unit closing directions (3, 3) of the 3-Finger's fingertips in the palm frame, over the scissor joints'
    whole range (rows: finger_1, finger_2, finger_middle at the range's two ends, stacked (2, 3, 3))."""
    kin = UrdfKinematics(model)
    fingers = ("finger_1", "finger_2", "finger_middle")
    out = []
    for end in (0, 1):
        base = {"palm_finger_1_joint": kin.joint_limits["palm_finger_1_joint"][end],
                "palm_finger_2_joint": kin.joint_limits["palm_finger_2_joint"][1 - end]}
        for f in fingers:
            base |= {f"{f}_joint_2": 0.0, f"{f}_joint_3": kin.joint_limits[f"{f}_joint_3"][1]}
        links = [f"{f}_link_3" for f in fingers]
        a = kin.transforms({**base, **{f"{f}_joint_1": 0.6 for f in fingers}}, links)
        b = kin.transforms({**base, **{f"{f}_joint_1": 0.65 for f in fingers}}, links)
        d = np.array([b[name][:3, 3] - a[name][:3, 3] for name in links])
        d[:, 1] = 0.0  # the closing direction in the plane normal to the approach (palm y)
        out.append(d / np.linalg.norm(d, axis=1, keepdims=True))
    return np.array(out)


#: the 3-Finger's IK must put each pad face centre within this distance (m) and angle (degrees) of its contact
IK_TOL_M = 0.001
IK_TOL_DEG = 5.0
FINGERS_3F = ("finger_1", "finger_2", "finger_middle")
#: starting points of the 3-Finger's IK (joints 1-3 of each finger, then the two scissor joints), tried in turn
_IK_SEEDS = ([0.6, 0.3, -0.6] * 3 + [0.0, 0.0], [0.6, 0.3, -0.6] * 3 + [-0.15, 0.15],
             [0.6, 0.3, -0.6] * 3 + [0.15, -0.15], [0.6, 0.05, -0.6] * 3 + [0.0, 0.0])


def _assign_three_fingers(c: np.ndarray, points: np.ndarray, approach: np.ndarray) -> tuple[int, int, int]:
    """Grasp fingers for (finger_1, finger_2, finger_middle): the two closing directions closest to parallel go
    to fingers 1 and 2 (finger_1 the one on the palm's +z side), the third to the middle finger."""
    pairs = [(float(c[i] @ c[j]), i, j) for i, j in ((0, 1), (0, 2), (1, 2))]
    _, i, j = max(pairs)
    k = ({0, 1, 2} - {i, j}).pop()
    x = c[i] + c[j] - c[k]
    x = x - approach * float(x @ approach)
    z = np.cross(x, approach)
    return (i, j, k) if float(points[i] @ z) >= float(points[j] @ z) else (j, i, k)


def place_three_finger(obj: RigidObject, grasp: Grasp, gripper: GripperGeometry, model: RobotiqModel) -> HandPlacement:
    """The Robotiq 3-Finger (URDF) for a three-finger grasp.

    Its fingers 1 and 2 close side by side, nearly parallel, against the middle finger (measured from the
    model over the scissor joints' range): a grasp whose closest two closing directions are farther from
    parallel than that is refused with both angles. Otherwise the palm (y along the approach, x along fingers
    1 and 2's closing) and all joints (three per finger, two scissor joints) are solved by least squares so
    that each distal phalanx's inner face centre lies on its first contact, facing along its closing line;
    the solution must meet IK_TOL_M / IK_TOL_DEG. The start opens each finger's joint_1 until its face is
    `clearance_m` back along the closing line (joints 2 and 3 keep their contact values: the engines hold them
    with stiff drives and squeeze with joint_1, a fully actuated stand-in for the real underactuated finger).
    """
    from scipy.optimize import least_squares

    dirs = three_finger_closing_directions(model)
    spread = max(float(np.degrees(np.arccos(np.clip(d[0] @ d[1], -1, 1)))) for d in dirs)
    a = grasp.approach_array()
    c = np.array([f.closing for f in gripper.fingers])
    cp = c - np.outer(c @ a, a)
    cp /= np.linalg.norm(cp, axis=1, keepdims=True)
    pairs = [float(np.degrees(np.arccos(np.clip(cp[i] @ cp[j], -1, 1)))) for i, j in ((0, 1), (0, 2), (1, 2))]
    closest = min(pairs)
    if closest > spread + 1.0:
        raise HandUnreachable(f"the Robotiq 3-Finger closes fingers 1 and 2 within {spread:.1f} degrees of parallel, "
                        f"against its middle finger; this grasp's closest two closing directions are {closest:.1f} "
                        "degrees apart, so no placement of the real hand executes it")
    first = first_contacts(gripper)
    order = _assign_three_fingers(cp, first, a)
    x = cp[order[0]] + cp[order[1]] - cp[order[2]]
    x = x - a * float(x @ a)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, a, np.cross(x, a)])  # palm axes in the object frame
    kin = UrdfKinematics(model)
    names = [f"{f}_joint_{k}" for f in FINGERS_3F for k in (1, 2, 3)] + ["palm_finger_1_joint", "palm_finger_2_joint"]
    lo = np.array([kin.joint_limits[n][0] for n in names] + [-1.0] * 3)
    hi = np.array([kin.joint_limits[n][1] for n in names] + [1.0] * 3)
    targets = [R.T @ first[g] for g in order]  # in the palm frame, up to the palm's position (solved)
    normals = [R.T @ c[g] for g in order]
    nominal = np.array([0.6, 0.3, -0.6] * 3 + [0.0, 0.0])

    def joints(u: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(names, u[:11])}

    def residual(u: np.ndarray) -> np.ndarray:
        f = kin.pad_faces(joints(u))
        out = [f.centres_m[k] + u[11:] - targets[k] for k in range(3)]
        out += [0.02 * (f.normals[k] - normals[k]) for k in range(3)]
        out.append(1e-3 * (u[:11] - nominal))
        return np.concatenate(out)

    def solve(seed: np.ndarray) -> tuple[Any, float, float]:
        f0 = kin.pad_faces(joints(seed))
        u0 = np.concatenate([seed, np.mean(targets, axis=0) - f0.centres_m.mean(axis=0)])
        sol = least_squares(residual, np.clip(u0, lo, hi), bounds=(lo, hi), xtol=1e-12, ftol=1e-12, max_nfev=400)
        faces = kin.pad_faces(joints(sol.x))
        err_m = max(float(np.linalg.norm(faces.centres_m[k] + sol.x[11:] - targets[k])) for k in range(3))
        err_deg = max(float(np.degrees(np.arccos(np.clip(faces.normals[k] @ normals[k], -1, 1)))) for k in range(3))
        return sol, err_m, err_deg

    # the nominal pre-shape first; when it ends in a local minimum, the scissor's ends and flatter fingers
    best = None
    for seed in _IK_SEEDS:
        tried = solve(np.asarray(seed, dtype=float))
        if best is None or tried[1] / IK_TOL_M + tried[2] / IK_TOL_DEG < best[1] / IK_TOL_M + best[2] / IK_TOL_DEG:
            best = tried
        if tried[1] <= IK_TOL_M and tried[2] <= IK_TOL_DEG:
            break
    assert best is not None
    sol, err_m, err_deg = best
    if err_m > IK_TOL_M or err_deg > IK_TOL_DEG:
        raise HandUnreachable(f"the Robotiq 3-Finger cannot put its pads on this grasp's contacts: best placement "
                        f"{err_m * 1000:.1f} mm / {err_deg:.1f} degrees off (tolerance {IK_TOL_M * 1000:.0f} mm / "
                        f"{IK_TOL_DEG:.0f} degrees)")
    contact = joints(sol.x)
    start = dict(contact)
    clearances = []
    for k, fname in enumerate(FINGERS_3F):
        j1 = f"{fname}_joint_1"

        def back(q: float, k: int = k, j1: str = j1) -> float:
            f = kin.pad_faces({**contact, j1: q})
            return float((targets[k] - sol.x[11:] - f.centres_m[k]) @ normals[k])

        q_lo, q_hi = kin.joint_limits[j1][0], contact[j1]
        want = gripper.clearance_m
        if back(q_lo) <= want:
            start[j1] = q_lo
            clearances.append(back(q_lo))
            continue
        for _ in range(50):
            mid = 0.5 * (q_lo + q_hi)
            if back(mid) > want:
                q_lo = mid
            else:
                q_hi = mid
        start[j1] = 0.5 * (q_lo + q_hi)
        clearances.append(want)
    base = Pose(R @ sol.x[11:], Rotation.from_matrix(R).as_quat())
    placement = HandPlacement(
        model=model, base_pose=base, approach=a, joints_start=start, joints_contact=contact,
        pad_centres_m=base.apply(kin.pad_faces(start).centres_m), closing=c[list(order)],
        width_m=float(np.mean([np.linalg.norm(first[g] - first.mean(axis=0)) for g in order]) * 2),
        clearance_m=float(min(clearances)), grasp_finger=order,
        notes=(f"pads within {err_m * 1000:.2f} mm / {err_deg:.2f} degrees of the contacts",))
    return placement


def side_by_side_three_finger_grasp(obj: RigidObject, spacing_m: float = 0.036) -> Grasp:
    """A top-down three-finger grasp the Robotiq 3-Finger can execute: two fingers side by side (`spacing_m`
    apart) on one face across the object's thinner horizontal axis through the CoM, the third opposite them."""
    lo, hi = obj.mesh.bounds
    ext = hi - lo
    axis = 0 if ext[0] <= ext[1] else 1
    other = 1 - axis
    e = np.zeros(3)
    e[axis] = 1.0
    s = np.zeros(3)
    s[other] = spacing_m / 2
    c = obj.com.copy()
    near = c.copy()
    near[axis] = lo[axis]
    far = c.copy()
    far[axis] = hi[axis]
    return Grasp(gripper="three_finger", contacts=[tuple(near + s), tuple(near - s), tuple(far)],
                 closing=[tuple(e), tuple(e), tuple(-e)], approach=(0.0, 0.0, -1.0))


#: The conformance box (1 kg, 0.06 x 0.10 m) made short enough along the approach that only the pads touch it:
#: 5 cm for the 2F-85 (6 cm reaches its inner knuckles), 3 cm for the 3-Finger (6 cm reaches its medial phalanges).
PADS_ONLY_BOX = {"two_finger": "builtin:box?size=0.06,0.1,0.05", "three_finger": "builtin:box?size=0.06,0.1,0.03"}


def pads_only_box_case(gripper: str) -> tuple[RigidObject, Grasp]:
    """The conformance case of the articulated hands: `PADS_ONLY_BOX` with the default two-finger grasp, or the
    side-by-side three-finger one."""
    from advgrasp_xsim.grasps import default_grasp
    from advgrasp_xsim.models import ObjectSpec
    from advgrasp_xsim.objects import load_object

    obj = load_object(ObjectSpec(source=PADS_ONLY_BOX[gripper], mass=1.0))
    return obj, default_grasp(obj) if gripper == "two_finger" else side_by_side_three_finger_grasp(obj)
