"""`gendex` family: three-finger grasps sampled in the Robotiq 3-Finger's own configuration space.

GenDexGrasp (Li et al. 2023) is a learned generator of diverse dexterous grasps; no weights are available
here, so this family keeps its role -- good, diverse three-finger grasps -- with an analytic recipe on the
real hand's kinematics (the URDF, `backends/robotiq/kinematics.py`). A configuration is a palm pose (facing a
random surface point: the middle finger closes along its inward normal, the approach any direction across it,
the fingers' closing region centred midway through the object behind the point), the scissor joints anywhere
in their range (the hand's basic, wide and pinch shapes are points of it; fingers 1 and 2 turn symmetrically)
and each finger's curl (joint 2, and the angle its distal phalanx keeps while it closes, which sets joint 3).
Each finger then closes on joint_1, its flat pad translating toward the object; where it first touches is the
contact and its pad normal the closing line, the surface's normal there within `max_normal_angle_deg` of it.
So the contacts and closing lines are ones the articulated hand reaches, and the parametric three-finger hand,
whose pads travel the same lines, must find the same first contacts (within `PARAMETRIC_AGREEMENT_M`).

Kept: force closure (GS > 0 at mu 0.6, gamma 0.3 m); the best `refine_top` refined by hill climbing on GS
(proposals on every configuration variable, accepted when still valid and GS improves). Walked best first
with the suite's diversity rule, each candidate is then placed with the articulated hand's own placement
(`robotiq.placement.place_hand`: its IK, and coal collision of every link at the start opening), at most
`max_placements` times: only grasps the real hand is placed on are returned. Score: GS.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from advgrasp_xsim.backends.grippers import PAD_3F_M, build_gripper
from advgrasp_xsim.errors import HandUnreachable, UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.suite.candidate import Candidate, diverse_accepted
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.samplers.geometry import MeshCache, gs_of, perpendicular_basis, random_unit, rotate_about
from advgrasp_xsim.suite.settings import DiversitySettings, GendexSettings
from advgrasp_xsim.vecmath import unit_rows

SCORE_NAME = "epsilon"
#: the parametric hand's first contacts must be the sampled ones within this distance (m; the meshes' vertices
#: are 2-5 mm apart)
PARAMETRIC_AGREEMENT_M = 2e-3
FINGERS = ("finger_1", "finger_2", "finger_middle")
SCISSOR = ("palm_finger_1_joint", "palm_finger_2_joint")
#: joint_1's angle at which the fingers' pad centres are centred on the sampled point
MID_CLOSE_RAD = 0.6


@dataclass(frozen=True)
class _Config:
    """One configuration of the 3-Finger relative to the object (object frame, SI units, radians)."""

    centre: np.ndarray  # where the fingers' closing region is centred
    approach: np.ndarray  # palm y: the fingers point along it
    x_axis: np.ndarray  # palm x (across the approach): fingers 1 and 2 close along +x, the middle finger along -x
    scissor: float  # palm_finger_1_joint; palm_finger_2_joint is its mirror
    curl: np.ndarray  # (3, 2): each finger's joint_2 and its distal phalanx's angle (joint_1 + joint_2 + joint_3)


@dataclass(frozen=True)
class _Hand:
    """The 3-Finger's kinematics and joint ranges, built once per process."""

    kin: object
    limits: dict[str, tuple[float, float]]
    scissor_range: tuple[float, float]


@lru_cache(maxsize=1)
def _hand() -> _Hand:
    from advgrasp_xsim.backends.robotiq.kinematics import UrdfKinematics
    from advgrasp_xsim.backends.robotiq.models import robotiq_model

    kin = UrdfKinematics(robotiq_model("three_finger"))
    lim = kin.joint_limits
    lo = max(lim[SCISSOR[0]][0], -lim[SCISSOR[1]][1])
    hi = min(lim[SCISSOR[0]][1], -lim[SCISSOR[1]][0])
    return _Hand(kin=kin, limits=lim, scissor_range=(lo, hi))


