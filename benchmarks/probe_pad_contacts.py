"""Cause probe (docs/ATTACK.md, "Why the attacks did not transfer"): on one attacked scanned object, per finger, the
point-contact normal on the mesh and on the CoACD hulls, how far the hulls fill the surface under the pad, the pad's
first touch and touching set on the mesh and on the hulls
with --contacts the contacts PyBullet reports after
closing (positions relative to the closing line's contact, normals); with --sim MinGF in the three engines.

    python benchmarks/probe_pad_contacts.py OBJECT METHOD BUDGET [--contacts] [--sim]
    python benchmarks/probe_pad_contacts.py tomato_soup_can alc 0 --contacts --sim

The attack uses the default grasp, seed 0 and alpha 0.9 (175 proposals per cycle). Not a benchmark: a probe.
"""
import sys
import time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.attack.run import AttackParams, run_attack
from advgrasp_xsim.backends.decomposition import convex_pieces
from advgrasp_xsim.backends.grippers import PAD_2F85_M, _perpendicular
from advgrasp_xsim.contacts import resolve_contacts, first_hits
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.protocols.jobs import run_job
from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction

def pad_set(points, contact, closing, wax, lax, hw, hl, tol):
    d = points - contact
    a, b, s = d @ wax, d @ lax, d @ closing
    inside = (np.abs(a) <= hw) & (np.abs(b) <= hl)
    s_in = s[inside]
    if len(s_in) == 0:
        return 0.0, contact[None], np.zeros(1), np.zeros(1)
    first = s_in.min()
    sel = inside.copy()
    sel[inside] = s_in <= first + tol
    return first, points[sel], a[sel], b[sel]

def surf_samples(tris, contact, closing, wax, lax, hw, hl, n=21):
    """Cast n x n rays across the pad footprint along closing; depth of first hit relative to contact."""
    aa, bb = np.meshgrid(np.linspace(-hw, hw, n), np.linspace(-hl, hl, n))
    o = contact[None] + aa.reshape(-1, 1) * wax + bb.reshape(-1, 1) * lax - 0.2 * closing
    t, f = first_hits(tris, o, np.repeat(closing[None], len(o), 0))
    return (t - 0.2), f

name = sys.argv[1]
method = sys.argv[2]
budget = float(sys.argv[3])
here = Path(__file__).resolve()
root = next(str(p) for p in (here.parents[2] / "shared" / "objects", here.parents[3] / "shared" / "objects")
            if (p / "MANIFEST.json").is_file())
