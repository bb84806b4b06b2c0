"""The suite file: a versioned, validated JSON record of the grasps every later benchmark measures.

A suite names each object (`objects:NAME`) and pins its mesh by the sha256 of the mesh file, so a suite built
on other meshes is detected (`verify_meshes`) instead of silently reused. All lengths are metres, masses kg.
The grasp families are named for the methods they stand in for (docs/SUITE.md): `dexnet` (Dex-Net 2.0
antipodal sampling, robust epsilon quality), `graspnet` (GraspNet-1Billion labelling, lowest friction
coefficient for force closure) and `gendex` (three-finger grasps in the role of GenDexGrasp).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp, load_json_model

#: Bumped whenever a field changes meaning; files of the versions in READABLE_VERSIONS are still read, any other
#: is refused with a message.
SUITE_VERSION = 2
#: What each readable version's grasps are, for the note an older file gets (`version_note`).
READABLE_VERSIONS: dict[int, str] = {
    1: "gendex v1: three-finger closing lines about 120 degrees apart, for an idealised hand; the articulated "
       "Robotiq 3-Finger executes none of them (with --gripper-model robotiq every gendex job is unreachable)",
    2: "gendex v2: three-finger grasps sampled in the articulated Robotiq 3-Finger's configuration space",
}

Family = Literal["dexnet", "graspnet", "gendex"]
FAMILIES: tuple[str, ...] = ("dexnet", "graspnet", "gendex")
FAMILY_GRIPPER: dict[str, str] = {"dexnet": "two_finger", "graspnet": "two_finger", "gendex": "three_finger"}
HoldStatus = Literal["held", "slipped", "invalid", "not_installed", "error"]


class HoldVerdict(BaseModel):
    """One engine's lift-and-hold verdict for a grasp (50 N per finger, 1 kg, pads, the slip criterion)."""

    model_config = ConfigDict(extra="forbid")

    engine: str
    engine_version: str | None = None
    status: HoldStatus
    displacement_m: float | None = None
    rotation_deg: float | None = None
    reason: str | None = Field(None, description="why invalid / error / not installed")

    @property
    def held(self) -> bool | None:
        """True / False for a valid trial, None when there is no verdict."""
        return {"held": True, "slipped": False}.get(self.status)


class SuiteGrasp(BaseModel):
    """A kept grasp: its family, 1-based rank within the family, the family's score and the grasp itself."""

    model_config = ConfigDict(extra="forbid")

    family: Family
    rank: int = Field(..., ge=1)
    score: float = Field(..., description="the family's ranking score (see score_name); higher rank = better")
    score_name: str = Field(..., description="robust_epsilon (dexnet), min_friction (graspnet, lower is better), "
                                             "epsilon (gendex)")
    width_m: float = Field(..., gt=0.0, description="opening the grasp needs: jaw width, or the three-finger spread")
    grasp: Grasp
    analytic: dict[str, Any] = Field(default_factory=dict, description="lc, gs, force_closure at mu 0.6, gamma 0.3")
    holds: dict[str, HoldVerdict] = Field(default_factory=dict, description="engine -> verdict; the filter "
                                                                           "engine's verdict is 'held'")

    @model_validator(mode="after")
    def _gripper_matches_family(self) -> SuiteGrasp:
        if self.grasp.gripper != FAMILY_GRIPPER[self.family]:
            raise ValueError(f"a {self.family} grasp must be {FAMILY_GRIPPER[self.family]}, got {self.grasp.gripper}")
        return self


class Shortfall(BaseModel):
    """A family that kept fewer grasps than asked, and why (candidate counts at each stage)."""

    model_config = ConfigDict(extra="forbid")

    family: Family
    kept: int = Field(..., ge=0)
    wanted: int = Field(..., ge=1)
    reason: str


