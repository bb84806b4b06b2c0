"""A small hand-made BenchmarkData with known numbers, and its meshes, for the report tests.

One object (`box_a`, a 6 x 10 x 6 cm box) with two two-finger grasps (dexnet #1, #2) and one three-finger grasp
(gendex #1); ALC and AdvGrasp attacks finished, the AGS attack of every grasp failed; three engines; MinGF,
MaxLM and MaxED; one invalid SAPIEN measurement, one MaxED known only as a bound, classifier and hold records.
The MinGF values (N) are chosen so the report's cells, verdicts and kappa can be checked by hand
(tests/report/test_report_content.py says which).
"""

from __future__ import annotations

import hashlib

import numpy as np
import trimesh

from advgrasp_xsim.runner.records import (AttackRecord, BenchmarkData, ClassifierRecord, GraspRef,
                                          MeasurementRecord)

ENGINES = ("pybullet", "mujoco", "sapien")
GRASPS = (("dexnet", 1, "two_finger"), ("dexnet", 2, "two_finger"), ("gendex", 1, "three_finger"))
INVALID = "invalid"
#: MinGF (N): variant -> grasp -> (pybullet, mujoco, sapien)
MINGF = {
    "origin": {("dexnet", 1): (10.0, 10.4, 10.2), ("dexnet", 2): (12.0, 12.0, 12.6), ("gendex", 1): (6.0, 6.2, 6.0)},
    "alc": {("dexnet", 1): (14.0, 14.2, 10.4), ("dexnet", 2): (12.2, 16.0, 12.4), ("gendex", 1): (8.0, 8.0, 8.0)},
    "advgrasp": {("dexnet", 1): (16.0, 16.4, 16.0), ("dexnet", 2): (11.0, 11.0, INVALID),
                 ("gendex", 1): (6.2, 6.0, 6.3)},
}
#: The analytic MinGF (N) of each variant and grasp.
MINGF_ANALYTIC = {
    "origin": {("dexnet", 1): 10.0, ("dexnet", 2): 12.0, ("gendex", 1): 6.0},
    "alc": {("dexnet", 1): 14.0, ("dexnet", 2): 16.0, ("gendex", 1): 8.0},
    "advgrasp": {("dexnet", 1): 16.0, ("dexnet", 2): 11.0, ("gendex", 1): 6.2},
}
MAXLM = {"origin": 3.0, "alc": 2.5, "advgrasp": 2.5}  # kg, every grasp and engine: attacks succeed
MAXED = {"origin": 20.0, "alc": 20.5, "advgrasp": 20.5}  # N: within the 2 N band, no effect
RESOLUTION = {"mingf": 0.2, "maxlm": 0.1, "maxed": 1.0}
UNITS = {"mingf": "N", "maxlm": "kg", "maxed": "N"}
VERSIONS = {"pybullet": "3.2.6", "mujoco": "3.1.6", "sapien": "3.0.0"}


def box_meshes() -> tuple[trimesh.Trimesh, dict[str, trimesh.Trimesh]]:
    """The original box and one adversarial copy per method (vertices near +x pushed in by 1-2 mm)."""
    box = trimesh.creation.box((0.06, 0.10, 0.06))
    box = box.subdivide().subdivide()
    advs = {}
    for method, depth in (("alc", 0.001), ("advgrasp", 0.002)):
        v = np.array(box.vertices)
        near = np.linalg.norm(v - np.array([0.03, 0.0, 0.0]), axis=1) < 0.03
        v[near, 0] -= depth
        advs[method] = trimesh.Trimesh(v, box.faces.copy(), process=False)
    return box, advs


def mesh_sha(mesh: trimesh.Trimesh) -> str:
    return hashlib.sha256(np.ascontiguousarray(mesh.vertices).tobytes()).hexdigest()


def grasp_ref(family: str, rank: int, gripper: str) -> GraspRef:
    return GraspRef(object="box_a", family=family, rank=rank, gripper=gripper)


def measurement(ref: GraspRef, variant: str, engine: str, metric: str, value: float | str | None,
             analytic: float | None = None, bound: str | None = "=", bound_value: float | None = None,
             attack_key: str | None = None) -> MeasurementRecord:
    invalid = value == INVALID
    key = hashlib.sha256(f"{ref.family}{ref.rank}{variant}{engine}{metric}".encode()).hexdigest()
    return MeasurementRecord(
        key=key, grasp=ref, variant=variant, attack_key=attack_key, engine=engine, engine_version=VERSIONS[engine],
        metric=metric, mode="fast", fingertip="pad", contact_model={"mu": 0.6, "gamma": 0.3},
        settings_hash=f"{engine[:2]}5e77" + "0" * 58, seed=0, status="invalid" if invalid else "done",
        reason="object left the gripper's workspace" if invalid else None,
        value=None if invalid else value, bound=None if invalid else bound,
        bound_value=value if bound_value is None and not invalid else bound_value,
        protocol_status="invalid" if invalid else "ok", unit=UNITS.get(metric, ""),
        resolution=RESOLUTION.get(metric), analytic=analytic, package_version="0.1.0")


