"""Severity-guided bracket-and-bisect on a grid: the slip-threshold search of one MaxED direction.

A disturbance trial tells not only held or slipped but how close it came: its severity, the larger ratio of
displacement and rotation to their slip thresholds (`slip.severity`, above 1 is a slip). Near the threshold
severity grows smoothly with the force on most grasps, about as a power of it, so the grid index where it
crosses 1 can be estimated from the trials already made (between a held and a slipped index on a log-log
scale, or from one of them with the exponent) and tried next. Severities that say little are not used: far
below the threshold they stay near their floor, and a violent slip jumps far past 1. Where an estimate does
not at least halve the bracket (going up: where two in a row still held), the next index is the plain step
(doubling up or bisecting), so the search is never worse than about twice plain bracket-and-bisect;
stepping down from a slip while nothing below is known to hold goes at least 1, 2, 4, ... indices at a time
(severities that stay just above 1 over a wide range of forces would otherwise let it creep).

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
#: near the threshold severity grows about as a power of the force; this exponent is assumed until a
#: direction's own trials show theirs (2-3 on the quick suite grasps' gradual slips)
EXPONENT = 2.5
#: the smallest severity ratio between two trials that gives an exponent
MIN_RISE = 1.05

#: a grid index -> (outcome, severity), or None when the trial was invalid (the caller has recorded where)
SeverityProbe = Callable[[int], tuple[Outcome, float] | None]


def severity_exponent(severity: dict[int, float], origin: float) -> float | None:
    """The exponent of severity against force between the least and the most severe informative trial
    (held in [INFORMATIVE_LOW, 1], slipped in [1, INFORMATIVE_HIGH]); None when they do not show the rise.
    `origin` is the (real) grid index of zero force."""
    pts = sorted((s, k) for k, s in severity.items() if INFORMATIVE_LOW <= s <= INFORMATIVE_HIGH and k > origin)
    if len(pts) < 2:
        return None
    (s1, k1), (s2, k2) = pts[0], pts[-1]
    if s2 < s1 * MIN_RISE or k2 <= k1:
        return None
    return math.log(s2 / s1) / math.log((k2 - origin) / (k1 - origin))


def _estimate(severity: dict[int, float], lo: int, hi: int | None, origin: float, exponent: float,
              keep_lo: int = 0, keep_hi: int = 0) -> float | None:
    """The (real) index where severity is estimated to cross 1, or None when the trials do not say: on a
    log-log scale (severity against force), the secant between two informative ends, else the assumed
    exponent through the informative one. An end kept by the last `keep_*` probes counts half as far from
    1 per probe beyond the first (the Illinois rule: a curved response no longer pins the estimate to one
    side)."""
    s_lo = severity.get(lo) if lo >= 0 else None
    s_hi = severity.get(hi) if hi is not None else None
    ends = []  # (log force, log severity, kept)
    if s_lo is not None and INFORMATIVE_LOW <= s_lo <= 1.0 and lo > origin:
        ends.append((math.log(lo - origin), math.log(s_lo), keep_lo))
    if hi is not None and s_hi is not None and 1.0 <= s_hi <= INFORMATIVE_HIGH and hi > origin:
        ends.append((math.log(hi - origin), math.log(s_hi), keep_hi))
    if len(ends) == 2:
        (u1, v1, c1), (u2, v2, c2) = ends
        v1, v2 = v1 * 0.5 ** max(0, c1 - 1), v2 * 0.5 ** max(0, c2 - 1)
        if v2 - v1 <= 0:
            return None
        u = u1 - v1 * (u2 - u1) / (v2 - v1)
    elif ends:
        u = ends[0][0] - ends[0][1] / exponent
    else:
        return None
    return origin + math.exp(min(u, 50.0))  # far beyond any grid: the caller clamps to its bracket


def guided_search(probe: SeverityProbe, lo: int, hi: int | None, last: int, start: int,
                  severity: dict[int, float], origin: float = -1.0,
                  exponent: float | None = None) -> tuple[int, int | None] | None:
    """Narrow (lo held or -1, hi slipped or None) on the grid 0..last to neighbours: (held, slipped), or
    (last, None) when `last` held; None when a probe was invalid. `start` is the first index tried when
    nothing is known; `severity` (index -> severity of this direction's trials so far) is updated; `origin`
    is the grid index of zero force (<= 0); `exponent` the one to assume (default EXPONENT) until this
    direction's trials show their own."""
    if not origin <= 0:
        raise ValueError(f"the grid index of zero force must not be positive, got {origin}")
    down = 1  # the next step below hi while nothing below it is known to hold
    plain = False  # the last estimate did not halve the bracket: take the plain step once
    held_up = 0  # estimated steps up in a row that still held
    kept = [0, 0]  # how many probes in a row kept lo / kept hi
    while True:
        if hi is not None and hi - lo <= 1:
            return lo, hi
        if hi is None and lo >= last:
            return last, None
        p = min(max(severity_exponent(severity, origin) or exponent or EXPONENT, 0.5), 10.0)
        t = None if plain else _estimate(severity, lo, hi, origin, p, *kept)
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
        # an estimate that did not halve the bracket (going up: two that still held) is followed by a plain step
        held_up = held_up + 1 if t is not None and hi is None else 0
        plain = t is not None and (held_up >= 2 or (width is not None and hi is not None and hi - lo > width / 2))
