"""Did an attack work? One verdict per (attack, engine, metric) from the store's two measurements.

An attack *succeeded* when it made the grasp harder: MinGF up, MaxLM or MaxED down, by more than the noise
band, which is two steps of the protocol's own grid (`MeasurementRecord.resolution`: 0.2 N, 0.1 kg, 1 N), so
a change the protocol cannot resolve is "no effect". A change beyond the band the other way "made the grasp
easier". When either measurement went bad in the engine (status invalid) the verdict is "invalid"; when one
is missing or its job failed there is no verdict ("missing") and the report lists it.

A value known only as a bound (`value` None, `bound` '>' or '<' with `bound_value`, e.g. MinGF above the 50 N
cap) enters with its bound value, and the change is marked as bounded; the numbers are the store's own.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from advgrasp_xsim.protocols.measure import UNITS
from advgrasp_xsim.protocols.tolerances import GRID_STEPS
from advgrasp_xsim.runner.records import MeasurementRecord

#: +1: the attack aims to raise the metric (MinGF); -1: to lower it (MaxLM, MaxED).
ATTACK_DIRECTION: dict[str, int] = {"mingf": +1, "maxlm": -1, "maxed": -1}
METRIC_UNITS: dict[str, str] = UNITS
METRIC_LABELS: dict[str, str] = {"mingf": "MinGF", "maxlm": "MaxLM", "maxed": "MaxED"}
#: The protocols' grid steps, used only when a record lacks its own `resolution`.
DEFAULT_RESOLUTION: dict[str, float] = GRID_STEPS
BAND_STEPS = 2


class Verdict(str, Enum):
    """What an attack did to one metric in one engine."""

    SUCCEEDED = "attack succeeded"
    NO_EFFECT = "no effect"
    EASIER = "made the grasp easier"
    INVALID = "invalid"
    MISSING = "missing"


#: The verdicts that count as an engine's judgement (kappa, agreement); MISSING is not one.
JUDGED: tuple[Verdict, ...] = (Verdict.SUCCEEDED, Verdict.NO_EFFECT, Verdict.EASIER, Verdict.INVALID)
#: The verdicts of two valid measurements (success fractions are over these).
MEASURED: tuple[Verdict, ...] = (Verdict.SUCCEEDED, Verdict.NO_EFFECT, Verdict.EASIER)


def effective_value(rec: MeasurementRecord | None) -> float | None:
    """The measured value, or the bound value when the protocol only bounded it; None without either."""
    if rec is None or rec.status != "done":
        return None
    if rec.value is not None:
        return rec.value
    return rec.bound_value


def display_value(rec: MeasurementRecord | None, fmt: str = "{:.2f}") -> str:
    """The value as the report prints it: '12.40', '>50.00' for a bound, 'invalid', 'failed' or '—'."""
    if rec is None:
        return "—"
    if rec.status != "done":
        return rec.status
    v = effective_value(rec)
    if v is None:
        return "—"
    prefix = "" if rec.value is not None or not rec.bound or rec.bound == "=" else rec.bound
    return prefix + fmt.format(v)


def band(metric: str, *recs: MeasurementRecord | None) -> float:
    """The noise band: two grid steps of the protocol (the records' own resolution, else the default)."""
    steps = [r.resolution for r in recs if r is not None and r.resolution is not None]
    step = max(steps) if steps else DEFAULT_RESOLUTION[metric]
    return BAND_STEPS * step


@dataclass(frozen=True)
class Change:
    """Origin vs adversarial for one attack, engine and metric."""

    metric: str
    engine: str
    origin: MeasurementRecord | None
    adversarial: MeasurementRecord | None
    change: float | None  # adversarial - origin, in the metric's unit
    band: float
    verdict: Verdict
    bounded: bool  # one side is a bound, not a value


def classify(metric: str, delta: float | None, noise: float) -> Verdict:
    """The verdict of a change `delta` (adversarial - origin) against the band `noise`."""
    if delta is None:
        return Verdict.MISSING
    signed = delta * ATTACK_DIRECTION[metric]
    edge = noise + 1e-9 * max(1.0, noise)  # values on the grid: 5.8 - 5.6 is two steps, not more
    if signed > edge:
        return Verdict.SUCCEEDED
    if signed < -edge:
        return Verdict.EASIER
    return Verdict.NO_EFFECT


def compare(metric: str, engine: str, origin: MeasurementRecord | None,
            adversarial: MeasurementRecord | None) -> Change:
    """The change and verdict for one attack in one engine."""
    noise = band(metric, origin, adversarial)
    bounded = any(r is not None and r.status == "done" and r.value is None for r in (origin, adversarial))
    if any(r is not None and r.status == "invalid" for r in (origin, adversarial)):
        return Change(metric, engine, origin, adversarial, None, noise, Verdict.INVALID, bounded)
    a, b = effective_value(origin), effective_value(adversarial)
    delta = None if a is None or b is None else b - a
    return Change(metric, engine, origin, adversarial, delta, noise, classify(metric, delta, noise), bounded)