def _joints(cfg: _Config, j1: float, h: _Hand) -> dict[str, float]:
    """All joints at joint_1 = `j1` on every finger: joint_3 keeps each distal phalanx at its sampled angle
    (0: the pad faces across the approach) as far as its range allows."""
    out = {SCISSOR[0]: cfg.scissor, SCISSOR[1]: -cfg.scissor}
    for k, f in enumerate(FINGERS):
        j2 = float(cfg.curl[k, 0])
        j3 = float(np.clip(cfg.curl[k, 1] - j1 - j2, *h.limits[f"{f}_joint_3"]))
        out |= {f"{f}_joint_1": j1, f"{f}_joint_2": j2, f"{f}_joint_3": j3}
    return out


def _palm(cfg: _Config, h: _Hand) -> tuple[np.ndarray, np.ndarray]:
    """Palm rotation (object <- palm) and origin: palm y the approach, x the configuration's, the pads' centres
    at joint_1 = MID_CLOSE_RAD on the sampled centre."""
    x = cfg.x_axis
    R = np.column_stack([x, cfg.approach, np.cross(x, cfg.approach)])
    mid = h.kin.pad_faces(_joints(cfg, MID_CLOSE_RAD, h)).centres_m.mean(axis=0)  # type: ignore[attr-defined]
    return R, cfg.centre - R @ mid


def _contacts(cfg: _Config, mc: MeshCache, h: _Hand, sweep: int) -> tuple[np.ndarray, np.ndarray,
                                                                          np.ndarray] | None:
    """Each finger's first touch (3, 3), the surface's inward normal there (3, 3) and the pad's inward normal
    (the closing line) as joint_1 closes from its lower limit; None when a finger closes fully without touching,
    or touches already at the open hand.

    The pad is a flat face translating toward the object (its distal phalanx keeps its angle): it first
    touches the mesh vertex under its footprint (the parametric pad's, `PAD_3F_M`) that is least far ahead
    along its normal, or the face its centre line enters, whichever is nearer: where the parametric pad,
    centred on the line through that point, touches too.
    """
    R, o = _palm(cfg, h)
    lo, hi = h.limits[f"{FINGERS[0]}_joint_1"]
    qs = np.linspace(lo, hi, sweep)
    faces = [h.kin.pad_faces(_joints(cfg, float(q), h)) for q in qs]  # type: ignore[attr-defined]
    c = np.array([f.centres_m for f in faces]) @ R.T + o  # (sweep, 3, 3)
    n = np.array([f.normals for f in faces]) @ R.T
    v = mc.vertices
    d = v[None, None, :, :] - c[:, :, None, :]  # (sweep, 3, V, 3)
    ahead = np.einsum("sfvk,sfk->sfv", d, n)
    # the parametric pad's footprint: its length back toward the hand, its width across
    length = -cfg.approach[None, None, :] + np.einsum("sf,sfk->sfk", n @ cfg.approach, n)
    length /= np.linalg.norm(length, axis=-1, keepdims=True)
    width = np.cross(length, n)
    under = ((np.abs(np.einsum("sfvk,sfk->sfv", d, width)) <= PAD_3F_M[0] / 2)
             & (np.abs(np.einsum("sfvk,sfk->sfv", d, length)) <= PAD_3F_M[1] / 2))
    ahead = np.where(under, ahead, np.inf)
    # where the centre line enters the surface (a face can meet the pad before any vertex under it does)
    hits, faces_in, entered = mc.cast(c.reshape(-1, 3), n.reshape(-1, 3))
    line = np.where(entered, np.einsum("ij,ij->i", hits - c.reshape(-1, 3), n.reshape(-1, 3)), np.inf)
    line, hits, faces_in = line.reshape(sweep, 3), hits.reshape(sweep, 3, 3), faces_in.reshape(sweep, 3, 3)
    nearest = np.minimum(ahead.min(axis=2), line)  # (sweep, 3): the gap under each pad
    out_p, out_n, out_c = [], [], []
    for k in range(3):
        if nearest[0, k] <= 0:
            return None
        closed = np.nonzero(nearest[:, k] <= 0)[0]
        if not len(closed) or not np.isfinite(nearest[closed[0] - 1, k]):
            return None
        i = int(closed[0]) - 1  # the last angle before the touch: what is nearest under the pad touches first
        j = int(np.argmin(ahead[i, k]))
        if line[i, k] <= ahead[i, k, j]:
            out_p.append(hits[i, k])
            out_n.append(faces_in[i, k])
        else:
            out_p.append(v[j])
            out_n.append(mc.vertex_inward[j])
        out_c.append(n[i, k])
    return np.array(out_p), np.array(out_n), np.array(out_c)


