"""Search logic shared by the three protocols: a grid of values and a monotone held/slipped test.

The grid is v_k = start + k * step for k = 0..last (e.g. MinGF: 50, 49.8, ... N). The answer is the last
index held before the first slip. `paper` scans k = 0, 1, 2, ... exactly as the method describes.
`fast` tests k = 0, brackets the boundary by exponentially growing steps (from an optional guess), then
bisects the bracket: the same resolution with O(log) tests. Where the response is monotone in k the two
return the same index; where it is not, they may differ and the paper scan is the reference.

An invalid test stops either search: an unphysical simulation is never taken as a hold or a slip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal
from collections.abc import Callable

import numpy as np

Outcome = Literal["held", "slipped", "invalid"]
Mode = Literal["paper", "fast"]
MODES: tuple[str, ...] = ("paper", "fast")


@dataclass
class SweepOutcome:
    """Result of a grid search: `index` of the last held value (-1: the start did not hold; None: invalid)."""

    index: int | None
    capped: bool = False
    invalid_at: int | None = None
    tested: dict[int, Outcome] = field(default_factory=dict)

    @property
    def held_at_start(self) -> bool | None:
        return None if 0 not in self.tested or self.tested[0] == "invalid" else self.tested[0] == "held"


def grid_value(start: float, step: float, k: int) -> float:
    """The k-th grid value, rounded to remove float drift (0.2 N steps stay 49.8, 49.6, ...)."""
    return float(np.round(start + k * step, 9))


def grid_last(start: float, step: float, limit: float) -> int:
    """Largest k with grid_value(k) still within `limit` (inclusive)."""
    return max(0, int(np.floor((limit - start) / step + 1e-9)))


class _Tester:
    def __init__(self, test: Callable[[int], Outcome]):
        self.test = test
        self.out = SweepOutcome(index=None)

    def __call__(self, k: int) -> Outcome:
        if k not in self.out.tested:
            self.out.tested[k] = self.test(k)
        return self.out.tested[k]


def paper_scan(test: Callable[[int], Outcome], last: int) -> SweepOutcome:
    """k = 0, 1, ... until the first slip; the answer is the index before it (capped if `last` held)."""
    t = _Tester(test)
    for k in range(last + 1):
        o = t(k)
        if o == "invalid":
            t.out.invalid_at = k
            return t.out
        if o == "slipped":
            t.out.index = k - 1
            return t.out
    t.out.index, t.out.capped = last, True
    return t.out


def fast_search(test: Callable[[int], Outcome], last: int, guess: int | None = None) -> SweepOutcome:
    """Bracket-and-bisect: k = 0, then exponential probing from `guess` (default 1), then bisection."""
    t = _Tester(test)

    def probe(k: int) -> Outcome | None:
        o = t(k)
        if o == "invalid":
            t.out.invalid_at = k
            return None
        return o

    o = probe(0)
    if o is None:
        return t.out
    if o == "slipped":
        t.out.index = -1
        return t.out
    if last == 0:
        t.out.index, t.out.capped = 0, True
        return t.out
    lo, hi = 0, None  # lo: highest index known held; hi: lowest known slipped
    g = 1 if guess is None else int(min(max(guess, 1), last))
    o = probe(g)
    if o is None:
        return t.out
    if o == "held":
        lo, step = g, 1
        while hi is None:
            k = min(lo + step, last)
            o = probe(k)
            if o is None:
                return t.out
            if o == "held":
                lo = k
                if k == last:
                    t.out.index, t.out.capped = last, True
                    return t.out
                step *= 2
            else:
                hi = k
        found = bisect(probe, lo, hi)
    else:
        found = bracket_below(probe, lo, g)
    if found is not None:
        t.out.index = found[0]
    return t.out


#: a grid index -> its outcome, or None when the trial was invalid (the caller has recorded where)
Probe = Callable[[int], Outcome | None]


def bisect(probe: Probe, lo: int, hi: int) -> tuple[int, int] | None:
    """Narrow `lo` (held, or -1) and `hi` (slipped) to neighbours; None when a probe was invalid."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        o = probe(mid)
        if o is None:
            return None
        if o == "held":
            lo = mid
        else:
            hi = mid
    return lo, hi


def bracket_below(probe: Probe, lo: int, hi: int) -> tuple[int, int] | None:
    """`hi` slipped, `lo` held (-1: nothing below is known): step down from `hi` by 1, 2, 4, ... until a hold
    or `lo`, then bisect; the final neighbours (held, slipped), or None when a probe was invalid."""
    step = 1
    while True:
        k = hi - step
        if k <= lo:
            break
        o = probe(k)
        if o is None:
            return None
        if o == "held":
            lo = k
            break
        hi = k
        step *= 2
    return bisect(probe, lo, hi)


def search(test: Callable[[int], Outcome], last: int, mode: Mode, guess: int | None = None) -> SweepOutcome:
    """Run the paper scan or the fast search over grid indices 0..last."""
    if mode == "paper":
        return paper_scan(test, last)
    if mode == "fast":
        return fast_search(test, last, guess)
    raise ValueError(f"unknown mode {mode!r}")
