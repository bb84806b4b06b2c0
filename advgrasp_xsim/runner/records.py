"""The benchmark's result records: what the store holds for each finished job and what reports read.

This module is the contract between the runner (which writes these records) and the report builders (which
read them and never recompute a number differently). Fields may be added; none is renamed or removed without
bumping `RECORDS_VERSION`. Units: forces N, masses kg, lengths m, times s; LC and GS dimensionless.

A *variant* is the object a grasp is measured on: `origin` (the suite mesh) or the adversarial mesh an attack
method made for that very grasp (`alc`, `ags`, `advgrasp`). A grasp is named by (object, family, rank).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from advgrasp_xsim.protocols.tolerances import grid_steps_text

RECORDS_VERSION = 1

Variant = Literal["origin", "alc", "ags", "advgrasp"]
VARIANTS: tuple[str, ...] = ("origin", "alc", "ags", "advgrasp")
ATTACK_METHODS: tuple[str, ...] = ("alc", "ags", "advgrasp")
#: mingf / maxlm / maxed are the protocols; `hold` is the DNN-vs-physics verdict (1 kg at the grip of the
#: `--hold-force` rule, by default 1.25 x the original's MinGF; bad beyond 0.03 m or 10 degrees).
MeasureKind = Literal["mingf", "maxlm", "maxed", "hold"]
JobStatus = Literal["pending", "running", "done", "failed", "invalid", "unreachable"]


class GraspRef(BaseModel):
    """Which suite grasp: object name, family, rank; and its gripper."""

    object: str
    family: str
    rank: int
    gripper: str


class AttackRecord(BaseModel):
    """One finished attack job: the adversarial mesh for (grasp, method, seed, settings)."""

    key: str = Field(..., description="sha256 of every input of the job")
    grasp: GraspRef
    method: str
    seed: int
    settings_hash: str
    status: JobStatus
    reason: str | None = None
    mesh_sha256: str | None = Field(None, description="the adversarial mesh, stored as <store>.meshes/<sha>.obj "
                                                      "(runner.store.mesh_path)")
    lc_before: float | None = None
    lc_after: float | None = None
    gs_before: float | None = None
    gs_after: float | None = None
    chamfer_m: float | None = None
    hausdorff_m: float | None = None
    l2_m: float | None = None
    diagonal_m: float | None = Field(None, description="the original's bounding-box diagonal")
    evaluations: int | None = None
    seconds: float | None = None
    job_seconds: float | None = Field(None, description="the whole job's wall time in its worker (loading, "
                                                        "decomposition, scene set-up included)")
    cpu_seconds: float | None = Field(None, description="the worker process's CPU time for the job")
    package_version: str = ""
    result: dict[str, Any] = Field(default_factory=dict, description="the full attack.json (AttackResult)")


class MeasurementRecord(BaseModel):
    """One finished measurement job: a metric of a grasp on a variant in one engine."""

    key: str
    grasp: GraspRef
    variant: str
    attack_key: str | None = Field(None, description="the attack job whose mesh this measured (None for origin)")
    mesh_sha256: str | None = Field(None, description="the mesh measured (origin copy or adversarial), see "
                                                      "runner.store.mesh_path")
    engine: str
    engine_version: str | None = None
    metric: MeasureKind
    mode: str
    fingertip: str
    gripper_model: str = Field("parametric", description="parametric fingertips or the articulated robotiq hand")
    contact_model: dict[str, Any] = Field(default_factory=dict)
    profile: dict[str, str] | None = Field(None, description="the physics profile (name, sha256_16); None: the "
                                                             "exact profile, with any flags in contact_model")
    settings_hash: str
    seed: int
    status: JobStatus = Field(..., description="done: a valid result; invalid: the simulation went bad; failed: "
                                               "the job raised, crashed its worker or timed out; unreachable: "
                                               "the articulated hand cannot execute the grasp (the reason says why)")
    reason: str | None = None
    value: float | None = Field(None, description="the measured value (unit), None when only a bound is known")
    bound: str | None = Field(None, description="'=', '>', '<', ... as ProtocolResult.bound")
    bound_value: float | None = None
    protocol_status: str | None = Field(None, description="ProtocolResult.status: ok, not_held_at_start, capped, "
                                                          "invalid; for hold: held / slipped")
    unit: str = ""
    resolution: float | None = Field(None, description=f"the protocol's grid step ({grid_steps_text()})")
    analytic: float | None = Field(None, description="the analytic prediction of the same metric")
    held: bool | None = Field(None, description="hold kind only: physics' verdict")
    hold_force: str | None = Field(None, description="hold kind only: the grip-force rule, 'origin:1.25' (1.25 x "
                                                     "the original's MinGF) or an absolute force such as '50'")
    grip_force_n: float | None = Field(None, description="hold kind only: the grip force the trial used, N")
    pose_sample: int | None = Field(None, description="None: the suite's grasp; k >= 1: the k-th perturbed pose "
                                                      "of `bench run --pose-samples` (runner.jobs.perturbed_grasp)")
    collision: str | None = Field(None, description="the collision geometry the engine built: convex (the mesh "
                                                    "itself), coacd (a decomposition of the measured mesh) or "
                                                    "contact-exact (backends/collision.py); None in older stores")
    collision_pieces: int | None = Field(None, description="how many convex pieces it had")
    trials: int | None = None
    wall_seconds: float | None = None
    job_seconds: float | None = Field(None, description="the whole job's wall time in its worker (loading, "
                                                        "decomposition, scene set-up included)")
    cpu_seconds: float | None = Field(None, description="the worker process's CPU time for the job")
    package_version: str = ""
    result: dict[str, Any] = Field(default_factory=dict, description="the full ProtocolResult / TrialResult JSON")


class ClassifierRecord(BaseModel):
    """One classifier job: a learned classifier's judgement of a grasp on a variant."""

    key: str
    grasp: GraspRef
    variant: str
    attack_key: str | None = None
    classifier: str = Field(..., description="pointnetgpd or package.module:callable")
    weights_sha256: str | None = Field(None, description="the shipped PointNetGPD weights' sha256 (None for a "
                                       "user's classifier)")
    status: JobStatus
    reason: str | None = None
    score: float | None = Field(None, description="probability that the grasp is good, in [0, 1]")
    good: bool | None = Field(None, description="score >= threshold")
    threshold: float = 0.5
    seed: int = 0
    job_seconds: float | None = Field(None, description="the whole job's wall time in its worker (loading, "
                                                        "decomposition, scene set-up included)")
    cpu_seconds: float | None = Field(None, description="the worker process's CPU time for the job")
    package_version: str = ""
    result: dict[str, Any] = Field(default_factory=dict)


class BenchmarkData(BaseModel):
    """Everything a report reads from one store."""

    store: str
    suite_file: str | None = None
    suite_sha256: str | None = None
    package_version: str = ""
    run_settings: dict[str, Any] = Field(default_factory=dict, description="the bench run's arguments")
    jobs_by_status: dict[str, int] = Field(default_factory=dict, description="pending / running / ... counts")
    attacks: list[AttackRecord] = Field(default_factory=list)
    measurements: list[MeasurementRecord] = Field(default_factory=list)
    classifications: list[ClassifierRecord] = Field(default_factory=list)
    origin_meshes: dict[str, str] = Field(default_factory=dict, description="object name -> sha256 of its origin "
                                                                            "mesh, stored like the adversarial ones")
    mesh_dir: str | None = Field(None, description="where the meshes are: <mesh_dir>/<sha256>.obj "
                                                   "(runner.store.mesh_path)")
