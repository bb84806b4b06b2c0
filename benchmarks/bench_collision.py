"""Benchmark: contact-exact collision geometry (backends/collision.py) against the exact adversarial mesh.

For each selected suite object and attack method, the suite grasp (dexnet rank 1) is attacked (the meshes are
cached in `--cache`), the contact-exact pieces for pads and for point tips are built and timed (CPU seconds;
the original's decomposition, made once per object and cached, is not counted), and along each finger's
closing line:

- point tip: the first hit (point and surface normal) of the closing ray on the pieces against the mesh's;
- pad: the travel at which the pad's face first meets the geometry inside its footprint (a plane's first touch;
  its point is not unique on flat faces, so the travel is compared), from the footprint's vertices and a grid
  of closing rays, on the pieces against the mesh.

With `--mingf K`, the MinGF of the first K objects' first-method variant is measured in each engine with the
contact-exact pieces and with a fresh CoACD of the adversarial mesh at `--fine-threshold` (fast mode,
`--profile`). Run from the repository root, e.g.

    nice -n 10 python benchmarks/bench_collision.py --objects 10 --mingf 10 --cache out/collision --json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.attack.run import AttackParams, run_attack
from advgrasp_xsim.backends import base as backend_base
from advgrasp_xsim.backends.collision import collision_pieces
from advgrasp_xsim.backends.decomposition import ConvexPieces, convex_pieces
from advgrasp_xsim.backends.grippers import PAD_2F85_M, finger_axes
from advgrasp_xsim.contacts import first_hits, resolve_contacts
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.profiles import get_profile
from advgrasp_xsim.suite.model import load_suite

BACK_M = 1.0  # rays start this far outside the contact
PAD_RAYS = 41  # closing rays per side of the pad's footprint


def point_touch(triangles: np.ndarray, c: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The closing ray's first hit on `triangles`: (point, unit normal facing the finger), None for a miss."""
    t, f = first_hits(triangles, (c - BACK_M * d)[None, :], d[None, :])
    if f[0] < 0:
        return None
    tri = triangles[f[0]]
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    n /= np.linalg.norm(n)
    return c + (float(t[0]) - BACK_M) * d, n if n @ d < 0 else -n


def pad_travel(points: np.ndarray, triangles: np.ndarray, c: np.ndarray, d: np.ndarray, wa: np.ndarray,
               la: np.ndarray) -> float:
    """Travel (m, along d, relative to c) at which a 2F-85 pad centred on the line first meets the geometry."""
    hw, hl = PAD_2F85_M[0] / 2, PAD_2F85_M[1] / 2
    rel = points - c
    inside = (np.abs(rel @ wa) <= hw) & (np.abs(rel @ la) <= hl)
    best = float(np.min(rel[inside] @ d)) if inside.any() else np.inf
    a, b = np.meshgrid(np.linspace(-hw, hw, PAD_RAYS), np.linspace(-hl, hl, PAD_RAYS))
    origins = c + a.reshape(-1, 1) * wa + b.reshape(-1, 1) * la - BACK_M * d
    t, f = first_hits(triangles, origins, np.broadcast_to(d, origins.shape).copy())
    if np.any(f >= 0):
        best = min(best, float(np.min(t[f >= 0])) - BACK_M)
    return best


def touch_errors(obj: RigidObject, pad_pieces: ConvexPieces, point_pieces: ConvexPieces,
                 grasp: Grasp) -> dict[str, float]:
    """Largest point-tip position (m) and normal (degrees) error, on the point tips' pieces, and pad travel
    error (m), on the pads' pieces, over the fingers."""
    mesh = obj.mesh
    contacts = resolve_contacts(mesh, grasp)
    tri_mesh = np.asarray(mesh.triangles)
    out = {"point_m": 0.0, "point_normal_deg": 0.0, "pad_travel_m": 0.0}
    for c, d in zip(contacts.points, grasp.closing_array()):
        exact, got = point_touch(tri_mesh, c, d), point_touch(point_pieces.all_triangles(), c, d)
        if exact is None or got is None:
            out["point_m"] = np.inf
        else:
            out["point_m"] = max(out["point_m"], float(np.linalg.norm(exact[0] - got[0])))
            ang = float(np.degrees(np.arccos(np.clip(exact[1] @ got[1], -1.0, 1.0))))
            out["point_normal_deg"] = max(out["point_normal_deg"], ang)
        wa, la = finger_axes(d, grasp.approach_array())
        e = pad_travel(np.asarray(mesh.vertices), tri_mesh, c, d, wa, la)
        g = pad_travel(pad_pieces.all_vertices(), pad_pieces.all_triangles(), c, d, wa, la)
        out["pad_travel_m"] = max(out["pad_travel_m"], abs(e - g))
    return out