def _evaluate(obj: RigidObject, mc: MeshCache, cfg: _Config, s: GendexSettings, cm: ContactModel,
              h: _Hand) -> tuple[Grasp, float, float] | None:
    """(grasp, GS, width) of a configuration, or None when a finger misses, the parametric hand cannot execute
    the same contacts, or there is no force closure."""
    r = _contacts(cfg, mc, h, s.sweep_samples)
    if r is None:
        return None
    pts, normals, closing = r
    if np.min(np.einsum("ij,ij->i", normals, closing)) < np.cos(np.radians(s.max_normal_angle_deg)):
        return None  # a pad on an edge or a rim: the flat pad would not sit on the surface
    if np.min(np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(3)) < 1e-3:
        return None
    gs = gs_of(obj, pts, normals, cfg.approach, cm)
    if gs <= 0:
        return None
    g = Grasp(gripper="three_finger", contacts=[tuple(x) for x in pts], closing=[tuple(d) for d in closing],
              approach=tuple(cfg.approach))
    try:
        gripper = build_gripper(obj, g, "pad")
    except UserError:
        return None
    first = np.array([f.tip_start_m + gripper.clearance_m * f.closing for f in gripper.fingers])
    if float(np.max(np.linalg.norm(first - pts, axis=1))) > PARAMETRIC_AGREEMENT_M:
        return None
    width = 2.0 * float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    return g, gs, width


def _draw(mc: MeshCache, rng: np.random.Generator, s: GendexSettings, h: _Hand) -> _Config | None:
    """A configuration facing a surface point: the middle finger closes along the point's inward normal (palm
    -x), the approach is any direction across that normal, the closing region is centred midway through the
    object behind the point (jittered across the approach); the scissor and curls drawn in their ranges."""
    sp, ns = mc.surface_points(rng, 1)
    far, _, hit = mc.cast(sp, -ns)  # the far side: where the line back along the normal enters
    if not hit[0]:
        return None
    u, w = perpendicular_basis(ns)
    t = rng.uniform(0, 2 * np.pi)
    approach = np.cos(t) * u[0] + np.sin(t) * w[0]
    across = np.cross(approach, ns[0])
    centre = 0.5 * (sp[0] + far[0]) + across * rng.normal(scale=s.centre_jitter_m)
    curl = np.column_stack([rng.uniform(*s.joint2_range_rad, size=3), rng.uniform(*s.distal_angle_range_rad, size=3)])
    return _Config(centre=centre, approach=approach, x_axis=-ns[0], scissor=float(rng.uniform(*h.scissor_range)),
                   curl=curl)


