"""Engine-neutral parametric grippers: where each finger starts, the line it closes along, its fingertip shape.

Every backend builds its hand from a `GripperGeometry`, so PyBullet, MuJoCo and SAPIEN squeeze the same
fingertips along the same lines from the same start. The hand is a rigid frame (no palm collision: the
trial only needs the fingertips) carrying one prismatic finger per contact. Each finger is pushed with the
grip force along its closing axis; all close at the same speed limit from the same clearance (symmetric
closing) and are coupled from the end of closing on (they then move together; see Backend.close_fingers).

Dimensions (metres, kilograms), from `shared/grippers` (Robotiq models):
- two-finger: Robotiq 2F-85, 85 mm stroke, pad 22 mm wide x 37.5 mm long x 8 mm thick (MJCF pad box);
- three-finger: Robotiq 3-Finger, 155 mm opening, finger 30.7 mm wide; the pad length (40 mm) is an
  approximation of the distal phalanx's flat face;
- `point` fingertips are 5 mm spheres (one contact each, the analytic soft-finger model).

Each finger starts `START_CLEARANCE_M` before the first point its fingertip would touch when swept along
its closing line (computed over the collision geometry, so a pad never starts inside a hull), hence all
fingers touch at the same joint travel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from advgrasp_xsim.contacts import first_hits, resolve_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.grasps import STROKE_2F85_M, STROKE_3F_M
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

Fingertip = Literal["pad", "point"]
FINGERTIPS: tuple[str, ...] = ("pad", "point")

#: Pad (width, length, thickness) in metres: width across the finger, length along the approach, thickness along
#: closing.
PAD_2F85_M = (0.022, 0.0375, 0.008)
PAD_3F_M = (0.0307, 0.040, 0.008)
POINT_RADIUS_M = 0.005
FINGER_MASS_KG = 0.1
HAND_MASS_KG = 1.0
START_CLEARANCE_M = 0.01
MIN_CLEARANCE_M = 0.001
#: Closing lines of a parallel jaw must be antiparallel to within this angle and coincide to within this offset.
PARALLEL_TOL_DEG = 1.0
COAXIAL_TOL_M = 0.002


@dataclass(frozen=True)
class FingerGeometry:
    """One finger in the object frame (= world frame at the start of a trial), metres.

    `tip_start_m` is the fingertip's reference point (the centre of the pad's front face, or the front of the
    sphere) at joint travel 0; the finger moves along `closing` (unit). `width_axis` and `length_axis` orient
    the pad (thickness along `closing`). `contact_m` is the resolved contact of the grasp line on the mesh.
    """

    contact_m: np.ndarray
    closing: np.ndarray
    tip_start_m: np.ndarray
    width_axis: np.ndarray
    length_axis: np.ndarray

    def rotation(self) -> np.ndarray:
        """3x3 rotation whose columns are (closing, width, length): the finger frame in the object frame."""
        return np.column_stack([self.closing, self.width_axis, self.length_axis])


@dataclass(frozen=True)
class GripperGeometry:
    """A parametric hand for one grasp: fingers, fingertip kind and size, masses, and where the hand lifts."""

    gripper: str
    fingertip: Fingertip
    fingers: tuple[FingerGeometry, ...]
    pad_size_m: tuple[float, float, float]
    point_radius_m: float
    finger_mass_kg: float
    hand_mass_kg: float
    clearance_m: float
    centre_m: np.ndarray
    lift_direction: np.ndarray

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)


def _perpendicular(axis: np.ndarray, preferred: np.ndarray) -> np.ndarray:
    """The component of `preferred` normal to `axis`, unit; falls back to any normal if they are parallel."""
    v = preferred - axis * float(axis @ preferred)
    if np.linalg.norm(v) < 1e-6:
        helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        v = helper - axis * float(axis @ helper)
    return v / np.linalg.norm(v)


def finger_axes(closing: np.ndarray, approach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A fingertip's (width axis, length axis), unit: the finger extends back toward the hand (against the
    approach), normal to its closing direction."""
    length_axis = _perpendicular(closing, -approach)
    return np.cross(length_axis, closing), length_axis


def _first_touch(points: np.ndarray, contact: np.ndarray, closing: np.ndarray, width_axis: np.ndarray,
                 length_axis: np.ndarray, half_w: float, half_l: float, round_tip: bool) -> float:
    """Signed travel (m, along `closing`, relative to the contact) at which the fingertip first meets `points`.

    Only points inside the fingertip's footprint (a rectangle for a pad, a disc for a sphere) can be met. The
    contact itself lies on the surface, so the answer is never positive; it is negative when some geometry
    sticks out toward the finger beyond the resolved contact. Points behind the contact (the far side of the
    object) are ignored: the finger cannot reach them first.
    """
    d = points - contact
    a, b, s = d @ width_axis, d @ length_axis, d @ closing
    inside = (a * a + b * b <= half_w * half_w) if round_tip else ((np.abs(a) <= half_w) & (np.abs(b) <= half_l))
    return min(0.0, float(np.min(s[inside]))) if np.any(inside) else 0.0