def adversarial(obj: RigidObject, grasp: Grasp, method: str, cache: Path, tag: str) -> RigidObject:
    """The attack's output (cached as its vertices: the faces are the original's)."""
    path = cache / f"{tag}_{method}.npy"
    if path.is_file():
        verts = np.load(path)
    else:
        _, mesh = run_attack(obj, grasp, AttackParams(method=method, seed=0))
        verts = np.asarray(mesh.vertices)
        cache.mkdir(parents=True, exist_ok=True)
        np.save(path, verts)
    mesh = trimesh.Trimesh(verts, np.asarray(obj.mesh.faces), process=False)
    return obj.with_mesh(mesh, name=f"{obj.name}#{method}", deformed=True)


def mingf(engine: str, obj: RigidObject, grasp: Grasp, pieces: ConvexPieces, profile: str) -> dict[str, Any]:
    """MinGF in one engine with the given pieces (the backend's geometry step replaced for this call)."""
    from advgrasp_xsim.backends.registry import get_backend
    from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction, measure

    prof = get_profile(profile)
    cm = prof.contact_model()
    saved = backend_base.collision_pieces
    backend_base.collision_pieces = lambda *_args: pieces  # type: ignore[assignment]
    try:
        t0 = time.process_time()
        with get_backend(engine) as b:
            b.setup(obj, grasp, cm, prof.fingertip)  # type: ignore[arg-type]
            r = measure(b, "mingf", "fast", MetricOptions(),
                        analytic_prediction(obj, grasp, cm, "mingf", MetricOptions()))
        return {"value": r.value, "status": r.status, "bound": r.bound, "trials": r.trials,
                "cpu_s": round(time.process_time() - t0, 2)}
    finally:
        backend_base.collision_pieces = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", type=Path, default=Path("suites/advgrasp20.json"))
    ap.add_argument("--objects-dir", type=Path, default=None)
    ap.add_argument("--objects", type=int, default=10, help="how many suite objects (in suite order)")
    ap.add_argument("--methods", default="alc,ags,advgrasp")
    ap.add_argument("--cache", type=Path, default=Path("out/collision"))
    ap.add_argument("--mingf", type=int, default=0, help="measure MinGF on the first K variants")
    ap.add_argument("--engines", default="pybullet,mujoco,sapien")
    ap.add_argument("--profile", default="exact")
    ap.add_argument("--fine-threshold", type=float, default=0.02, help="CoACD concavity of the fresh reference")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    suite = load_suite(args.suite)
    rows: list[dict[str, Any]] = []
    measured = 0
    for so in suite.objects[: args.objects]:
        obj = load_object(so.source, args.objects_dir)
        grasp = so.family_grasps("dexnet")[0].grasp
        convex_pieces(obj)  # once per object (cached): not part of a variant's cost
        for method in args.methods.split(","):
            adv = adversarial(obj, grasp, method, args.cache, so.name)
            t0 = time.process_time()
            pieces = collision_pieces(adv, grasp, "pad")
            cpu = time.process_time() - t0
            t0 = time.process_time()
            point_pieces = collision_pieces(adv, grasp, "point")
            cpu_point = time.process_time() - t0
            row: dict[str, Any] = {"object": so.name, "method": method, "geometry": pieces.method,
                                   "pieces": len(pieces.hulls), "cpu_s": round(cpu, 3),
                                   "point_pieces": len(point_pieces.hulls), "point_cpu_s": round(cpu_point, 3),
                                   **touch_errors(adv, pieces, point_pieces, grasp)}
            if method == args.methods.split(",")[0] and measured < args.mingf:
                measured += 1
                fresh = convex_pieces(adv.with_mesh(adv.mesh), threshold=args.fine_threshold)
                row["fine_coacd_pieces"] = len(fresh.hulls)
                row["mingf"] = {e: {"contact_exact": mingf(e, adv, grasp, pieces, args.profile),
                                    "fine_coacd": mingf(e, adv, grasp, fresh, args.profile)}
                                for e in args.engines.split(",")}
            rows.append(row)
            print(json.dumps(row) if args.json else
                  f"{so.name} {method}: {row['pieces']} pieces {cpu:.2f} s, point {row['point_m'] * 1e3:.3f} mm "
                  f"{row['point_normal_deg']:.2f} deg, pad {row['pad_travel_m'] * 1e3:.3f} mm", flush=True)
    summary = {"variants": len(rows), "objects": len({r["object"] for r in rows}),
               "max_point_m": max(r["point_m"] for r in rows),
               "max_point_normal_deg": max(r["point_normal_deg"] for r in rows),
               "max_pad_travel_m": max(r["pad_travel_m"] for r in rows),
               "max_cpu_s": max(max(r["cpu_s"], r["point_cpu_s"]) for r in rows),
               "median_cpu_s": float(np.median([r["cpu_s"] for r in rows])),
               "median_pieces": float(np.median([r["pieces"] for r in rows]))}
    print(json.dumps({"summary": summary}) if args.json else summary)


if __name__ == "__main__":
    main()
