"""How sure a rate or a mean change is: a 95 % Wilson interval for every success rate, a seeded bootstrap
interval over grasps for every mean change, and the sentence a report may say about it.

The Wilson score interval stays inside [0, 1] and is honest at the small counts a benchmark has (11 attacks);
scipy computes it. The bootstrap resamples the grasps (percentile interval, 9,999 resamples, a fixed seed so a
report rebuilt from the same store prints the same interval). A change is "resolved" only when its interval
excludes zero; otherwise the report says it is not resolved with that many grasps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
RESAMPLES = 9999
SEED = 0


@dataclass(frozen=True)
class Rate:
    k: int
    n: int
    low: float | None  # None when n == 0
    high: float | None

    @property
    def value(self) -> float | None:
        return self.k / self.n if self.n else None

    def text(self) -> str:
        """'6/11 (55 %, 95 % CI 28-79 %)', or '—' without a count."""
        if not self.n or self.low is None or self.high is None:
            return "—"
        return f"{self.k}/{self.n} ({100 * self.k / self.n:.0f} %, CI {100 * self.low:.0f}-{100 * self.high:.0f} %)"


def wilson(k: int, n: int) -> Rate:
    """k successes of n with its 95 % Wilson score interval."""
    if n <= 0:
        return Rate(k, n, None, None)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=LEVEL, method="wilson")
    return Rate(k, n, float(ci.low), float(ci.high))


@dataclass(frozen=True)
class MeanChange:
    mean: float | None
    low: float | None
    high: float | None
    n: int

    @property
    def resolved(self) -> int:
        """+1: the interval lies above zero; -1: below; 0: it includes zero (or too few grasps)."""
        if self.low is None or self.high is None:
            return 0
        return 1 if self.low > 0 else -1 if self.high < 0 else 0

    def text(self, unit: str, digits: int = 2) -> str:
        if self.mean is None:
            return "—"
        if self.low is None or self.high is None:
            return f"{self.mean:+.{digits}f} {unit} (n {self.n})"
        return f"{self.mean:+.{digits}f} {unit} [{self.low:+.{digits}f}, {self.high:+.{digits}f}] (n {self.n})"


def bootstrap_mean(values: list[float], seed: int = SEED) -> MeanChange:
    """The mean of per-grasp changes and its 95 % bootstrap interval (None bounds below two grasps)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return MeanChange(None, None, None, 0)
    mean = float(x.mean())
    if x.size < 2:
        return MeanChange(mean, None, None, int(x.size))
    if np.allclose(x, x[0]):
        return MeanChange(mean, mean, mean, int(x.size))
    res = stats.bootstrap((x,), np.mean, confidence_level=LEVEL, n_resamples=RESAMPLES, method="percentile",
                          rng=np.random.default_rng(seed))
    return MeanChange(mean, float(res.confidence_interval.low), float(res.confidence_interval.high), int(x.size))


def change_sentence(change: MeanChange, direction: int, metric: str, engine: str) -> str:
    """'raised MinGF in pybullet' only when the interval excludes no change; else 'not resolved with N grasps'."""
    verb = {1: "raised", -1: "lowered"}
    r = change.resolved
    if r == 0:
        n = change.n
        return f"not resolved in {engine} with {n} grasp{'s' if n != 1 else ''}"
    return f"{verb[r]} {metric} in {engine}" + ("" if r == direction else " (the grasp got easier)")
