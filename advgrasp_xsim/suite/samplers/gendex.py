"""`gendex` family: three-finger grasps for the Robotiq 3-Finger, sampled then refined to maximise GS.

GenDexGrasp (Li et al. 2023) is a learned generator of diverse dexterous grasps; no weights are available
here, so this family keeps its role -- good, diverse three-finger grasps -- with an analytic recipe:
a grasp is a centre inside the object, an approach direction (Fibonacci views), and three closing lines in
the plane normal to the approach through the centre (`samples` per round, more rounds while fewer than
`min_valid` are valid, at most `max_rounds`), 120 degrees apart with each spacing changed by up
to `spread_deg` (the scissor joints of fingers 1 and 2); each finger travels inward from outside to its
first contact. Samples that are force closure (GS > 0 at mu 0.6, gamma 0.3 m), within the 155 mm opening
and reachable by the hand proxy are kept; the best `refine_top` are refined by hill climbing (normal
proposals on centre, approach and finger angles, accepted when still valid and GS improves). Score: GS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.suite.candidate import Candidate
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.samplers.common import default_cm, fits_gripper, make_checker
from advgrasp_xsim.suite.samplers.geometry import MeshCache, gs_of, perpendicular_basis, random_unit, rotate_about
from advgrasp_xsim.suite.settings import GendexSettings
from advgrasp_xsim.vecmath import unit_rows

SCORE_NAME = "epsilon"
#: Fingertip first contacts must stay this far inside the opening circle (the trial's minimal clearance + slack).
REACH_SLACK_M = 0.003


@dataclass(frozen=True)
class _Params:
    centre: np.ndarray
    approach: np.ndarray
    angles: np.ndarray  # three finger angles (rad) in the plane normal to the approach


def interior_points(obj: RigidObject, rng: np.random.Generator, n: int) -> np.ndarray:
    """n points inside the object by rejection from its bounding box (at most a few rounds)."""
    lo, hi = obj.mesh.bounds
    out: list[np.ndarray] = []
    have = 0
    for _ in range(20):
        cand = rng.uniform(lo, hi, size=(max(4 * n, 64), 3))
        inside = cand[obj.mesh.contains(cand)]
        out.append(inside)
        have += len(inside)
        if have >= n:
            break
    pts = np.vstack(out) if out else np.zeros((0, 3))
    return pts[:n]


def _finger_dirs(p: _Params) -> np.ndarray:
    """Unit closing directions (3, 3): each finger moves toward the centre."""
    u, w = perpendicular_basis(p.approach[None, :])
    radial = np.cos(p.angles)[:, None] * u + np.sin(p.angles)[:, None] * w
    return -radial


def _evaluate(obj: RigidObject, mc: MeshCache, p: _Params, s: GendexSettings, cm: ContactModel,
              chk: CollisionChecker | None) -> tuple[Grasp, float, float] | None:
    """(grasp, GS, opening diameter) of a configuration, or None if it misses, overflows, collides or has no closure."""
    dirs = _finger_dirs(p)
    pts, normals, hit = mc.cast(np.repeat(p.centre[None, :], 3, axis=0), dirs)
    if not hit.all():
        return None
    reach = np.linalg.norm(pts - p.centre, axis=1)
    if reach.max() > s.max_opening_m / 2 - REACH_SLACK_M or np.min(np.linalg.norm(pts[:, None] - pts[None], axis=-1)
                                                                  + np.eye(3)) < 1e-3:
        return None
    gs = gs_of(obj, pts, normals, p.approach, cm)
    if gs <= 0:
        return None
    g = Grasp(gripper="three_finger", contacts=[tuple(x) for x in pts], closing=[tuple(d) for d in dirs],
              approach=tuple(p.approach))
    if chk is not None and not chk.free(g):
        return None
    return g, gs, float(2 * reach.max())


def _propose(p: _Params, rng: np.random.Generator, s: GendexSettings) -> _Params:
    sig = np.radians(s.refine_angle_sigma_deg)
    tilt = np.array([rng.normal(scale=sig)])
    appr = unit_rows(rotate_about(p.approach[None, :], random_unit(rng, 1), tilt))[0]
    base = np.radians([0.0, 120.0, 240.0])
    spacing = (p.angles - p.angles[0]) - base
    spacing = np.clip(spacing + rng.normal(scale=sig, size=3) * np.array([0, 1, 1]), -np.radians(s.spread_deg),
                      np.radians(s.spread_deg))
    start = p.angles[0] + rng.normal(scale=sig)
    return _Params(centre=p.centre + rng.normal(scale=s.refine_centre_sigma_m, size=3), approach=appr,
                   angles=start + base + spacing)


def sample_gendex(obj: RigidObject, rng: np.random.Generator, n: int = 100, *,
                  settings: GendexSettings | None = None, contact_model: ContactModel | None = None,
                  checker: CollisionChecker | None = None, check_collision: bool = True,
                  stats: dict[str, int] | None = None) -> list[Candidate]:
    """Up to `n` three-finger candidates, best GS first (the refined ones replace their seeds).

    Every candidate is force closure at `contact_model` (default mu 0.6, gamma 0.3 m), within the opening,
    fits the trial's pad hand and, with `check_collision`, is reachable by the hand proxy.
    Deterministic for the state of `rng`. `stats`, if given, receives the candidate count at each stage.
    """
    s = settings or GendexSettings()
    cm = default_cm(contact_model)
    chk = make_checker(obj, checker, check_collision)
    mc = MeshCache(obj)
    views = fibonacci_sphere(s.views)
    found: list[tuple[_Params, Grasp, float, float]] = []
    spread = np.radians(s.spread_deg)
    drawn = 0
    for _ in range(s.max_rounds):  # another round only while too few valid samples were found
        if len(found) >= s.min_valid:
            break
        centres = interior_points(obj, rng, s.samples)
        drawn += len(centres)
        for c in centres:
            appr = views[int(rng.integers(len(views)))]
            start = rng.uniform(0, 2 * np.pi)
            spacing = np.concatenate([[0.0], rng.uniform(-spread, spread, size=2)])
            p = _Params(centre=c, approach=appr, angles=start + np.radians([0.0, 120.0, 240.0]) + spacing)
            r = _evaluate(obj, mc, p, s, cm, chk)
            if r is not None:
                found.append((p, *r))
    found.sort(key=lambda t: -t[2])
    refined: list[tuple[_Params, Grasp, float, float]] = []
    for p, g, gs, width in found[: s.refine_top]:
        best = (p, g, gs, width)
        for _ in range(s.refine_steps):
            q = _propose(best[0], rng, s)
            r = _evaluate(obj, mc, q, s, cm, chk)
            if r is not None and r[1] > best[2]:
                best = (q, *r)
        refined.append(best)
    pool = refined + found[s.refine_top:]
    pool.sort(key=lambda t: -t[2])
    out: list[Candidate] = []
    for _, g, gs, width in pool:
        if len(out) >= n:
            break
        if fits_gripper(obj, g):
            out.append(Candidate(grasp=g, score=gs, score_name=SCORE_NAME, width_m=width, gs=gs,
                                 force_closure=True, tie_break=gs))
    if stats is not None:
        stats.update(configurations=drawn, valid=len(found), refined=len(refined), returned=len(out))
    return out
