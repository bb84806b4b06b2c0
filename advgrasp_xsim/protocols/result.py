"""The record a protocol returns: the measured value (or an honest bound), how it was found, what it cost."""

from __future__ import annotations

import time
from typing import Any, Literal
from collections.abc import Callable

from pydantic import BaseModel, Field

from advgrasp_xsim.backends.base import Backend, TrialResult

Metric = Literal["mingf", "maxlm", "maxed"]
METRICS: tuple[str, ...] = ("mingf", "maxlm", "maxed")
Status = Literal["ok", "not_held_at_start", "capped", "invalid"]

#: Progress callback: (trials done so far, what is being tested now).
Progress = Callable[[int, str], None]


class LevelRecord(BaseModel):
    """One tested grid value: its outcome and the trials it took (MaxED: one per direction tried)."""

    value: float
    outcome: Literal["held", "slipped", "invalid"]
    trials: int
    displacement_m: float | None = None
    rotation_deg: float | None = None
    direction: list[float] | None = Field(None, description="MaxED: the direction that slipped or was worst")
    invalid_reasons: list[str] = []


class ProtocolResult(BaseModel):
    """A MinGF / MaxLM / MaxED measurement.

    `value` is the last grid value that held, with `bound` "=". When the start did not hold, or the grid
    limit held, `value` is None and `bound`/`bound_value` state what is known (e.g. MinGF > 50 N); `display`
    says it in words. `status` "invalid" means a simulation went bad and the search stopped (reasons given).
    """

    engine: str
    engine_version: str
    metric: Metric
    mode: str
    unit: str
    value: float | None
    bound: Literal["=", ">", "<", "<=", ">="] | None
    bound_value: float | None
    display: str
    status: Status
    held_at_start: bool | None
    start: float
    resolution: float
    limit: float
    trials: int
    sim_seconds: float
    wall_seconds: float
    fixed: dict[str, float] = Field(default_factory=dict, description="held fixed: mass_kg, grip_force_n")
    object: str = ""
    gripper: str = ""
    fingertip: str = ""
    gripper_model: str = Field("parametric", description="parametric fingertips or the articulated robotiq hand")
    hand: dict[str, Any] = Field(default_factory=dict, description="articulated hand: model, width, calibration")
    contact_model: dict[str, Any] = Field(default_factory=dict)
    trial_config: dict[str, Any] = Field(default_factory=dict)
    settings: dict[str, Any] = Field(default_factory=dict)
    levels: list[LevelRecord] = Field(default_factory=list)
    invalid_reasons: list[str] = []
    extra: dict[str, Any] = Field(default_factory=dict)


class Ledger:
    """Counts trials, simulated and wall seconds across a protocol run, and reports progress."""

    def __init__(self, progress: Progress | None = None):
        self.trials = 0
        self.sim_seconds = 0.0
        self.t0 = time.perf_counter()
        self.progress = progress

    def add(self, r: TrialResult, label: str) -> TrialResult:
        self.trials += 1
        self.sim_seconds += r.sim_seconds
        if self.progress is not None:
            self.progress(self.trials, label)
        return r

    @property
    def wall_seconds(self) -> float:
        return time.perf_counter() - self.t0


def record_level(ledger: Ledger, levels: list[LevelRecord], r: TrialResult, value: float, label: str) -> str:
    """Count one single-trial grid level (MinGF, MaxLM), keep its record, and return its outcome."""
    ledger.add(r, label)
    levels.append(LevelRecord(value=value, outcome=r.outcome, trials=1, displacement_m=r.displacement_m,
                              rotation_deg=r.rotation_deg, invalid_reasons=r.invalid_reasons))
    return r.outcome


def base_fields(backend: Backend) -> dict[str, Any]:
    """What every result records about the engine, object, gripper and settings."""
    assert backend.obj is not None and backend.gripper is not None and backend.contact_model is not None
    return {
        "engine": backend.name,
        "engine_version": backend.version,
        "object": backend.obj.name,
        "gripper": backend.gripper.gripper,
        "fingertip": backend.gripper.fingertip,
        "gripper_model": backend.gripper_model,
        "hand": backend.hand_description() if hasattr(backend, "hand_description") else {},
        "contact_model": backend.contact_model.model_dump(),
        "trial_config": backend.config.model_dump(),
        "settings": {"engine": backend.name, **backend.settings.model_dump()},
    }


NAMES = {"mingf": "MinGF", "maxlm": "MaxLM", "maxed": "MaxED"}


def _fmt(v: float, unit: str) -> str:
    return f"{v:g} {unit}"


def from_sweep(
    backend: Backend,
    metric: Metric,
    mode: str,
    unit: str,
    index: int | None,
    capped: bool,
    value_of: Callable[[int], float],
    last: int,
    start: float,
    resolution: float,
    ledger: Ledger,
    levels: list[LevelRecord],
    below_start: Literal[">", "<"],
    fixed: dict[str, float],
    invalid_reasons: list[str] | None = None,
    not_held_note: str | None = None,
    extra: dict[str, Any] | None = None,
) -> ProtocolResult:
    """Turn a grid-search outcome into a result with an honest value or bound.

    `below_start` is the bound when the start value fails: ">" for MinGF (needs more than 50 N), "<" for
    MaxLM and MaxED. A held limit gives the opposite inclusive bound (MinGF <= 0.2 N, MaxLM >= cap).
    """
    name = NAMES[metric]
    limit = value_of(last)
    value = bound_value = None
    bound: Literal["=", ">", "<", "<=", ">="] | None = None
    if index is None:
        status, display = "invalid", f"{name}: a simulation went bad; no value (see invalid_reasons)"
        held = None if not levels else (levels[0].outcome == "held" if levels[0].outcome != "invalid" else None)
    elif index < 0:
        status, held = "not_held_at_start", False
        bound, bound_value = below_start, start
        display = not_held_note or f"{name} {below_start} {_fmt(start, unit)} (the start value did not hold)"
    elif capped:
        status, held = "capped", True
        bound = "<=" if below_start == ">" else ">="
        bound_value = limit
        display = f"{name} {bound} {_fmt(limit, unit)} (the search limit still held)"
    else:
        status, held = "ok", True
        value, bound, bound_value = value_of(index), "=", value_of(index)
        display = f"{name} = {_fmt(value, unit)}"
    return ProtocolResult(
        **base_fields(backend), metric=metric, mode=mode, unit=unit, value=value, bound=bound,
        bound_value=bound_value, display=display, status=status, held_at_start=held, start=start,
        resolution=resolution, limit=limit, trials=ledger.trials, sim_seconds=ledger.sim_seconds,
        wall_seconds=ledger.wall_seconds, fixed=fixed, levels=levels, invalid_reasons=invalid_reasons or [],
        extra=extra or {},
    )
