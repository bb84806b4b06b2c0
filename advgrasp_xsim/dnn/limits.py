"""How much of the training label a classifier of the closing region can recover: a ceiling from the contacts.

The label (force closure at mu 0.5, `labels.py`) depends on both contact normals, on the contact points and
on the centre of mass (torques). The depth camera of the pose rule sees finger 0's contact face, not finger
1's, and no crop shows the centre of mass. This measures, on the balanced grasps the data pipeline keeps
(same sampler, seed and balancing as `data.object_examples`), the best balanced accuracy of
- a threshold on the visible contact's angle alone (the angle between its inward normal and the closing
  line), and
- thresholds on both contacts' angles (a box rule on the exact, noise-free angles),
which bound what a rule on what the crop shows can reach: the second is what a perfect reading of both
contact faces would give.

Run:  python -m advgrasp_xsim.dnn.limits 923 953      (pybullet_data:random/923 .. 952)
"""

from __future__ import annotations

import json
import sys

import numpy as np

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.dnn import data
from advgrasp_xsim.dnn.labels import label_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.objects import load_object


def contact_angles(sources: list[str], seed: int = 0, pool: int = data.POOL,
                   per_class: int = data.PER_CLASS) -> np.ndarray:
    """(n, 3): visible angle (deg), hidden angle (deg), label (1 good) of the balanced grasps of `sources`."""
    rows: list[tuple[float, float, int]] = []
    for s in sources:
        try:
            obj = load_object(s)
        except UserError:
            continue
        by: dict[bool, list[tuple[float, float, int]]] = {True: [], False: []}
        for c in data.suite_sampler(obj, data.object_rng(seed, s), pool):
            contacts = resolve_contacts(obj.mesh, c.grasp)
            lab = label_contacts(contacts, obj.com, c.grasp.approach_array())
            line = contacts.points[1] - contacts.points[0]
            line = line / np.linalg.norm(line)
            a0 = float(np.degrees(np.arccos(np.clip(contacts.normals[0] @ line, -1.0, 1.0))))
            a1 = float(np.degrees(np.arccos(np.clip(-contacts.normals[1] @ line, -1.0, 1.0))))
            by[lab.good].append((a0, a1, int(lab.good)))
        k = min(per_class, len(by[True]), len(by[False]))
        rows += by[True][:k] + by[False][:k]
    return np.asarray(rows, dtype=float).reshape(-1, 3)


def ceilings(rows: np.ndarray) -> dict:
    """Best balanced accuracy of threshold rules on the visible angle, and on both angles."""
    y = rows[:, 2].astype(bool)

    def bal(pred: np.ndarray) -> float:
        return float(0.5 * ((pred & y).sum() / y.sum() + (~pred & ~y).sum() / (~y).sum()))

    ts = np.linspace(0.0, 90.0, 91)
    a0 = rows[:, 0][:, None]
    one = max(bal(col) for col in (a0 <= ts).T)
    both = max(bal((rows[:, 0] <= t0) & (rows[:, 1] <= t1)) for t0 in ts for t1 in ts)
    return {"grasps": len(rows), "good": int(y.sum()), "visible_angle_only": one, "both_angles": both}


if __name__ == "__main__":
    lo, hi = int(sys.argv[1]), int(sys.argv[2])
    print(json.dumps(ceilings(contact_angles([f"pybullet_data:random/{k}" for k in range(lo, hi)]))))
