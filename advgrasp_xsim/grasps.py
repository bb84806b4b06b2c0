"""Default grasps for an object, so that built-in objects run with no grasp file.

Two-finger: a top-down parallel-jaw grasp through the CoM along the horizontal axis (x or y) on which the
object is thinner; for a flat object wider than the stroke both ways, a side grasp along z (approach x).
Three-finger: three fingers in the horizontal plane through the CoM, 120 degrees apart, closing toward the CoM.
Both stay within the Robotiq 2F-85 stroke (85 mm) where the object allows.
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

STROKE_2F85_M = 0.085
#: Three-finger gripper opening (diameter of the circle the fingertips can open to), metres.
STROKE_3F_M = 0.155


def default_grasp(obj: RigidObject, gripper: str = "two_finger") -> Grasp:
    """A grasp through the object's CoM, top-down approach; UserError if the object is too wide for the gripper."""
    lo, hi = obj.mesh.bounds
    ext = hi - lo
    c = obj.com
    if gripper == "two_finger":
        axis = 0 if ext[0] <= ext[1] else 1
        approach = (0.0, 0.0, -1.0)
        if ext[axis] >= STROKE_2F85_M and ext[2] < STROKE_2F85_M:
            axis, approach = 2, (1.0, 0.0, 0.0)
        if ext[axis] >= STROKE_2F85_M:
            raise UserError(f"{obj.name}: {ext[axis]:.3f} m across its thinnest side, wider than the "
                            f"two-finger stroke ({STROKE_2F85_M} m); give a grasp file")
        e = np.zeros(3)
        e[axis] = 1.0
        half = ext[axis] / 2
        return Grasp(gripper="two_finger", contacts=[tuple(c + half * e), tuple(c - half * e)],
                     closing=[tuple(-e), tuple(e)], approach=approach)
    if gripper == "three_finger":
        r = float(np.max(ext[:2])) / 2
        if 2 * r >= STROKE_3F_M:
            raise UserError(f"{obj.name}: {2 * r:.3f} m wide, more than the three-finger opening ({STROKE_3F_M} m)")
        ang = np.radians([90.0, 210.0, 330.0])
        dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)
        pts = c + r * dirs
        return Grasp(gripper="three_finger", contacts=[tuple(p) for p in pts],
                     closing=[tuple(-d) for d in dirs], approach=(0.0, 0.0, -1.0))
    raise UserError(f"unknown gripper {gripper!r}; use two_finger or three_finger")


def check_grasp_geometry(obj: RigidObject, grasp: Grasp, same_way: bool = True) -> None:
    """Refuse grasps no gripper could execute, before any metric or engine sees them (UserError):

    - a finger whose closing line points away from the object: seen from its contact point, moving along
      its closing direction never meets the surface (the object lies behind the finger);
    - two fingers closing the same way (closing directions less than 90 degrees apart): they push the
      object along together and cannot squeeze it (skipped with `same_way=False`: the attack reports such a
      grasp as "LC = 0, nothing balances gravity", which says more).
    """
    from advgrasp_xsim.contacts import first_hits

    pts, closing = grasp.contact_array(), grasp.closing_array()
    n = len(pts)
    for i in range(n if same_way else 0):
        for j in range(i + 1, n):
            cos = float(closing[i] @ closing[j])
            if cos > 0.0:
                ang = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
                raise UserError(f"fingers {i} and {j} close the same way (their closing directions are {ang:.1f} "
                                "degrees apart, less than 90): they cannot squeeze the object")
    diag = float(np.linalg.norm(obj.mesh.extents))
    ahead = pts + 1e-6 * diag * closing  # just past a contact given on the surface itself
    t, _ = first_hits(np.asarray(obj.mesh.triangles), ahead, closing)
    inside = obj.mesh.contains(ahead)
    for i in np.flatnonzero(~np.isfinite(t) & ~inside).tolist():
        raise UserError(f"finger {i}: its closing direction {np.round(closing[i], 3).tolist()} points away from the "
                        f"object (nothing lies ahead of its contact point {np.round(pts[i], 4).tolist()})")
