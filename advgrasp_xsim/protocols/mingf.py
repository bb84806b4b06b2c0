"""MinGF: the minimal grasp force (per finger, N) that lifts a 1 kg object.

Paper: start at 50 N and decrease by 0.2 N per trial until the object slips; the answer is the last force
that held. Fast: bracket and bisect on the same 0.2 N grid, optionally from a guess (e.g. the analytic
minimal grip force). Every trial is fresh (reset, close, lift, hold): the grip force shapes the closing.
"""

from __future__ import annotations

from advgrasp_xsim.backends.base import Backend
from advgrasp_xsim.protocols.result import Ledger, LevelRecord, Progress, ProtocolResult, from_sweep, record_level
from advgrasp_xsim.protocols.sweep import Mode, Outcome, grid_last, grid_value, search
from advgrasp_xsim.protocols.trial import run_trial

START_N = 50.0
STEP_N = 0.2
FLOOR_N = 0.2
MASS_KG = 1.0


def min_grasp_force(backend: Backend, mode: Mode = "fast", mass_kg: float = MASS_KG, start_n: float = START_N,
                    step_n: float = STEP_N, floor_n: float = FLOOR_N, guess_n: float | None = None,
                    progress: Progress | None = None) -> ProtocolResult:
    """MinGF on a set-up backend. `guess_n` only steers the fast search's first probe, never the answer."""
    ledger = Ledger(progress)
    last = grid_last(0.0, step_n, start_n - floor_n)
    levels: list[LevelRecord] = []

    def value(k: int) -> float:
        return grid_value(start_n, -step_n, k)

    def test(k: int) -> Outcome:
        r = run_trial(backend, value(k), mass_kg)
        return record_level(ledger, levels, r, value(k), f"MinGF {value(k):g} N")  # type: ignore[return-value]

    guess = None if guess_n is None else round((start_n - guess_n) / step_n)
    out = search(test, last, mode, guess)
    reasons = [x for lv in levels for x in lv.invalid_reasons]
    return from_sweep(backend, "mingf", mode, "N", out.index, out.capped, value, last, start_n, step_n, ledger,
                      levels, ">", {"mass_kg": mass_kg}, reasons, extra={"guess_n": guess_n})