obj = load_object(f"objects:{name}", root)
gr = default_grasp(obj)
cm = ContactModel()
t = time.process_time()
res, adv = run_attack(obj, gr, AttackParams(method=method, seed=0, max_displacement=budget, alpha=0.9))
print(f"attack cpu {time.process_time()-t:.1f}s lc {res.lc_before:.3f}->{res.lc_after:.3f} haus {res.hausdorff:.4f}")
advobj = obj.with_mesh(adv, name=f"{name}_adv")
out = {}
for label, o in (("orig", obj), ("adv", advobj)):
    t = time.process_time()
    pcs = convex_pieces(o)
    tc = time.process_time() - t
    c = resolve_contacts(o.mesh, gr)
    cl = gr.closing_array()
    ap = gr.approach_array()
    hw, hl = PAD_2F85_M[0] / 2, PAD_2F85_M[1] / 2
    print(f"== {label}: {len(pcs.hulls)} pieces ({pcs.method}, {tc:.1f}s cpu)")
    for i in range(2):
        lax = _perpendicular(cl[i], -ap)
        wax = np.cross(lax, cl[i])
        ang_pt = np.degrees(np.arccos(np.clip(c.normals[i] @ cl[i], -1, 1)))
        # mesh: depth map under the pad
        dm, fm = surf_samples(o.mesh.triangles, c.points[i], cl[i], wax, lax, hw, hl)
        dh, fh = surf_samples(pcs.all_triangles(), c.points[i], cl[i], wax, lax, hw, hl)
        ok = np.isfinite(dm) & np.isfinite(dh)
        fill = (dm - dh)[ok]  # >0: hull surface is in front of the mesh (fills)
        fm_, pm, am, bm = pad_set(o.mesh.vertices, c.points[i], cl[i], wax, lax, hw, hl, 1e-3)
        fh_, ph, ah, bh = pad_set(pcs.all_vertices(), c.points[i], cl[i], wax, lax, hw, hl, 1e-3)
        # hull face normal at the closing line
        th, fh0 = first_hits(pcs.all_triangles(), (c.points[i] - 0.2 * cl[i])[None], cl[i][None])
        tri = pcs.all_triangles()[fh0[0]]
        nh = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        nh /= np.linalg.norm(nh)
        ang_hull = np.degrees(np.arccos(np.clip(-nh @ cl[i], -1, 1)))
        print(f" finger {i}: point-normal {ang_pt:5.1f} deg | hull face at line {ang_hull:5.1f} deg, "
              f"hull ahead of mesh at line {1000*(dm[220]-dh[220]):.2f} mm"
              f" | under pad: hull fills mean {1000*fill.mean():.2f} max {1000*fill.max():.2f} mm |"
              f" first touch mesh {1000*fm_:.2f} mm hull {1000*fh_:.2f} mm | pad set (1 mm) mesh {len(pm)} pts "
              f"span {1000*np.ptp(am):.1f}x{1000*np.ptp(bm):.1f} mm"
              f" centre ({1000*am.mean():.1f},{1000*bm.mean():.1f}); hull {len(ph)} pts "
              f"span {1000*np.ptp(ah):.1f}x{1000*np.ptp(bh):.1f} centre ({1000*ah.mean():.1f},{1000*bh.mean():.1f})")
    if "--sim" in sys.argv:
        opts = MetricOptions()
        for e in ("pybullet", "mujoco", "sapien"):
            t = time.process_time()
            r = run_job(e, "mingf", "fast", o, gr, cm, "pad", opts, analytic_prediction(o, gr, cm, "mingf", opts), 0)
            v = r.get("result", {}).get("value")
            st = r.get("result", {}).get("status", r.get("error"))
            print(f"   {e} MinGF {v} ({st}) cpu {time.process_time()-t:.1f}s")

def engine_contacts(o, gr, force=20.0):
    """PyBullet: contacts of each finger after closing (gravity off), object frame; angle of the mean normal."""
    import pybullet as pb
    from advgrasp_xsim.backends.registry import get_backend
    b = get_backend("pybullet")
    with b:
        b.setup(o, gr, cm, "pad")
        b.reset()
        b.set_mass(1.0)
        b.set_gravity(False)
        b.close_fingers(force)
        pose = b.object_pose()
        inv = pose.inverse()
        cl = gr.closing_array()
        c0 = resolve_contacts(o.mesh, gr).points
        lx = [_perpendicular(cl[k], -gr.approach_array()) for k in range(2)]
        wx = [np.cross(lx[k], cl[k]) for k in range(2)]
        for i, j in enumerate(b._fingers):
            pts = pb.getContactPoints(bodyA=b._hand, bodyB=b._body, linkIndexA=j, physicsClientId=b._cid)
            P = inv.apply(np.array([p[6] for p in pts]))
            N = -inv.rotate(np.array([p[7] for p in pts]))
            F = np.array([p[9] for p in pts])
            nm = (F[:, None] * N).sum(0)
            nm /= np.linalg.norm(nm)
            angs = np.degrees(np.arccos(np.clip(N @ cl[i], -1, 1)))
            rel = np.stack([(P - c0[i]) @ cl[i], (P - c0[i]) @ wx[i], (P - c0[i]) @ lx[i]], 1)
            print(f"   pybullet finger {i}: {len(pts)} contacts, force-weighted normal "
                  f"{np.degrees(np.arccos(np.clip(nm @ cl[i], -1, 1))):.1f} deg"
                  f" (per contact {np.round(angs, 1).tolist()}), positions rel. line contact (mm, closing / width / "
                  f"length): {[tuple(x) for x in np.round(1000 * rel, 1).tolist()]}")

if "--contacts" in sys.argv:
    for label, o in (("orig", obj), ("adv", advobj)):
        print("== engine contacts", label)
        engine_contacts(o, gr)