def fixture_data() -> tuple[BenchmarkData, dict[str, trimesh.Trimesh]]:
    """The BenchmarkData and the meshes by sha256 (what the store's mesh folder would hold)."""
    box, advs = box_meshes()
    meshes = {mesh_sha(box): box} | {mesh_sha(m): m for m in advs.values()}
    attacks: list[AttackRecord] = []
    measures: list[MeasurementRecord] = []
    classes: list[ClassifierRecord] = []
    for family, rank, gripper in GRASPS:
        ref = grasp_ref(family, rank, gripper)
        contacts = [[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]] if gripper == "two_finger" else \
            [[0.03, 0.0, 0.0], [-0.03, 0.02, 0.0], [-0.03, -0.02, 0.0]]
        keys = {}
        for method in ("alc", "ags", "advgrasp"):
            key = hashlib.sha256(f"{family}{rank}{method}".encode()).hexdigest()
            keys[method] = key
            if method == "ags":
                attacks.append(AttackRecord(key=key, grasp=ref, method=method, seed=0, settings_hash="a" * 64,
                                            status="failed", reason="worker crashed (signal 11)",
                                            package_version="0.1.0"))
                continue
            adv = advs[method]
            disp = np.linalg.norm(adv.vertices - box.vertices, axis=1)
            attacks.append(AttackRecord(
                key=key, grasp=ref, method=method, seed=0, settings_hash="a" * 64, status="done",
                mesh_sha256=mesh_sha(adv), lc_before=0.85, lc_after=0.60 if method == "alc" else 0.55,
                gs_before=0.30, gs_after=0.20, chamfer_m=float(disp.mean() / 2), hausdorff_m=float(disp.max()),
                l2_m=float(np.sqrt((disp ** 2).mean())), diagonal_m=float(np.linalg.norm(box.extents)),
                evaluations=350 + rank, seconds=12.5 * rank, job_seconds=15.0 * rank, cpu_seconds=12.0 * rank,
                package_version="0.1.0",
                result={"contacts_before": contacts, "contacts_after": contacts}))
        for variant in ("origin", "alc", "advgrasp"):
            ak = keys.get(variant)
            for i, engine in enumerate(ENGINES):
                measures.append(measurement(ref, variant, engine, "mingf", MINGF[variant][(family, rank)][i],
                                         MINGF_ANALYTIC[variant][(family, rank)], attack_key=ak))
                measures.append(measurement(ref, variant, engine, "maxlm", MAXLM[variant], attack_key=ak))
                if (family, variant, engine) == ("gendex", "alc", "pybullet"):
                    measures.append(measurement(ref, variant, engine, "maxed", None, bound=">", bound_value=40.0,
                                             attack_key=ak))
                else:
                    measures.append(measurement(ref, variant, engine, "maxed", MAXED[variant], attack_key=ak))
        # DNN vs physics: the classifier and PyBullet's hold trial, on the original and the ALC object.
        for variant, good, held in (("origin", True, True), ("alc", rank == 1 and family == "dexnet",
                                                             family == "dexnet" and rank == 2)):
            classes.append(ClassifierRecord(key=f"c{family}{rank}{variant}", grasp=ref, variant=variant,
                                            attack_key=keys.get(variant), classifier="pointnetgpd", status="done",
                                            score=0.8 if good else 0.2, good=good))
            m = measurement(ref, variant, "pybullet", "hold", None, bound=None, attack_key=keys.get(variant))
            measures.append(m.model_copy(update={"held": held, "protocol_status": "held" if held else "slipped",
                                                 "key": m.key + "h"}))
    data = BenchmarkData(store="/tmp/fixture/RUN.sqlite", suite_file="suites/advgrasp20.json",
                         suite_sha256="5" * 64, package_version="0.1.0",
                         run_settings={"engines": list(ENGINES), "methods": ["origin", "alc", "ags", "advgrasp"],
                                       "metrics": ["mingf", "maxlm", "maxed"], "mode": "fast"},
                         jobs_by_status={"done": len(measures) + 6, "failed": 3, "pending": 4},
                         attacks=attacks, measurements=measures, classifications=classes)
    return data, meshes


def origin_sha() -> str:
    return mesh_sha(box_meshes()[0])
