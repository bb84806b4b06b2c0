"""Severity-guided bracket-and-bisect on a grid: the slip-threshold search of one MaxED direction.

A disturbance trial tells not only held or slipped but how close it came: its severity, the larger ratio of
displacement and rotation to their slip thresholds (`slip.severity`, above 1 is a slip). Near the threshold
severity grows smoothly with the force on most grasps, so the grid index where it crosses 1 can be estimated
from the trials already made (between a held and a slipped index; or from one of them with the slope of
the held ones) and tried next. Severities that say little are not used: far below the threshold they stay
near their floor, and a violent slip jumps far past 1. Where an estimate does not at least halve the
bracket (going up: where it still held), the next index is the plain step (doubling up or bisecting), so
the search is never worse than about twice plain bracket-and-bisect; stepping down from a slip while nothing
below is known to hold goes at least 1, 2, 4, ... indices at a time (severities that stay just above 1 over
a wide range of forces would otherwise let it creep).

The answer is exact: like plain bisection the search ends with a held index next to a slipped one, so where
slip is monotone in the force it is the index the paper scan finds; the estimates only choose which
indices to try.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from advgrasp_xsim.protocols.sweep import Outcome

#: severities in [INFORMATIVE_LOW, 1] (held) or [1, INFORMATIVE_HIGH] (slipped) locate the threshold
INFORMATIVE_LOW = 0.3
INFORMATIVE_HIGH = 1.5
#: the smallest severity change between two trials that gives a slope
MIN_RISE = 0.05

#: a grid index -> (outcome, severity), or None when the trial was invalid (the caller has recorded where)
SeverityProbe = Callable[[int], tuple[Outcome, float] | None]


def severity_slope(severity: dict[int, float]) -> float | None:
    """Severity per grid index near the threshold: between the least and the most severe informative trial
    (held in [INFORMATIVE_LOW, 1], slipped in [1, INFORMATIVE_HIGH]); None when they do not show the rise."""
    pts = sorted((s, k) for k, s in severity.items() if INFORMATIVE_LOW <= s <= INFORMATIVE_HIGH)
    if len(pts) < 2:
        return None
    (s1, k1), (s2, k2) = pts[0], pts[-1]
    if s2 - s1 < MIN_RISE or k2 <= k1:
        return None
    return (s2 - s1) / (k2 - k1)


def _estimate(severity: dict[int, float], lo: int, hi: int | None, slope: float | None,
              keep_lo: int = 0, keep_hi: int = 0) -> float | None:
    """The (real) index where severity is estimated to cross 1, or None when the trials do not say. Between
    two informative ends it is the secant; an end kept by the last `keep_*` probes counts half as far from 1
    per probe beyond the first (the Illinois rule: a curved response no longer pins the estimate to one side)."""
    s_lo = severity.get(lo) if lo >= 0 else None
    s_hi = severity.get(hi) if hi is not None else None
    use_lo = s_lo is not None and INFORMATIVE_LOW <= s_lo <= 1.0
    use_hi = s_hi is not None and 1.0 <= s_hi <= INFORMATIVE_HIGH
    if use_lo and use_hi and hi is not None and s_hi > s_lo:  # type: ignore[operator]
        d_lo = (1.0 - s_lo) * 0.5 ** max(0, keep_lo - 1)  # type: ignore[operator]
        d_hi = (s_hi - 1.0) * 0.5 ** max(0, keep_hi - 1)  # type: ignore[operator]
        return lo + d_lo * (hi - lo) / (d_lo + d_hi) if d_lo + d_hi > 0 else None
    if slope is None or slope <= 0:
        return None
    if use_lo:
        return lo + (1.0 - s_lo) / slope  # type: ignore[operator]
    if use_hi and hi is not None:
        return hi - (s_hi - 1.0) / slope  # type: ignore[operator]
    return None


def guided_search(probe: SeverityProbe, lo: int, hi: int | None, last: int, start: int,
                  severity: dict[int, float], slope_hint: float | None = None) -> tuple[int, int | None] | None:
    """Narrow (lo held or -1, hi slipped or None) on the grid 0..last to neighbours: (held, slipped), or
    (last, None) when `last` held; None when a probe was invalid. `start` is the first index tried when
    nothing is known; `severity` (index -> severity of this direction's trials so far) is updated."""
    down = 1  # the next step below hi while nothing below it is known to hold
    plain = False  # the last estimate did not halve the bracket: take the plain step once
    kept = [0, 0]  # how many probes in a row kept lo / kept hi
    while True:
        if hi is not None and hi - lo <= 1:
            return lo, hi
        if hi is None and lo >= last:
            return last, None
        t = None if plain else _estimate(severity, lo, hi, severity_slope(severity) or slope_hint, *kept)
        if hi is None:  # nothing slipped yet: go up, at most doubling
            if lo < 0:
                k = min(start, last)
            else:
                k = min(2 * lo + 1, last)
                if t is not None:
                    k = min(k, max(math.floor(t) + 1, lo + 1))
        elif lo < 0:  # nothing below hi known to hold: step down at least 1, 2, 4, ... (further if estimated)
            k = max(0, hi - down if t is None else min(hi - down, math.floor(t)))
            down *= 2
        elif t is not None:
            k = min(max(math.floor(t), lo + 1), hi - 1)
        else:
            k = (lo + hi) // 2
        width = None if hi is None else hi - lo
        r = probe(k)
        if r is None:
            return None
        outcome, severity[k] = r
        if outcome == "held":
            lo = k
            kept = [0, kept[1] + 1]
        else:
            hi = k
            kept = [kept[0] + 1, 0]
        # an estimate that did not halve the bracket (or, going up, still held) is followed by a plain step
        plain = t is not None and (hi is None or (width is not None and hi - lo > width / 2))
