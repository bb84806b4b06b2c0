"""Hypothesis strategies for the agreement properties: objects, grasps and contact models (SI units).

Everything is drawn on readable grids (millimetres, centi-kilograms, hundredths of mu, tenths of a
millimetre of gamma) so that a shrunk counterexample prints as a short, exact recipe (`Case.describe()`).

- Objects: built-in boxes, cylinders and capsules whose grasped width fits the Robotiq 2F-85 stroke
  (85 mm; widths up to 75 mm leave the fingers their start clearance), mass 0.2 to 2 kg, the CoM moved
  anywhere inside the central 60 % of the object (`ObjectSpec.com`).
- Grasps, always with `point` fingertips (a 5 mm sphere: one contact, the analytic one):
  two-finger grasps across a box side thinner than the stroke, closing horizontally, the closing line
  within 15 mm of the CoM and at least 7 mm from every edge of the faces it meets; two-finger grasps across
  a cylinder or the straight part of a capsule through its axis; three-finger grasps around cylinders and
  capsules, 120 degrees apart, closing toward the axis. The approach is top-down.
- Contact model: mu 0.3 to 1.0, gamma 1 to 50 mm (the method's 0.3 m would make torsion never bind).

For your own objects and grasps: `grasps_on_mesh` (antipodal-ish lines through a mesh within the stroke),
`from_grasps` (your planner's list), `contact_models` (mu and gamma within given ranges) and `mesh_cases`, which
combines them into `MeshCase`s the checks take.

`no_closure_cases()` draws grasps without force closure on purpose: no torsion (gamma = 0) with the CoM off
the grasp axis, and closing lines whose contact normals lie outside the friction cone (a line off the axis of
a cylinder, or across a capsule's dome).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import trimesh
from hypothesis import strategies as st

from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.testing.cases import Case, MeshCase

#: The sphere fingertip's radius plus a margin: closing lines stay this far from the edges of a flat face (m).
EDGE_MARGIN_M = 0.007
MAX_WIDTH_MM = 75


def _grid(lo: float, hi: float, per_unit: int) -> st.SearchStrategy[float]:
    """Values lo..hi on a grid of 1 / per_unit (the integer k drawn is the value times per_unit).

    Why the bounds are computed and not written as integers: hypothesis also draws integers from the constants it
    finds in loaded local modules (|k| >= 100 only), so an integer literal such as 500 in this module would change
    every derandomised example of the repository's agreement tests. tests/test_testing_api.py checks that this
    package adds no such constant."""
    return st.integers(round(lo * per_unit), round(hi * per_unit)).map(lambda v: v / per_unit)


#: Degrees in a half turn, a full turn and a third of one (floats: see `_grid`).
HALF_TURN_DEG, FULL_TURN_DEG, THIRD_TURN_DEG = 180.0, 360.0, 120.0
MU = _grid(0.30, 1.00, 100)
GAMMA_M = _grid(0.001, 0.050, 10_000)  # 1 to 50 mm
MASS_KG = _grid(0.20, 2.00, 100)


#: Faces around the built-in cylinder (32) and capsule (24): grasp lines aim at face centres, so no line meets
#: an edge between two faces, where the mesh normal (one face's) and the sphere tip's contact (the edge) differ.
SECTIONS = {"cylinder": 32, "capsule": 24}


def _mm(lo: float, hi: float) -> st.SearchStrategy[float]:
    """A length in metres on a 1 mm grid within [lo, hi] metres (shrinks toward 0 when 0 is inside)."""
    a, b = math.ceil(lo * 1000 - 1e-9), math.floor(hi * 1000 + 1e-9)
    if a > b:
        a = b = round((lo + hi) * 1000 / 2)
    return st.integers(a, b).map(lambda k: k / 1000)


def _clip(x: float, lim: float) -> float:
    return max(-lim, min(lim, x))


# ------------------------------------------------------------------------------------------------ objects
@st.composite
def objects(draw, shapes: tuple[str, ...] = ("box", "cylinder", "capsule"), three_finger: bool = False):
    """(shape, dims, com) for one object; boxes have a horizontal side no wider than 75 mm."""
    shape = draw(st.sampled_from([s for s in shapes if not (three_finger and s == "box")]))
    if shape == "box":
        narrow = draw(_mm(0.030, MAX_WIDTH_MM / 1000))
        other = draw(_mm(0.030, 0.120))
        height = draw(_mm(0.030, 0.120))
        dims: tuple[float, ...] = (narrow, other, height) if draw(st.booleans()) else (other, narrow, height)
        com = tuple(draw(_mm(-0.3 * d, 0.3 * d)) for d in dims)
    else:
        r = draw(_mm(0.015, MAX_WIDTH_MM / 2000))
        h = draw(_mm(0.040, 0.120))
        dims = (r, h)
        com = (draw(_mm(-0.4 * r, 0.4 * r)), draw(_mm(-0.4 * r, 0.4 * r)), draw(_mm(-0.3 * h, 0.3 * h)))
    return shape, dims, com


# ------------------------------------------------------------------------------------------------- grasps
def _unit(a: float) -> tuple[float, float, float]:
    return (round(math.cos(a), 12), round(math.sin(a), 12), 0.0)


@st.composite
def two_finger_grasps(draw, shape: str, dims: tuple[float, ...], com: tuple[float, ...]):
    """(contacts, closing, label) of a horizontal parallel-jaw grasp near the CoM."""
    if shape == "box":
        axes = [k for k in (0, 1) if dims[k] <= MAX_WIDTH_MM / 1000 + 1e-9]
        k = draw(st.sampled_from(axes))
        u = 1 - k
        p = [0.0, 0.0, 0.0]
        p[u] = _clip(com[u] + draw(_mm(-0.015, 0.015)), dims[u] / 2 - EDGE_MARGIN_M)
        p[2] = _clip(com[2] + draw(_mm(-0.015, 0.015)), dims[2] / 2 - EDGE_MARGIN_M)
        e: Sequence[float] = [1.0 if i == k else 0.0 for i in range(3)]
        half = dims[k] / 2
        a = tuple(p[i] + half * e[i] for i in range(3))
        b = tuple(p[i] - half * e[i] for i in range(3))
        return (a, b), (tuple(-x for x in e), tuple(e)), f"box across {'xy'[k]}"
    r, h = dims
    n = SECTIONS[shape]
    ang = math.radians((draw(st.integers(0, n // 2 - 1)) + 0.5) * FULL_TURN_DEG / n)  # through opposite face centres
    z = _clip(com[2] + draw(_mm(-0.015, 0.015)), h / 2 - EDGE_MARGIN_M)
    e = _unit(ang)
    a = (r * e[0], r * e[1], z)
    b = (-r * e[0], -r * e[1], z)
    return (a, b), (tuple(-x for x in e), e), f"across the axis at {math.degrees(ang):.0f} deg"


@st.composite
def three_finger_grasps(draw, shape: str, dims: tuple[float, ...], com: tuple[float, ...]):
    """(contacts, closing, label) of three fingers 120 degrees apart around a cylinder or capsule."""
    r, h = dims
    n = SECTIONS[shape]
    a0 = math.radians((draw(st.integers(0, n // 3 - 1)) + 0.5) * FULL_TURN_DEG / n)  # the first finger on a face centre
    z = _clip(com[2] + draw(_mm(-0.015, 0.015)), h / 2 - EDGE_MARGIN_M)
    dirs = [_unit(a0 + math.radians(THIRD_TURN_DEG * i)) for i in range(3)]
    pts = tuple((r * d[0], r * d[1], z) for d in dirs)
    closing = tuple(tuple(-x for x in d) for d in dirs)
    return pts, closing, f"three fingers from {math.degrees(a0):.0f} deg"


#: A "centred" grasp has the CoM within this distance (m, per coordinate) of the grasp centre horizontally:
#: along the closing axis for two fingers (any offset across it, held by torsion), from the axis for three.
CENTRED_M = 0.001


@st.composite
def cases(draw, gripper: str | None = None, gamma: st.SearchStrategy[float] = GAMMA_M, centred: bool = False,
          shapes: tuple[str, ...] = ("box", "cylinder", "capsule")):
    """A grasp with point fingertips on a random object: the population of the lift and order properties.

    `centred`: the grasp is placed so that gravity needs no moment about a horizontal axis through the grasp
    centre other than what torsion carries (see `CENTRED_M`); the CoM stays random otherwise (vertically, and
    across a two-finger grasp's closing axis)."""
    g = gripper or draw(st.sampled_from(["two_finger", "three_finger"]))
    shape, dims, com = draw(objects(shapes, three_finger=g == "three_finger"))
    make = two_finger_grasps if g == "two_finger" else three_finger_grasps
    contacts, closing, label = draw(make(shape, dims, com))
    if centred:
        small = _mm(-CENTRED_M, CENTRED_M)
        if g == "two_finger":
            e = closing[1]
            mid = [(contacts[0][i] + contacts[1][i]) / 2 for i in range(3)]
            along = sum((com[i] - mid[i]) * e[i] for i in range(3))
            shift = draw(small) - along
            com = tuple(round(com[i] + shift * e[i], 6) for i in range(3))
        else:
            com = (draw(small), draw(small), com[2])
        label += ", centred"
    return Case(shape, dims, draw(MASS_KG), com, g, contacts, closing, draw(MU), draw(gamma), label)


#: Torsion lengths for grasp pairs: small enough that moving the closing line off the CoM changes the force.
PAIR_GAMMA_M = _grid(0.001, 0.010, 10_000)  # 1 to 10 mm


@st.composite
def grasp_pairs(draw):
    """Two centred two-finger grasps on the same box, mass, CoM and contact model, along the same closing axis
    (so both are centred on the CoM along it), their closing lines at different distances from the CoM: the
    grasps differ by what torsion must carry."""
    first = draw(cases(gripper="two_finger", gamma=PAIR_GAMMA_M, centred=True, shapes=("box",)))
    k = next(i for i in range(2) if first.closing[1][i] != 0.0)
    u = 1 - k
    lim_u, lim_z = first.dims_m[u] / 2 - EDGE_MARGIN_M, first.dims_m[2] / 2 - EDGE_MARGIN_M
    pu = _clip(first.com_m[u] + draw(_mm(-0.015, 0.015)), lim_u)
    pz = _clip(first.com_m[2] + draw(_mm(-0.015, 0.015)), lim_z)
    contacts = []
    for c in first.contacts_m:
        p = list(c)
        p[u], p[2] = pu, pz
        contacts.append(tuple(p))
    second = Case(first.shape, first.dims_m, first.mass_kg, first.com_m, first.gripper, tuple(contacts),
                  first.closing, first.mu, first.gamma_m, first.label)
    return first, second


NO_CLOSURE_KINDS = ("no torsion", "outside the cone (cylinder)", "outside the cone (capsule dome)")


@st.composite
def no_closure_cases(draw, kinds: tuple[str, ...] = NO_CLOSURE_KINDS):
    """Two-finger grasps without force closure (GS = 0), by one of the `kinds` of construction."""
    kind = draw(st.sampled_from(kinds))
    mass, mu = draw(MASS_KG), draw(_grid(0.30, 0.60, 100))
    if kind == "no torsion":
        base = draw(cases(gripper="two_finger", gamma=st.just(0.0)))
        return Case(base.shape, base.dims_m, mass, base.com_m, base.gripper, base.contacts_m, base.closing, mu,
                    0.0, "no torsion, " + base.label)
    gamma = draw(GAMMA_M)
    ang = math.radians(draw(st.integers(0, int(HALF_TURN_DEG) - 1)))
    e = _unit(ang)
    n = (-e[1], e[0], 0.0)
    cone = math.atan(mu)
    if kind == "outside the cone (cylinder)":
        shape = "cylinder"
        r = draw(_mm(0.020, MAX_WIDTH_MM / 2000))
        h = draw(_mm(0.040, 0.120))
        # the line passes at distance s from the axis: contact normals tilt by asin(s / r) from the line
        tilt = math.radians(draw(st.integers(math.ceil(math.degrees(cone)) + 8, 70)))
        s = r * math.sin(tilt)
        z = draw(_mm(-h / 2 + EDGE_MARGIN_M, h / 2 - EDGE_MARGIN_M))
        c = (s * n[0], s * n[1], z)
        half = r
        com = (0.0, 0.0, draw(_mm(-0.3 * h, 0.3 * h)))
    else:
        shape = "capsule"
        r = draw(_mm(0.020, MAX_WIDTH_MM / 2000))
        h = draw(_mm(0.040, 0.120))
        # a horizontal line through the dome at height z above the dome's centre: normals tilt by asin(z / r)
        tilt = math.radians(draw(st.integers(math.ceil(math.degrees(cone)) + 8, 70)))
        z = h / 2 + r * math.sin(tilt)
        c = (0.0, 0.0, z)
        half = r
        com = (0.0, 0.0, draw(_mm(-0.3 * h, 0.3 * h)))
    a = tuple(c[i] + half * e[i] for i in range(3))
    b = tuple(c[i] - half * e[i] for i in range(3))
    closing = ((-e[0], -e[1], -e[2]), e)
    return Case(shape, (r, h), mass, com, "two_finger", (a, b), closing, mu, gamma,
                f"{kind}, normals {math.degrees(tilt):.0f} deg off the closing line, cone {math.degrees(cone):.0f} deg")


@st.composite
def attack_cases(draw):
    """Two-finger grasps through the centre region of uniform-density objects (the attack recomputes the CoM of
    the deformed solid, so the original has its own uniform-density CoM, the primitive's centre)."""
    base = draw(cases(gripper="two_finger"))
    contacts, closing, label = draw(two_finger_grasps(base.shape, base.dims_m, (0.0, 0.0, 0.0)))
    return Case(base.shape, base.dims_m, base.mass_kg, None, "two_finger", contacts, closing, base.mu,
                base.gamma_m, label)


# ------------------------------------------------------------------------------- the user's objects and grasps
#: How many surface points `grasps_on_mesh` tries (written as a power: see `_grid`).
MESH_CANDIDATES = 2**8
#: A mesh line is "antipodal-ish" when the surface normal at its far end lies within this angle of the line.
ANTIPODAL_DEG = 30.0
#: Steepest closing line kept by default (degrees above the horizontal): on a steep line the lower finger carries
#: the weight through the hand's rigidity, not the squeeze, so MinGF measures something else (docs/TESTING.md:
#: vertical lines on the 6 x 10 x 6 cm box, 1 kg: analytic 13.9 N, PyBullet holds from 8.4 N).
MAX_TILT_DEG = 30.0


def contact_models(mu: tuple[float, float] = (0.3, 1.0),
                   gamma_m: tuple[float, float] = (0.001, 0.05)) -> st.SearchStrategy[ContactModel]:
    """Contact models with mu in [lo, hi] on a 0.01 grid and gamma (m) in [lo, hi] on a 0.1 mm grid.

    A single value is a range of one: `contact_models(mu=(0.6, 0.6))`."""
    for name, (lo, hi) in (("mu", mu), ("gamma_m", gamma_m)):
        if not lo <= hi:
            raise ValueError(f"{name} range must be (low, high), got {(lo, hi)}")
    return st.builds(lambda m, g: ContactModel(mu=m, gamma=g), _grid(mu[0], mu[1], 100),
                     _grid(gamma_m[0], gamma_m[1], 10_000))


def from_grasps(grasps: Sequence[Grasp]) -> st.SearchStrategy[Grasp]:
    """One of the given grasps (e.g. your planner's output); shrinks toward the first."""
    items = list(grasps)
    if not items:
        raise ValueError("from_grasps needs at least one grasp")
    return st.sampled_from(items)


def mesh_lines(mesh: trimesh.Trimesh, max_width_m: float = MAX_WIDTH_MM / 1000, min_width_m: float = 0.005,
               antipodal_deg: float = ANTIPODAL_DEG, max_tilt_deg: float | None = MAX_TILT_DEG,
               candidates: int = MESH_CANDIDATES, seed: int = 0) -> list[Grasp]:
    """Two-finger grasps along surface normals through the mesh: from a surface point p (area-weighted sample,
    reproducible from `seed`), along the inward normal, to where the line leaves the solid (q). Kept when the
    width |pq| lies in [min_width_m, max_width_m] (the 2F-85's 85 mm stroke less the fingers' start clearance)
    and the normal at q is within `antipodal_deg` of the line, and the line rises at most `max_tilt_deg` above
    the horizontal (None: any direction); sorted by that angle, then width (the most
    antipodal first). Vectorised ray casts (trimesh)."""
    pts, faces = trimesh.sample.sample_surface(mesh, candidates, seed=seed)
    inward = -mesh.face_normals[faces]
    if max_tilt_deg is not None:
        steep = np.degrees(np.arcsin(np.clip(np.abs(inward[:, 2]), 0.0, 1.0))) > max_tilt_deg
        inward, pts = inward[~steep], pts[~steep]
    origins = pts + inward * 1e-6
    locs, rays, tris = mesh.ray.intersects_location(origins, inward, multiple_hits=True)
    lines = []
    for i in range(len(pts)):
        hit = rays == i
        if not hit.any():
            continue
        d = np.linalg.norm(locs[hit] - pts[i], axis=1)
        k = np.argmin(np.where(d > 1e-5, d, np.inf))
        width = float(d[k])
        if not (min_width_m <= width <= max_width_m):
            continue
        n_q = mesh.face_normals[tris[hit][k]]
        angle = float(np.degrees(np.arccos(np.clip(n_q @ inward[i], -1.0, 1.0))))
        if angle > antipodal_deg:
            continue
        q = locs[hit][k]
        e = tuple(float(x) for x in inward[i])
        lines.append((round(angle, 6), round(width, 6), i, Grasp(
            gripper="two_finger", contacts=[tuple(float(x) for x in pts[i]), tuple(float(x) for x in q)],
            closing=[e, tuple(-x for x in e)])))
    lines.sort(key=lambda t: t[:3])
    return [g for *_, g in lines]


def grasps_on_mesh(obj: RigidObject | trimesh.Trimesh | str, objects_dir: str | None = None,
                   **kwargs: Any) -> st.SearchStrategy[Grasp]:
    """Two-finger grasps drawn on a mesh (`mesh_lines`; the keyword arguments are its). `obj`: a RigidObject, a
    trimesh or an object source string (mesh file, builtin:..., objects:NAME). ValueError if no line fits."""
    mesh = obj if isinstance(obj, trimesh.Trimesh) else (
        obj.mesh if isinstance(obj, RigidObject) else load_object(ObjectSpec(source=obj), objects_dir).mesh)
    lines = mesh_lines(mesh, **kwargs)
    if not lines:
        raise ValueError("no grasp line through this mesh fits the stroke and the antipodal angle; "
                         "raise max_width_m or antipodal_deg")
    return st.sampled_from(lines)


def mesh_cases(source: str, grasps: st.SearchStrategy[Grasp] | None = None,
               models: st.SearchStrategy[ContactModel] | None = None, mass_kg: float = 1.0,
               com_m: tuple[float, float, float] | None = None, objects_dir: str | None = None,
               label: str = "user grasp") -> st.SearchStrategy[MeshCase]:
    """Cases on your object: `grasps` (default: `grasps_on_mesh(source)`), contact models (default:
    `contact_models()`), your mass (kg) and CoM (m; None: uniform density)."""
    g = grasps if grasps is not None else grasps_on_mesh(source, objects_dir)
    m = models if models is not None else contact_models()
    return st.builds(lambda gr, cm: MeshCase.make(source, gr, cm, mass_kg, com_m, label, objects_dir), g, m)
