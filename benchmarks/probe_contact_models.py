"""Which contact model predicts what the engines measure? Reads the adversarial meshes a bench_transfer run left in
its `--out` directory (no simulation is run here) and compares, per (pair, variant):

- the engines' MinGF change (median of PyBullet / MuJoCo / SAPIEN, pads, fast mode), from the run's records;
- the analytic minimal grip force change predicted by the point model (the closing line's face, the paper's),
  by the pad model (attack.fingertip: nominal pose, and the median over the nominal and 4 perturbed poses);
- on the collision geometry the engines use (CoACD pieces, from the decomposition cache): the angle between the
  point normal on the mesh and on the hulls, and how far the hulls stand in front of the mesh at the contact.

    python benchmarks/probe_contact_models.py --out advgrasp_transfer --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from advgrasp_xsim.attack.objective import ShapeEvaluator  # noqa: E402
from advgrasp_xsim.attack.run import AttackParams, _pad_model  # noqa: E402
from advgrasp_xsim.backends.decomposition import convex_pieces  # noqa: E402
from advgrasp_xsim.contacts import first_hits, resolve_contacts  # noqa: E402
from advgrasp_xsim.metrics.lift import min_grip_force  # noqa: E402
from advgrasp_xsim.models import ContactModel, Grasp  # noqa: E402
from advgrasp_xsim.objects import load_object  # noqa: E402

G = np.array([0.0, 0.0, -9.81])
ENGINES = ("pybullet", "mujoco", "sapien")


def predictions(obj, grasp: Grasp) -> dict[str, float]:
    """Analytic minimal grip force per finger (N, 1 kg) under each contact model."""
    cm = ContactModel()
    ev = ShapeEvaluator(obj.mesh, grasp, 1.0, cm, G, "alc", 1e4, 50.0,
                        pad=_pad_model(grasp, AttackParams(fingertip="pad")))
    xt = np.ascontiguousarray(np.asarray(obj.mesh.vertices, dtype=float).T)
    _, _, n = ev.mass_properties(xt)
    c = ev.contacts(xt)
    pts, nrm, gam = ev.pad_contact_sets(xt, n, c)
    pad = [min_grip_force(pts[k], nrm[k], obj.com, 1.0, G, cm.mu, gam[k])[0] for k in range(len(pts))]
    return {"point": min_grip_force(c.points, c.normals, obj.com, 1.0, G, cm.mu, cm.gamma)[0],
            "pad_nominal": pad[0], "pad_median": float(np.median(pad))}


def hull_view(obj, grasp: Grasp) -> dict[str, list[float]]:
    """Per finger: angle (deg) between the point normal on the mesh and on the CoACD hulls at the closing line,
    and how far (mm) the hulls stand in front of the mesh there (> 0: a filled dent)."""
    pieces = convex_pieces(obj)
    tris = pieces.all_triangles()
    c = resolve_contacts(obj.mesh, grasp)
    cl = grasp.closing_array()
    angles, fill = [], []
    for i in range(len(cl)):
        o = (c.points[i] - 0.3 * cl[i])[None]
        t, f = first_hits(tris, o, cl[i][None])
        if f[0] < 0:
            angles.append(float("nan"))
            fill.append(float("nan"))
            continue
        tri = tris[f[0]]
        nh = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        nh = -nh / np.linalg.norm(nh)
        angles.append(float(np.degrees(np.arccos(np.clip(nh @ c.normals[i], -1, 1)))))
        fill.append(float((0.3 - t[0]) * 1000))
    return {"hull_vs_mesh_normal_deg": angles, "hull_in_front_mm": fill}


def _finite(o):
    """The same data with NaN / infinity as None (strict JSON)."""
    if isinstance(o, float):
        return o if np.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_finite(v) for v in o]
    return o


def _sign(x: float, tol: float) -> int:
    return 0 if abs(x) <= tol else (1 if x > 0 else -1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "advgrasp_transfer"))
    ap.add_argument("--objects-dir", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = []
    for rec_path in sorted(Path(a.out).glob("*.json")):
        rec = json.loads(rec_path.read_text())
        root = a.objects_dir or str(REPO.parent.parent / "shared" / "objects")
        if not Path(root, "MANIFEST.json").is_file():
            root = str(REPO.parent / "shared" / "objects")
        obj = load_object(f"objects:{rec['object']}", root)
        grasp = Grasp.model_validate(rec["grasp"])
        p0 = predictions(obj, grasp)
        e0 = [rec["original"][f"{e}/mingf"]["value"] for e in ENGINES]
        for v, x in rec.get("variants", {}).items():
            npy = rec_path.with_name(f"{rec_path.stem}_{v}.npy")
            if "measured" not in x or not npy.is_file():
                continue
            adv = obj.with_mesh(trimesh.Trimesh(np.load(npy), obj.mesh.faces, process=False))
            p1 = predictions(adv, grasp)
            e1 = [x["measured"][f"{e}/mingf"]["value"] for e in ENGINES]
            d_eng = [b - a_ for a_, b in zip(e0, e1) if a_ is not None and b is not None]
            row = {"pair": f"{rec['object']}/{rec['grasp_kind']}", "variant": v,
                   "engine_d_mingf_median": statistics.median(d_eng) if d_eng else None,
                   **{f"d_{k}": (p1[k] - p0[k]) if np.isfinite(p1[k]) and np.isfinite(p0[k]) else None for k in p0},
                   **hull_view(adv, grasp)}
            rows.append(row)
    summary = {}
    for k in ("d_point", "d_pad_nominal", "d_pad_median"):
        pairs = [(r[k], r["engine_d_mingf_median"]) for r in rows
                 if r[k] is not None and r["engine_d_mingf_median"] is not None]
        agree = sum(_sign(p, 0.4) == _sign(e, 0.4) for p, e in pairs)
        up_pred = [(p, e) for p, e in pairs if p > 0.4]
        summary[k] = {"n": len(pairs), "same_direction": agree,
                      "predicted_up": len(up_pred), "predicted_up_and_engines_up": sum(e > 0.4 for _, e in up_pred)}
        if len(pairs) >= 3:
            from scipy.stats import spearmanr

            summary[k]["spearman"] = float(spearmanr([p for p, _ in pairs], [e for _, e in pairs]).correlation)
    ang = [x for r in rows for x in r["hull_vs_mesh_normal_deg"] if np.isfinite(x)]
    fill = [x for r in rows for x in r["hull_in_front_mm"] if np.isfinite(x)]
    summary["hull"] = {"contacts": len(ang),
                       "normal_angle_deg_median": statistics.median(ang) if ang else None,
                       "normal_angle_over_10deg": sum(x > 10 for x in ang),
                       "in_front_mm_median": statistics.median(fill) if fill else None,
                       "in_front_over_0.5mm": sum(x > 0.5 for x in fill)}
    data = {"rows": rows, "summary": summary}
    print(json.dumps(_finite(data if a.json else summary), indent=1, allow_nan=False))


if __name__ == "__main__":
    main()
