"""`dexnet` family: the Dex-Net 2.0 antipodal sampler, ranked by robust epsilon quality.

Recipe (Mahler et al. 2017, re-implemented; no network): surface points; per point, grasp axes drawn inside
the friction cone about the inward normal; each axis resolved as a parallel-jaw grasp (both fingers
travel in from outside); kept if both contacts are antipodal (the axis inside both friction cones at
`sampling_mu`) and the jaw width is within the 85 mm stroke; several approach directions about the axis
(the hand's roll about the grasp axis); ranked by the robust epsilon quality: the mean GS over
`robust_samples` draws of grasp-pose noise (centre: normal noise of `robust_centre_sigma_m` per axis,
axis: a rotation of normal angle `robust_axis_sigma_deg`), a draw that misses or overflows the stroke
counting as 0.
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.suite.candidate import Candidate
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.samplers.common import default_cm, fits_gripper, make_checker
from advgrasp_xsim.suite.samplers.geometry import (MeshCache, gs_of, perpendicular_basis, random_unit,
                                                   rotate_about)
from advgrasp_xsim.suite.settings import DexnetSettings
from advgrasp_xsim.vecmath import unit_rows

SCORE_NAME = "robust_epsilon"


def antipodal_axes(mc: MeshCache, rng: np.random.Generator, s: DexnetSettings):
    """Antipodal parallel-jaw lines: (finger-0 contacts, finger-1 contacts, normals 0, normals 1, axes, widths).

    Finger 0 travels along +axis, finger 1 along -axis; both normals lie within atan(sampling_mu) of the
    direction their finger pushes, and the width is within the stroke.
    """
    pts, nin = mc.surface_points(rng, s.surface_points)
    k = s.directions_per_point
    p = np.repeat(pts, k, axis=0)
    n = np.repeat(nin, k, axis=0)
    u, w = perpendicular_basis(n)
    r = s.sampling_mu * np.sqrt(rng.uniform(size=len(p)))  # uniform over the cone's cross-section disc
    phi = rng.uniform(0, 2 * np.pi, size=len(p))
    axes = unit_rows(n + r[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w))
    a, b, na, nb, hit = mc.cast_pairs(p, axes)
    width = np.einsum("ij,ij->i", b - a, axes)
    cos_cone = np.cos(np.arctan(s.sampling_mu))
    ok = (hit & (np.einsum("ij,ij->i", na, axes) >= cos_cone) & (np.einsum("ij,ij->i", nb, -axes) >= cos_cone)
          & (width > 1e-4) & (width <= s.max_width_m))
    return a[ok], b[ok], na[ok], nb[ok], axes[ok], width[ok]


def robust_epsilon(obj: RigidObject, mc: MeshCache, a: np.ndarray, b: np.ndarray, axis: np.ndarray,
                   approach: np.ndarray, rng: np.random.Generator, s: DexnetSettings, cm: ContactModel) -> float:
    """Mean GS of the grasp line under pose noise (a miss or a width beyond the stroke scores 0)."""
    k = s.robust_samples
    centre = (a + b) / 2 + rng.normal(scale=s.robust_centre_sigma_m, size=(k, 3))
    rot_axes = random_unit(rng, k)
    ang = np.radians(rng.normal(scale=s.robust_axis_sigma_deg, size=k))
    axes = unit_rows(rotate_about(np.broadcast_to(axis, (k, 3)), rot_axes, ang))
    pa, pb, na, nb, hit = mc.cast_pairs(centre, axes)
    width = np.einsum("ij,ij->i", pb - pa, axes)
    total = 0.0
    for i in np.flatnonzero(hit & (width > 1e-4) & (width <= s.max_width_m)):
        total += gs_of(obj, np.stack([pa[i], pb[i]]), np.stack([na[i], nb[i]]), approach, cm)
    return total / k


def sample_dexnet(obj: RigidObject, rng: np.random.Generator, n: int = 100, *,
                  settings: DexnetSettings | None = None, contact_model: ContactModel | None = None,
                  checker: CollisionChecker | None = None, check_collision: bool = True,
                  stats: dict[str, int] | None = None) -> list[Candidate]:
    """Up to `n` Dex-Net-style two-finger candidates, best robust epsilon first.

    Every candidate is antipodal, within the stroke, force closure at `contact_model` (default mu 0.6,
    gamma 0.3 m), fits the trial's pad hand and, with `check_collision`, is reachable by the hand proxy.
    Deterministic for the state of `rng`. `stats`, if given, receives the candidate count at each stage.
    """
    s = settings or DexnetSettings()
    cm = default_cm(contact_model)
    chk = make_checker(obj, checker, check_collision)
    mc = MeshCache(obj)
    a, b, na, nb, axes, width = antipodal_axes(mc, rng, s)
    u, w = perpendicular_basis(axes) if len(axes) else (axes, axes)
    offsets = rng.uniform(0, 2 * np.pi, size=len(axes))
    gs = np.array([gs_of(obj, np.stack([a[i], b[i]]), np.stack([na[i], nb[i]]), u[i], cm) for i in range(len(a))])
    out: list[Candidate] = []
    scored_axes = tried = free = 0
    for i in np.argsort(-gs, kind="stable"):
        if gs[i] <= 0 or scored_axes >= s.robust_top or len(out) >= n:
            break
        reachable: list[Grasp] = []
        for j in range(s.approach_angles):
            th = offsets[i] + 2 * np.pi * j / s.approach_angles
            appr = np.cos(th) * u[i] + np.sin(th) * w[i]
            g = Grasp(gripper="two_finger", contacts=[tuple(a[i]), tuple(b[i])],
                      closing=[tuple(axes[i]), tuple(-axes[i])], approach=tuple(appr))
            tried += 1
            if (chk is None or chk.free(g)) and fits_gripper(obj, g):
                free += 1
                reachable.append(g)
        if not reachable:
            continue
        scored_axes += 1
        rob = robust_epsilon(obj, mc, a[i], b[i], axes[i], u[i], rng, s, cm)
        for g in reachable:
            out.append(Candidate(grasp=g, score=rob, score_name=SCORE_NAME, width_m=float(width[i]),
                                 gs=float(gs[i]), force_closure=True, tie_break=float(gs[i])))
    out.sort(key=lambda c: c.sort_key)
    if stats is not None:
        stats.update(lines=s.surface_points * s.directions_per_point, antipodal=len(a),
                     force_closure=int((gs > 0).sum()), hand_poses_checked=tried, reachable=free,
                     robust_scored_axes=scored_axes, returned=min(len(out), n))
    return out[:n]
