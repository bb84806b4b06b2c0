"""A minimal antipodal two-finger sampler, the stand-in until the suite's Dex-Net / GraspNet samplers land.

Candidates have the suite samplers' shape (`.grasp`, `.score`, `.width_m`), so the data pipeline calls any of
them the same way. Recipe: a surface point p1 (area-weighted), the inward normal tilted by an angle drawn
uniformly in [0, `max_tilt_deg`] (45 degrees: wide enough that many pairs fail force closure at mu 0.5, so
both classes are sampled), the ray from p1 along it to the far surface p2; kept if the jaw width |p2 - p1| is
in [2 mm, 80 mm] (the 2F-85 stroke less the start clearances) and the fingers, closing from outside along that
line, meet the surface within the stroke. Approach: uniform about the closing axis. Score: GS at mu 0.6.
No collision check with the palm (the labels are contact metrics only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.contacts import first_hits, resolve_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.metrics.evaluate import grasp_stability
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject

MIN_WIDTH_M = 0.002
MAX_WIDTH_M = 0.080


@dataclass(frozen=True)
class Candidate:
    """A sampled two-finger grasp, its sampler score (higher is better) and jaw width (m)."""

    grasp: Grasp
    score: float
    width_m: float


def _unit_perpendicular(axis: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(axis, helper)
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    phi = rng.uniform(0.0, 2 * np.pi)
    return np.cos(phi) * a + np.sin(phi) * b


def sample_antipodal(obj: RigidObject, rng: np.random.Generator, n: int, max_tilt_deg: float = 45.0,
                     max_tries: int | None = None) -> list[Candidate]:
    """Up to `n` antipodal candidates on `obj` (fewer if `max_tries` surface points run out)."""
    mesh = obj.mesh
    tris = np.asarray(mesh.triangles, dtype=float)
    area = np.asarray(mesh.area_faces, dtype=float)
    normals = np.asarray(mesh.face_normals, dtype=float)
    out: list[Candidate] = []
    tries = max_tries if max_tries is not None else 20 * n
    batch = max(16, n)
    done = 0
    while len(out) < n and done < tries:
        k = min(batch, tries - done)
        done += k
        faces = rng.choice(len(area), size=k, p=area / area.sum())
        r1, r2 = rng.random(k), rng.random(k)
        s = np.sqrt(r1)
        p1 = (tris[faces, 0] * (1 - s)[:, None] + tris[faces, 1] * (s * (1 - r2))[:, None]
              + tris[faces, 2] * (s * r2)[:, None])
        inward = -normals[faces]
        tilt = np.radians(rng.uniform(0.0, max_tilt_deg, size=k))
        dirs = np.array([np.cos(t) * d + np.sin(t) * _unit_perpendicular(d, rng) for t, d in zip(tilt, inward)])
        t_hit, _ = first_hits(tris, p1 + 1e-6 * dirs, dirs)
        for i in np.flatnonzero(np.isfinite(t_hit) & (t_hit >= MIN_WIDTH_M) & (t_hit <= MAX_WIDTH_M)):
            d = dirs[i]
            p2 = p1[i] + t_hit[i] * d
            grasp = Grasp(gripper="two_finger", contacts=[tuple(p1[i]), tuple(p2)], closing=[tuple(d), tuple(-d)],
                          approach=tuple(_unit_perpendicular(d, rng)))
            try:
                contacts = resolve_contacts(mesh, grasp)
            except UserError:
                continue
            width = float(np.linalg.norm(contacts.points[1] - contacts.points[0]))
            if not MIN_WIDTH_M <= width <= MAX_WIDTH_M:
                continue
            score = grasp_stability(contacts, obj.com, ContactModel(), grasp.approach_array())
            out.append(Candidate(grasp, score, width))
            if len(out) == n:
                break
    return out
