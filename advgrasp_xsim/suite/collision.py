"""Can the hand reach the grasp? Box proxies of the palm and fingers against the object's BVH mesh, with coal.

The proxy is the toolkit's parametric Robotiq-dimensioned hand (backends/grippers.py, shared/grippers
README), not the articulated Robotiq models (a later issue): per finger a fingertip pad box and a link box
back to the palm, and a palm box, all at the pre-grasp opening (2F-85: pad inner faces 85 mm apart; 3-Finger:
fingertips on the 155 mm circle). Each box is extended backwards along the approach by the approach sweep,
which is exactly the volume it sweeps on a straight-line approach. A box collides if coal finds it touching
the object's surface BVH, or if it lies wholly inside the object (a surface BVH cannot see that, so box
centres are also tested for containment).

Hand frame: `s` along the approach (0 on the closing line / plane, negative toward the palm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.backends.grippers import PAD_2F85_M, PAD_3F_M
from advgrasp_xsim.grasps import STROKE_2F85_M, STROKE_3F_M
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.suite.settings import CollisionSettings

# Robotiq 2F-85 (MJCF, shared/grippers/README.md): pad tips 149.5 mm above the base frame, base 94 mm tall,
# 84.8 x 75 mm across; pad 37.5 mm long, so 149.5 - 94 - 37.5 = 18 mm of linkage between pad and palm.
PALM_2F_M = (0.0848, 0.075, 0.094)  # (along closing, across, along approach)
LINK_2F_M = 0.018
# Robotiq 3-Finger (URDF): palm collision box 133 x 130 across, 105 mm deep; the distal pad (40 mm) and
# about 40 mm of phalanges between it and the palm face; phalanx 30.7 mm wide, about 20 mm thick.
PALM_3F_M = (0.133, 0.130, 0.105)
LINK_3F_M = (0.0307, 0.020, 0.040)  # (across, thickness along closing, along approach)


@dataclass(frozen=True)
class ProxyBox:
    """An oriented box: full side lengths (m) along the columns of `rotation`, centre `centre_m` (object frame)."""

    size_m: tuple[float, float, float]
    rotation: np.ndarray
    centre_m: np.ndarray
    part: str


def _frame(closing: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """Columns (closing, across, approach), right-handed; closing made normal to the approach."""
    x = closing - approach * float(closing @ approach)
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(approach, x), approach])


def _box(size: tuple[float, float, float], R: np.ndarray, centre: np.ndarray, part: str,
         sweep: float, margin: float) -> ProxyBox:
    """A box, extended backwards (along -approach = -R[:, 2]) by `sweep` and grown by `margin` per side."""
    sx, sy, sz = size
    return ProxyBox((sx + 2 * margin, sy + 2 * margin, sz + sweep + 2 * margin), R,
                    centre - R[:, 2] * (sweep / 2), part)


def hand_proxy(grasp: Grasp, settings: CollisionSettings = CollisionSettings()) -> list[ProxyBox]:
    """The boxes of the hand at the pre-grasp opening, swept along the approach."""
    pts = grasp.contact_array()
    closing = grasp.closing_array()
    a = grasp.approach_array()
    sw, mg = settings.approach_sweep_m, settings.margin_m
    boxes: list[ProxyBox] = []
    if grasp.gripper == "two_finger":
        R = _frame(closing[0], a)
        x = R[:, 0]
        c = pts.mean(axis=0)
        c = c - a * float((c - pts[0]) @ a)  # on the first closing line's plane normal to the approach
        w, l_, t = PAD_2F85_M
        half_open = STROKE_2F85_M / 2
        for sign, part in ((-1.0, "finger0"), (1.0, "finger1")):
            u = sign * (half_open + t / 2)
            boxes.append(_box((t, w, l_), R, c + u * x, f"{part}_pad", sw, mg))
            boxes.append(_box((t, w, LINK_2F_M), R, c + u * x - a * (l_ / 2 + LINK_2F_M / 2), f"{part}_link", sw, mg))
        boxes.append(_box(PALM_2F_M, R, c - a * (l_ / 2 + LINK_2F_M + PALM_2F_M[2] / 2), "palm", sw, mg))
        return boxes
    w, l_, t = PAD_3F_M
    c = pts.mean(axis=0)
    radius = STROKE_3F_M / 2
    for i, d in enumerate(closing):
        R = _frame(d, a)
        d_in = R[:, 0]
        boxes.append(_box((t, w, l_), R, c - (radius + t / 2) * d_in, f"finger{i}_pad", sw, mg))
        lw, lt, ll = LINK_3F_M
        boxes.append(_box((lt, lw, ll), R, c - (radius + lt / 2) * d_in - a * (l_ / 2 + ll / 2), f"finger{i}_link",
                          sw, mg))
    R = _frame(closing[0], a)
    boxes.append(_box(PALM_3F_M, R, c - a * (l_ / 2 + LINK_3F_M[2] + PALM_3F_M[2] / 2), "palm", sw, mg))
    return boxes


class CollisionChecker:
    """Collision queries of hand proxies against one object (BVH built once)."""

    def __init__(self, obj: RigidObject, settings: CollisionSettings = CollisionSettings()):
        import coal

        self._coal = coal
        self.obj = obj
        self.settings = settings
        bvh = coal.BVHModelOBBRSS()
        verts = np.ascontiguousarray(obj.mesh.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(obj.mesh.faces, dtype=np.int32)
        bvh.beginModel(len(faces), len(verts))
        bvh.addVertices(verts)
        bvh.addTriangles(faces)
        bvh.endModel()
        self._bvh = bvh
        self._identity = coal.Transform3s()
        self._request = coal.CollisionRequest()

    def colliding_parts(self, grasp: Grasp) -> list[str]:
        """Names of the proxy boxes that touch or lie inside the object (empty: the hand reaches the grasp)."""
        boxes = hand_proxy(grasp, self.settings)
        hit = []
        for b in boxes:
            res = self._coal.CollisionResult()
            shape = self._coal.Box(*b.size_m)
            if self._coal.collide(shape, self._coal.Transform3s(b.rotation, b.centre_m), self._bvh,
                                  self._identity, self._request, res):
                hit.append(b.part)
        if len(hit) < len(boxes):
            inside = self.obj.mesh.contains(np.array([b.centre_m for b in boxes]))
            hit += [b.part for b, ins in zip(boxes, inside) if ins and b.part not in hit]
        return hit

    def free(self, grasp: Grasp) -> bool:
        """True when no part of the hand proxy meets the object."""
        return not self.colliding_parts(grasp)