def _line_entry(triangles: np.ndarray | None, contact: np.ndarray, closing: np.ndarray) -> float:
    """Signed travel (m, relative to the contact) where the closing line enters the collision geometry."""
    if triangles is None or len(triangles) == 0:
        return 0.0
    back = 1.0  # start the ray well outside any graspable object
    t, f = first_hits(triangles, (contact - back * closing)[None, :], closing[None, :])
    return min(0.0, float(t[0]) - back) if f[0] >= 0 else 0.0


def _lines_centre(points: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Least-squares point nearest to all lines (point, unit direction). Along a direction the lines (nearly)
    share, e.g. the Robotiq 3-Finger's side-by-side fingers against the middle one, it is midway between the
    points instead of running off to where near-parallel lines meet."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for p, d in zip(points, dirs):
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ p
    w, V = np.linalg.eigh(A)
    along = np.asarray(points, dtype=float) @ V  # the points in A's eigenbasis
    shared = w < 0.05 * w.max()
    y = np.where(shared, 0.5 * (along.min(axis=0) + along.max(axis=0)), (V.T @ b) / np.where(shared, 1.0, w))
    return V @ y


def build_gripper(
    obj: RigidObject,
    grasp: Grasp,
    fingertip: Fingertip,
    collision_points: np.ndarray | None = None,
    collision_triangles: np.ndarray | None = None,
    gravity: np.ndarray | None = None,
) -> GripperGeometry:
    """The hand for `grasp` on `obj`: UserError if the grasp does not fit the gripper's stroke or geometry.

    `collision_points` (k, 3) and `collision_triangles` (t, 3, 3) describe the collision geometry the engine
    will use (convex pieces); the start clearance is measured against it (default: the mesh).
    """
    if fingertip not in FINGERTIPS:
        raise UserError(f"unknown fingertip {fingertip!r}; use pad or point")
    contacts = resolve_contacts(obj.mesh, grasp)
    closing = grasp.closing_array()
    approach = grasp.approach_array()
    pts = obj.mesh.vertices if collision_points is None else np.asarray(collision_points, dtype=float)
    tris = obj.mesh.triangles if collision_triangles is None else np.asarray(collision_triangles, dtype=float)
    pad = PAD_2F85_M if grasp.gripper == "two_finger" else PAD_3F_M
    round_tip = fingertip == "point"
    half_w, half_l = (POINT_RADIUS_M, POINT_RADIUS_M) if round_tip else (pad[0] / 2, pad[1] / 2)

    if grasp.gripper == "two_finger":
        cosang = float(closing[0] @ closing[1])
        if cosang > -np.cos(np.radians(PARALLEL_TOL_DEG)):
            raise UserError("a parallel-jaw grasp needs opposite closing directions; these are "
                            f"{np.degrees(np.arccos(np.clip(-cosang, -1, 1))):.1f} degrees from antiparallel")
        d = contacts.points[1] - contacts.points[0]
        offset = float(np.linalg.norm(d - closing[0] * float(d @ closing[0])))
        if offset > COAXIAL_TOL_M:
            raise UserError(f"the two closing lines are {offset * 1000:.1f} mm apart; a parallel jaw's fingers "
                            "close along one line")

    axes = []
    touches = []
    for i in range(len(closing)):
        width_axis, length_axis = finger_axes(closing[i], approach)
        axes.append((width_axis, length_axis))
        touches.append(min(_first_touch(pts, contacts.points[i], closing[i], width_axis, length_axis,
                                        half_w, half_l, round_tip),
                           _line_entry(tris, contacts.points[i], closing[i])))
    first = np.array([contacts.points[i] + touches[i] * closing[i] for i in range(len(closing))])

    centre_lines = _lines_centre(contacts.points, closing)
    if grasp.gripper == "two_finger":
        width = float((first[0] - first[1]) @ closing[1])
        clearance = min(START_CLEARANCE_M, (STROKE_2F85_M - width) / 2)
        if clearance < MIN_CLEARANCE_M:
            raise UserError(f"{obj.name}: {width * 1000:.1f} mm between the fingertips' first contacts, more than "
                            f"the two-finger stroke allows ({STROKE_2F85_M * 1000:.0f} mm)")
    else:
        reach = max(float(np.linalg.norm(f - centre_lines)) for f in first)
        clearance = min(START_CLEARANCE_M, STROKE_3F_M / 2 - reach)
        if clearance < MIN_CLEARANCE_M:
            raise UserError(f"{obj.name}: a fingertip's first contact is {reach * 1000:.1f} mm from the hand centre, "
                            f"beyond the three-finger opening radius ({STROKE_3F_M * 500:.1f} mm)")

    fingers = tuple(
        FingerGeometry(
            contact_m=contacts.points[i].copy(),
            closing=closing[i].copy(),
            tip_start_m=first[i] - clearance * closing[i],
            width_axis=axes[i][0],
            length_axis=axes[i][1],
        )
        for i in range(len(closing))
    )
    g = np.array([0.0, 0.0, -9.81]) if gravity is None else np.asarray(gravity, dtype=float)
    lift = -g / np.linalg.norm(g)
    return GripperGeometry(
        gripper=grasp.gripper,
        fingertip=fingertip,
        fingers=fingers,
        pad_size_m=pad,
        point_radius_m=POINT_RADIUS_M,
        finger_mass_kg=FINGER_MASS_KG,
        hand_mass_kg=HAND_MASS_KG,
        clearance_m=float(clearance),
        centre_m=contacts.points.mean(axis=0),
        lift_direction=lift,
    )
