"""MaxED fast mode's per-direction search: the same answer as the level-by-level search it replaced (kept as
`algorithm="levelwise"`) and as the paper scan, in at most 100 trials (the severity-guided default and the
fifty-direction pad cases in every engine: tests/test_maxed_guided.py)."""

from __future__ import annotations

import random

import numpy as np
import pytest

from advgrasp_xsim.backends.base import TrialResult
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols.maxed import _per_direction, max_external_disturbance
from advgrasp_xsim.protocols.result import Ledger
from advgrasp_xsim.protocols.sweep import grid_value, paper_scan


def _trial(slipped: bool | None) -> TrialResult:
    return TrialResult(grip_force_n=50.0, mass_kg=1.0, displacement_m=0.0, rotation_deg=0.0, slipped=slipped,
                       valid=slipped is not None, sim_seconds=0.5, wall_seconds=0.0)


@pytest.mark.parametrize("seed", range(40))
def test_per_direction_equals_the_paper_scan_on_monotone_thresholds(seed):
    """Synthetic grasps: direction i slips from grid index t_i on (monotone); paper's answer is min t_i - 1."""
    rng = random.Random(seed)
    n, last = rng.choice([1, 3, 16, 50]), rng.choice([5, 60, 999])
    thresholds = [rng.randint(0, last + 5) for _ in range(n)]  # > last: holds up to the cap
    order = list(range(n))
    rng.shuffle(order)
    dirs = np.eye(3)[np.arange(n) % 3]
    calls = []

    def disturb(f, i):
        k = int(round(f - 1.0))
        calls.append((k, i))
        return _trial(k >= thresholds[i])

    out = _per_direction(disturb, order, last, lambda k: grid_value(1.0, 1.0, k), Ledger(), [], dirs)

    def level(k):
        return "slipped" if any(k >= t for t in thresholds) else "held"

    ref = paper_scan(level, last)
    assert (out.index, out.capped) == (ref.index, ref.capped)
    assert len(set(calls)) == len(calls)  # never the same (level, direction) twice


def test_per_direction_stops_at_an_invalid_trial():
    def disturb(f, i):
        return _trial(None if (i == 1 and f >= 3.0) else f >= 10.0)

    out = _per_direction(disturb, [0, 1, 2], 50, lambda k: grid_value(1.0, 1.0, k), Ledger(), [], np.eye(3))
    assert out.index is None and out.invalid_at is not None


ENGINES = [e for e in ("pybullet", "mujoco") if is_installed(e)]


@pytest.mark.engine
@pytest.mark.parametrize("engine", ENGINES)
def test_same_value_as_the_levelwise_search_in_at_most_100_trials(engine):
    """The conformance box (point tips) with 16 directions: both fast searches and a reduced paper scan."""
    obj = load_object("builtin:box")
    with get_backend(engine) as b:
        b.setup(obj, default_grasp(obj), ContactModel(), "point")
        new = max_external_disturbance(b, "fast", n_directions=16)
        old = max_external_disturbance(b, "fast", n_directions=16, algorithm="levelwise")
    assert new.status == old.status == "ok"
    assert new.value == old.value and new.value > 50.0
    assert new.trials <= 100 < old.trials, (new.trials, old.trials)
    assert new.extra["algorithm"] == "guided" and old.extra["algorithm"] == "levelwise"
