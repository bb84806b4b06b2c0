"""The value types of the backend contract: engine settings, the trial configuration, what a finger feels,
a disturbance and the record one trial produces. SI units throughout."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class EngineSettings(BaseModel):
    """Base of every engine's settings (timestep, solver, contact softness): recorded in each result."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    timestep_s: float = Field(..., gt=0.0, le=0.01, description="simulation step in seconds")


class TrialConfig(BaseModel):
    """The engine-neutral trial sequence and validity limits (SI units). Defaults are the method's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    close_s: float = Field(0.4, gt=0, description="closing with gravity off, seconds")
    closing_speed_m_s: float = Field(0.1, gt=0, description="finger speed limit while closing (force stays <= F)")
    lift_height_m: float = Field(0.1, ge=0, description="hand lift against gravity, metres")
    lift_s: float = Field(1.0, gt=0, description="lift duration (minimum-jerk profile), seconds")
    hold_s: float = Field(0.5, ge=0, description="hold after the lift, seconds")
    pulse_s: float = Field(0.008, gt=0, description="disturbance pulse duration, seconds")
    settle_s: float = Field(0.5, ge=0, description="settling after a pulse before the slip test, seconds")
    gravity_m_s2: float = Field(9.81, gt=0, description="gravity magnitude, along -z")
    slip_distance_m: float = Field(0.02, gt=0, description="slip when the CoM moves more than this in the hand")
    slip_angle_deg: float = Field(10.0, gt=0, description="slip when the object turns more than this in the hand")
    check_interval_s: float = Field(0.04, gt=0, description="how often health and release are checked")
    release_distance_m: float = Field(0.1, gt=0, description="object this far from its place in the hand has "
                                                            "fallen out: the trial ends early as a slip")
    eject_distance_m: float = Field(0.5, gt=0, description="farther than this from the hand: ejected (invalid)")
    max_penetration_m: float = Field(0.005, gt=0, description="deeper finger penetration: invalid")
    speed_margin_m_s: float = Field(2.0, gt=0, description="object speed allowed beyond free fall and pulses")
    max_angular_speed_rad_s: float = Field(200.0, gt=0, description="faster spin: invalid")


class FingerContact(BaseModel):
    """What one finger feels: total normal force (N) on the object and deepest penetration (m, >= 0)."""

    normal_force_n: float
    penetration_m: float


class Disturbance(BaseModel):
    """A force (N, world frame) on the object's CoM for `duration_s` seconds during the hold."""

    model_config = ConfigDict(frozen=True)

    force_n: tuple[float, float, float]
    duration_s: float = 0.008


class TrialResult(BaseModel):
    """One executed grasp: how far the object moved and turned in the hand, and whether the run was valid.

    `slipped` is None when the simulation went bad (`valid` False, reasons in `invalid_reasons`): an invalid
    run is never a slip or a hold. `released` means the object left the hand and the trial ended early.
    """

    grip_force_n: float
    mass_kg: float
    disturbance: Disturbance | None = None
    pulse_s: float | None = Field(None, description="pulse duration actually simulated (whole steps)")
    displacement_m: float | None
    rotation_deg: float | None
    slipped: bool | None
    valid: bool
    invalid_reasons: list[str] = []
    released: bool = False
    closing_forces_n: list[float] = Field(default_factory=list, description="finger normal forces after closing")
    sim_seconds: float
    wall_seconds: float

    @property
    def outcome(self) -> str:
        return "invalid" if not self.valid else ("slipped" if self.slipped else "held")

    @property
    def held(self) -> bool:
        return self.valid and self.slipped is False
