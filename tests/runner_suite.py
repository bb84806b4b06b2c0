"""Tiny benchmark suites for the runner tests: a box and a cylinder written as OBJ files with a MANIFEST."""

from __future__ import annotations

import json
from pathlib import Path

from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.suite.model import SUITE_VERSION, Suite, SuiteGrasp, SuiteObject, file_sha256

SHAPES = {"box": "builtin:box", "can": "builtin:cylinder"}


def write_suite(root: Path, names: tuple[str, ...] = ("box", "can"), families: tuple[str, ...] = ("dexnet",)) -> Path:
    """Objects dir `root/objects` (MANIFEST.json + OBJ meshes) and `root/suite.json`; returns the suite path."""
    odir = root / "objects"
    odir.mkdir(parents=True, exist_ok=True)
    manifest = [{"name": name, "mesh": f"{name}/mesh.obj"} for name in names]
    (odir / "MANIFEST.json").write_text(json.dumps(manifest))
    objects = []
    for name in names:
        obj = load_object(SHAPES[name])
        (odir / name).mkdir(parents=True, exist_ok=True)
        mesh_file = f"{name}/mesh.obj"
        obj.mesh.export(odir / mesh_file, file_type="obj", include_normals=False)
        loaded = load_object(f"objects:{name}", odir)
        grasps = []
        for fam in families:
            gripper = "three_finger" if fam == "gendex" else "two_finger"
            g = default_grasp(loaded, gripper)
            grasps.append(SuiteGrasp(family=fam, rank=1, score=1.0, score_name="robust_epsilon", width_m=0.06,
                                     grasp=g))
        objects.append(SuiteObject(name=name, source=f"objects:{name}", mesh_file=mesh_file,
                                   mesh_sha256=file_sha256(odir / mesh_file), mass_kg=1.0,
                                   com_m=tuple(loaded.com.tolist()), inertia_kg_m2=loaded.inertia.tolist(),
                                   extents_m=tuple(loaded.mesh.extents.tolist()), grasps=grasps))
    suite = Suite(version=SUITE_VERSION, seed=0, package_version="test", command="tests", objects=objects)
    path = root / "suite.json"
    path.write_text(suite.model_dump_json(indent=1))
    return path
