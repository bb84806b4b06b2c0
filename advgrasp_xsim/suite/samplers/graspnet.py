"""`graspnet` family: GraspNet-1Billion's grasp labelling, re-implemented analytically.

Recipe (Fang et al. 2020): around sampled surface points, a grid of approach views (a Fibonacci sphere),
in-plane rotations of the jaw axis and depths of the grasp centre below the point along the approach;
each grasp resolved as a parallel-jaw grasp and labelled with the lowest friction coefficient of a grid
(0.1 .. 1.0) at which it is force closure -- lower is better, the dataset's label. For two contacts the
force-closure test is the antipodal one (the line between the contacts inside both friction cones), as in
the Dex-Net code GraspNet labels with, so the label is the smallest grid value above
max(tan angle(normal_i, contact line)). Ties (many grasps label 0.1) are broken by GS at mu 0.6.

Differences from `dexnet`: the grasp frame comes from a view grid around the point rather than from the
friction cone, grasps need not be centred on the sampled point (depth), and the score is a friction
threshold rather than a wrench-space margin under pose noise.
"""

from __future__ import annotations

import numpy as np

from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.suite.candidate import Candidate
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.samplers.common import default_cm, fits_gripper, make_checker
from advgrasp_xsim.suite.samplers.geometry import MeshCache, gs_of, perpendicular_basis
from advgrasp_xsim.suite.settings import GraspnetSettings
from advgrasp_xsim.vecmath import unit_rows

SCORE_NAME = "min_friction"
#: GS evaluations (for the mu-0.6 force-closure requirement and the tie-break) at most per call.
MAX_GS_EVALS = 600


def required_friction(a: np.ndarray, b: np.ndarray, na: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """Friction coefficient (k,) above which parallel-jaw contacts a, b (inward normals na, nb) are force closure.

    The contact line must lie inside both cones: mu > tan(angle between each inward normal and the line
    toward the other contact). inf for coincident contacts or a normal facing away.
    """
    d = b - a
    length = np.linalg.norm(d, axis=1)
    line = d / np.where(length > 0, length, 1.0)[:, None]
    ca = np.clip(np.einsum("ij,ij->i", na, line), -1, 1)
    cb = np.clip(np.einsum("ij,ij->i", nb, -line), -1, 1)
    c = np.minimum(ca, cb)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.sqrt(np.maximum(1 - c * c, 0.0)) / c
    return np.where((c > 0) & (length > 0), t, np.inf)


def grid_label(mu_needed: np.ndarray, grid: tuple[float, ...]) -> np.ndarray:
    """Lowest grid friction strictly above the needed one (force closure needs the line strictly inside); nan if
    none."""
    g = np.asarray(sorted(grid), dtype=float)
    idx = np.searchsorted(g, mu_needed + 1e-9, side="left")
    return np.where(idx < len(g), g[np.minimum(idx, len(g) - 1)], np.nan)


def graspnet_score(obj: RigidObject, grasp: Grasp, settings: GraspnetSettings | None = None) -> float:
    """The GraspNet label of one parallel-jaw grasp on `obj` (nan when not force closure at any grid value)."""
    s = settings or GraspnetSettings()
    mc = MeshCache(obj)
    pts = grasp.contact_array()
    closing = grasp.closing_array()
    p, nr, hit = mc.cast(pts, closing)
    if not hit.all():
        return float("nan")
    return float(grid_label(required_friction(p[:1], p[1:], nr[:1], nr[1:]), s.mu_grid)[0])


def grid_grasps(mc: MeshCache, rng: np.random.Generator, s: GraspnetSettings):
    """Centres, jaw axes and approaches of a random subset of the (point x view x angle x depth) grid."""
    pts, nin = mc.surface_points(rng, s.surface_points)
    views = fibonacci_sphere(s.views)
    cos_max = np.cos(np.radians(s.max_view_angle_deg))
    pi, vi = np.nonzero(nin @ views.T >= cos_max)
    n_ang, depths = s.inplane_angles, np.asarray(s.depths_m, dtype=float)
    total = len(pi) * n_ang * len(depths)
    if total == 0:
        empty = np.zeros((0, 3))
        return empty, empty, empty
    pick = np.sort(rng.choice(total, size=min(total, s.max_candidates), replace=False))
    pair, rest = np.divmod(pick, n_ang * len(depths))
    ang_i, dep_i = np.divmod(rest, len(depths))
    approach = views[vi[pair]]
    u, w = perpendicular_basis(approach)
    phi = np.pi * ang_i / n_ang
    axes = unit_rows(np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    centres = pts[pi[pair]] + depths[dep_i][:, None] * approach
    return centres, axes, approach


def sample_graspnet(obj: RigidObject, rng: np.random.Generator, n: int = 100, *,
                    settings: GraspnetSettings | None = None, contact_model: ContactModel | None = None,
                    checker: CollisionChecker | None = None, check_collision: bool = True,
                    stats: dict[str, int] | None = None) -> list[Candidate]:
    """Up to `n` GraspNet-style two-finger candidates, lowest friction label first (GS at mu 0.6 breaks ties).

    Every candidate has a label in the friction grid, is within the stroke, is force closure at
    `contact_model` (default mu 0.6, gamma 0.3 m), fits the trial's pad hand and, with `check_collision`,
    is reachable by the hand proxy. Deterministic for the state of `rng`. `stats`, if given, receives the
    candidate count at each stage.
    """
    s = settings or GraspnetSettings()
    cm = default_cm(contact_model)
    chk = make_checker(obj, checker, check_collision)
    mc = MeshCache(obj)
    centres, axes, approach = grid_grasps(mc, rng, s)
    if stats is not None:
        stats.update(grid_drawn=len(centres), labelled=0, reachable=0, force_closure=0, returned=0)
    if len(centres) == 0:
        return []
    a, b, na, nb, hit = mc.cast_pairs(centres, axes)
    width = np.einsum("ij,ij->i", b - a, axes)
    label = grid_label(required_friction(a, b, na, nb), s.mu_grid)
    ok = hit & (width > 1e-4) & (width <= s.max_width_m) & np.isfinite(label)
    order = [i for i in np.flatnonzero(ok)[np.argsort(label[ok], kind="stable")]]
    out: list[Candidate] = []
    evals = 0
    fc = 0
    for i in order:
        if len(out) >= n or evals >= MAX_GS_EVALS:
            break
        g = Grasp(gripper="two_finger", contacts=[tuple(a[i]), tuple(b[i])],
                  closing=[tuple(axes[i]), tuple(-axes[i])], approach=tuple(approach[i]))
        if chk is not None and not chk.free(g):
            continue
        evals += 1
        gs = gs_of(obj, np.stack([a[i], b[i]]), np.stack([na[i], nb[i]]), approach[i], cm)
        if gs <= 0 or not fits_gripper(obj, g):
            continue
        fc += 1
        out.append(Candidate(grasp=g, score=float(label[i]), score_name=SCORE_NAME, width_m=float(width[i]),
                             gs=gs, force_closure=True, higher_is_better=False, tie_break=gs))
    out.sort(key=lambda c: c.sort_key)
    if stats is not None:
        stats.update(labelled=int(ok.sum()), reachable=evals, force_closure=fc, returned=len(out))
    return out
