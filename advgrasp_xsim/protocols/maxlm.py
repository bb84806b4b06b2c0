"""MaxLM: the maximal liftable mass (kg) with 50 N per finger.

Paper: start at 1 kg and increase by 0.1 kg per trial until the object slips; the answer is the last
mass that held. Fast: bracket and bisect on the same 0.1 kg grid. The search stops at `cap_kg` and then
reports MaxLM >= cap rather than looping on. Mass changes scale the inertia with it.
"""

from __future__ import annotations

from advgrasp_xsim.backends.base import Backend
from advgrasp_xsim.protocols.result import Ledger, LevelRecord, Progress, ProtocolResult, from_sweep, record_level
from advgrasp_xsim.protocols.sweep import Mode, Outcome, grid_last, grid_value, search
from advgrasp_xsim.protocols.trial import run_trial

START_KG = 1.0
STEP_KG = 0.1
CAP_KG = 50.0
GRIP_N = 50.0


def max_liftable_mass(backend: Backend, mode: Mode = "fast", grip_force_n: float = GRIP_N,
                      start_kg: float = START_KG, step_kg: float = STEP_KG, cap_kg: float = CAP_KG,
                      guess_kg: float | None = None, progress: Progress | None = None) -> ProtocolResult:
    """MaxLM on a set-up backend. `guess_kg` only steers the fast search's first probe."""
    ledger = Ledger(progress)
    last = grid_last(start_kg, step_kg, cap_kg)
    levels: list[LevelRecord] = []

    def value(k: int) -> float:
        return grid_value(start_kg, step_kg, k)

    def test(k: int) -> Outcome:
        r = run_trial(backend, grip_force_n, value(k))
        return record_level(ledger, levels, r, value(k), f"MaxLM {value(k):g} kg")  # type: ignore[return-value]

    guess = None if guess_kg is None else round((guess_kg - start_kg) / step_kg)
    out = search(test, last, mode, guess)
    reasons = [x for lv in levels for x in lv.invalid_reasons]
    return from_sweep(backend, "maxlm", mode, "kg", out.index, out.capped, value, last, start_kg, step_kg, ledger,
                      levels, "<", {"grip_force_n": grip_force_n}, reasons, extra={"guess_kg": guess_kg})