class SuiteObject(BaseModel):
    """One object of the suite: its name, mesh pin, mass properties, kept grasps and shortfalls."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(..., min_length=1)
    source: str = Field(..., description="object source string, e.g. objects:mustard_bottle")
    mesh_file: str = Field(..., description="mesh path relative to the objects directory (MANIFEST.json 'mesh')")
    mesh_sha256: str = Field(..., pattern=r"^[0-9a-f]{64}$")
    mass_kg: float = Field(..., gt=0.0)
    com_m: tuple[float, float, float]
    inertia_kg_m2: list[list[float]]
    extents_m: tuple[float, float, float]
    grasps: list[SuiteGrasp] = Field(default_factory=list)
    shortfalls: list[Shortfall] = Field(default_factory=list)
    candidates: dict[str, dict[str, int]] = Field(default_factory=dict, description="family -> stage -> count "
                                                                                   "(sampled, collision_free, ...)")

    def family_grasps(self, family: str) -> list[SuiteGrasp]:
        return sorted((g for g in self.grasps if g.family == family), key=lambda g: g.rank)


class Suite(BaseModel):
    """The whole suite file."""

    model_config = ConfigDict(extra="forbid")

    version: int
    name: str = "AdvGrasp-20"
    seed: int
    package_version: str
    command: str = Field(..., description="the command line that built this file")
    settings: dict[str, Any] = Field(default_factory=dict, description="sampler, diversity, collision and "
                                                                        "lift-filter settings, per family")
    objects: list[SuiteObject]

    @model_validator(mode="after")
    def _unique(self) -> Suite:
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError("an object appears twice")
        for o in self.objects:
            keys = [(g.family, g.rank) for g in o.grasps]
            if len(set(keys)) != len(keys):
                raise ValueError(f"{o.name}: two grasps share a family and rank")
        return self

    def object(self, name: str) -> SuiteObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise UserError(f"the suite has no object {name!r}; it has {', '.join(o.name for o in self.objects)}")

    def grasp(self, name: str, family: str, rank: int) -> SuiteGrasp:
        obj = self.object(name)
        for g in obj.grasps:
            if g.family == family and g.rank == rank:
                return g
        have = ", ".join(str(g.rank) for g in obj.family_grasps(family)) or "none"
        raise UserError(f"{name} has no {family} grasp of rank {rank} (ranks: {have})")


def file_sha256(path: str | Path) -> str:
    """sha256 of a file's bytes (the pin a suite keeps for each mesh)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def source_sha256(source: str) -> str:
    """sha256 pin of a `builtin:` object (no mesh file): its generated vertices (float64) and faces (int64)."""
    from advgrasp_xsim import catalog

    mesh, _ = catalog.resolve_mesh(source)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file; an unknown version, bad JSON or a bad field is a one-line UserError."""
    suite = load_json_model(Suite, path)
    if suite.version not in READABLE_VERSIONS:
        raise UserError(f"{path}: suite file version {suite.version}, this toolkit reads versions "
                        f"{', '.join(str(v) for v in READABLE_VERSIONS)}")
    return suite


def version_note(version: int) -> str | None:
    """None for the current suite version; for an older one, what its grasps are (status and reports show it)."""
    if version == SUITE_VERSION:
        return None
    return f"built on suite file version {version} ({READABLE_VERSIONS.get(version, 'unknown')})"


def verify_meshes(suite: Suite, objects_dir: Path, names: list[str] | None = None) -> None:
    """Check that each (named) object's mesh file in `objects_dir` has the suite's sha256; UserError if not.

    A `builtin:` object has no file: its generated mesh is hashed instead (`source_sha256`).
    """
    for o in suite.objects if names is None else [suite.object(n) for n in names]:
        if o.source.startswith("builtin:"):
            if source_sha256(o.source) != o.mesh_sha256:
                raise UserError(f"suite object {o.name}: the built-in mesh differs from the one this suite was "
                                "built on (sha256 differs)")
            continue
        p = objects_dir / o.mesh_file
        if not p.is_file():
            raise UserError(f"suite object {o.name}: mesh {p} not found")
        if file_sha256(p) != o.mesh_sha256:
            raise UserError(f"suite object {o.name}: {p} is not the mesh this suite was built on (sha256 differs)")
