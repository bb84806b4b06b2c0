"""Every setting of a suite build, with units, in one validated model (stored verbatim in `Suite.settings`).

Lengths are metres, angles degrees, forces newtons, masses kilograms. Changing a default changes the suite
built for a seed, so the values used are always written into the suite file.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from advgrasp_xsim.grasps import STROKE_2F85_M


class DexnetSettings(BaseModel):
    """Dex-Net 2.0 antipodal sampling and robust epsilon quality."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    surface_points: int = Field(150, ge=1, description="surface points seeding grasp axes")
    directions_per_point: int = Field(4, ge=1, description="axes drawn inside the friction cone per point")
    sampling_mu: float = Field(0.6, gt=0, description="friction coefficient of the antipodal cone test")
    approach_angles: int = Field(8, ge=1, description="approach directions about each grasp axis (360/N deg)")
    max_width_m: float = Field(STROKE_2F85_M, gt=0, description="jaw stroke (Robotiq 2F-85)")
    robust_samples: int = Field(10, ge=1, description="pose-noise samples of the robust epsilon quality")
    robust_centre_sigma_m: float = Field(0.0025, ge=0, description="std of the grasp-centre noise per axis")
    robust_axis_sigma_deg: float = Field(3.0, ge=0, description="std of the grasp-axis rotation noise")
    robust_top: int = Field(60, ge=1, description="candidates (best plain GS first) given the robust score")


class GraspnetSettings(BaseModel):
    """GraspNet-1Billion labelling: views x in-plane angles x depths around surface points."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    surface_points: int = Field(60, ge=1, description="surface points the grasps are placed around")
    views: int = Field(60, ge=1, description="approach views on a Fibonacci sphere (GraspNet: 300)")
    max_view_angle_deg: float = Field(75.0, gt=0, le=180, description="views kept within this angle of the "
                                                                       "point's inward normal")
    inplane_angles: int = Field(6, ge=1, description="in-plane rotations over 180 deg (GraspNet: 12)")
    depths_m: tuple[float, ...] = Field((0.01, 0.02, 0.03), description="grasp centre depth below the point "
                                                                         "along the approach (GraspNet: 0.01-0.04)")
    mu_grid: tuple[float, ...] = Field((0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
                                       description="friction coefficients tried, lowest force-closure one is "
                                                   "the score (GraspNet's labels)")
    max_candidates: int = Field(2500, ge=1, description="candidates drawn (uniformly) from the full grid")
    max_width_m: float = Field(STROKE_2F85_M, gt=0, description="jaw stroke (Robotiq 2F-85)")


class GendexSettings(BaseModel):
    """Three-finger grasps in the Robotiq 3-Finger's configuration space, refined by hill climbing on GS."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    samples: int = Field(300, ge=1, description="three-finger configurations drawn per round")
    min_valid: int = Field(40, ge=1, description="another round is drawn while fewer valid ones were found")
    max_rounds: int = Field(4, ge=1, description="rounds at most")
    centre_jitter_m: float = Field(0.008, ge=0, description="the closing region's centre is moved across the "
                                                            "approach by a normal draw of this sigma")
    joint2_range_rad: tuple[float, float] = Field((0.0, 0.8), description="each finger's joint_2 pre-shape is "
                                                                          "drawn in this range (URDF: 0-1.57)")
    distal_angle_range_rad: tuple[float, float] = Field((-0.15, 0.15), description="the angle each distal "
                                                        "phalanx keeps while closing (joint_1 + joint_2 + joint_3; "
                                                        "0: its pad faces across the approach)")
    max_normal_angle_deg: float = Field(20.0, gt=0, le=90, description="a pad's normal and the surface's at its "
                                                                       "first touch differ by at most this")
    sweep_samples: int = Field(24, ge=3, description="joint_1 angles at which each finger's closing is sampled "
                                                     "(the first contact is then interpolated)")
    refine_top: int = Field(12, ge=0, description="best samples refined")
    refine_steps: int = Field(20, ge=0, description="hill-climbing proposals per refined sample")
    refine_centre_sigma_m: float = Field(0.004, ge=0)
    refine_angle_sigma_deg: float = Field(6.0, ge=0)
    max_placements: int = Field(40, ge=1, description="diverse candidates placed with the articulated hand at most")


class DiversitySettings(BaseModel):
    """Two grasps of a family are distinct if their centres or their axes differ by at least this much."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    min_centre_distance_m: float = Field(0.015, ge=0)
    min_axis_angle_deg: float = Field(25.0, ge=0, description="2F: closing axis (as a line); 3F: approach")


class CollisionSettings(BaseModel):
    """The coal collision proxy of the hand (boxes) against the object's BVH mesh."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    approach_sweep_m: float = Field(0.15, ge=0, description="straight-line approach length checked behind "
                                                            "the pre-grasp pose")
    margin_m: float = Field(0.0, ge=0, description="security margin added to every proxy box")


class LiftSettings(BaseModel):
    """The lift filter: the existing trial, in `filter_engine`, verdicts also recorded in `record_engines`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    filter_engine: str = "pybullet"
    record_engines: tuple[str, ...] = ("mujoco", "sapien")
    grip_force_n: float = Field(50.0, gt=0)
    mass_kg: float = Field(1.0, gt=0)
    fingertip: str = "pad"
    gripper_model: str = Field("parametric", description="the hand of the lift trials: parametric fingertips or the "
                                                         "articulated robotiq model (placed with its collision check)")
    max_trials_per_family: int = Field(30, ge=1, description="filter-engine trials per family at most")
    mu: float | None = Field(None, gt=0, description="contact friction of the lift trials (None: analytic_mu)")
    gamma_m: float | None = Field(None, ge=0, description="torsion length of the lift trials (None: analytic_gamma_m)")
    profile: dict[str, str] | None = Field(None, description="the physics profile of the lift trials (name, hash)")


class SuiteSettings(BaseModel):
    """All settings of one build."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    grasps_per_family: int = Field(5, ge=1)
    analytic_mu: float = Field(0.6, gt=0, description="contact model of the force-closure requirement")
    analytic_gamma_m: float = Field(0.3, ge=0)
    dexnet: DexnetSettings = DexnetSettings()
    graspnet: GraspnetSettings = GraspnetSettings()
    gendex: GendexSettings = GendexSettings()
    diversity: DiversitySettings = DiversitySettings()
    collision: CollisionSettings = CollisionSettings()
    lift: LiftSettings = LiftSettings()