def _propose(p: _Config, rng: np.random.Generator, s: GendexSettings, h: _Hand) -> _Config:
    """A small random turn of the whole palm (approach and x together), centre, scissor and curls."""
    sig = np.radians(s.refine_angle_sigma_deg)
    axis, angle = random_unit(rng, 1), np.array([rng.normal(scale=sig)])
    appr = unit_rows(rotate_about(p.approach[None, :], axis, angle))[0]
    x = rotate_about(p.x_axis[None, :], axis, angle)[0]
    x = x - appr * float(x @ appr)
    curl = p.curl + rng.normal(scale=sig, size=(3, 2))
    curl[:, 0] = np.clip(curl[:, 0], *s.joint2_range_rad)
    curl[:, 1] = np.clip(curl[:, 1], *s.distal_angle_range_rad)
    return _Config(centre=p.centre + rng.normal(scale=s.refine_centre_sigma_m, size=3), approach=appr,
                   x_axis=x / np.linalg.norm(x),
                   scissor=float(np.clip(p.scissor + rng.normal(scale=sig), *h.scissor_range)), curl=curl)


def executable(obj: RigidObject, grasp: Grasp) -> bool:
    """True when the articulated 3-Finger is placed on the grasp (IK within tolerance, no link colliding at the
    start opening): the check `trial --gripper-model robotiq` makes before any engine runs."""
    from advgrasp_xsim.backends.robotiq.models import robotiq_model
    from advgrasp_xsim.backends.robotiq.placement import place_hand

    try:
        place_hand(obj, grasp, build_gripper(obj, grasp, "pad"), robotiq_model("three_finger"))
    except (HandUnreachable, UserError):
        return False
    return True


def sample_gendex(obj: RigidObject, rng: np.random.Generator, n: int = 100, *,
                  settings: GendexSettings | None = None, contact_model: ContactModel | None = None,
                  checker: CollisionChecker | None = None, check_collision: bool = True,
                  stats: dict[str, int] | None = None) -> list[Candidate]:
    """Up to `n` three-finger candidates the articulated 3-Finger executes, best GS first, mutually diverse
    (the suite's default diversity rule).

    Every candidate is force closure at `contact_model` (default mu 0.6, gamma 0.3 m) and executed by the
    parametric hand on the same contacts; with `check_collision`, each is placed by the articulated hand's
    placement (its coal collision check replaces the parametric proxy, so `checker` is not used). Deterministic
    for the state of `rng`. `stats`, if given, receives the candidate count at each stage.
    """
    del checker  # the real hand's own collision check is used
    s = settings or GendexSettings()
    cm = contact_model if contact_model is not None else ContactModel()
    h = _hand()
    mc = MeshCache(obj)
    found: list[tuple[_Config, Grasp, float, float]] = []
    drawn = 0
    for _ in range(s.max_rounds):  # another round only while too few valid samples were found
        if len(found) >= s.min_valid:
            break
        for _ in range(s.samples):
            drawn += 1
            cfg = _draw(mc, rng, s, h)
            if cfg is None:
                continue
            r = _evaluate(obj, mc, cfg, s, cm, h)
            if r is not None:
                found.append((cfg, *r))
    found.sort(key=lambda t: -t[2])
    refined: list[tuple[_Config, Grasp, float, float]] = []
    for cfg, g, gs, width in found[: s.refine_top]:
        best = (cfg, g, gs, width)
        for _ in range(s.refine_steps):
            q = _propose(best[0], rng, s, h)
            r = _evaluate(obj, mc, q, s, cm, h)
            if r is not None and r[1] > best[2]:
                best = (q, *r)
        refined.append(best)
    pool = [Candidate(grasp=g, score=gs, score_name=SCORE_NAME, width_m=width, gs=gs, force_closure=True,
                      tie_break=gs) for _, g, gs, width in refined + found[s.refine_top:]]
    if check_collision:
        walked = list(diverse_accepted(pool, lambda c: executable(obj, c.grasp), n, DiversitySettings(),
                                       s.max_placements))
        out = [c for c, ok in walked if ok]
    else:
        walked, out = [], [c for c, _ in diverse_accepted(pool, lambda c: True, n, DiversitySettings(), len(pool))]
    if stats is not None:
        stats.update(configurations=drawn, valid=len(found), refined=len(refined), placed=len(walked),
                     returned=len(out))
    return out
