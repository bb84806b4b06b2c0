"""MaxED's severity-guided search: exactly the paper scan's answer wherever slip is monotone, whatever the
severities say (they only choose which forces are tried), and at most 100 trials on realistic grasps."""

from __future__ import annotations

import math
import random
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from advgrasp_xsim.backends.base import TrialConfig, TrialResult
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.protocols import maxed
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.protocols.guided import guided_search
from advgrasp_xsim.protocols.result import Ledger
from advgrasp_xsim.protocols.sweep import grid_value, paper_scan

SHAPES = ("smooth", "violent", "plateau", "random")


def _severity(shape: str, k: int, t: int, rng_seed: int) -> float:
    """A severity consistent with 'slips above index t' (held iff <= 1), of one of four kinds: smooth growth
    through 1, a violent jump past 1, a long plateau just below 1, or anything at all."""
    x = (k + 1) / (t + 1.5)  # < 1 exactly where held
    if shape == "smooth":
        return x**2.5
    if shape == "violent":
        return 0.4 * x**3 if x < 1 else 5.0 + x
    if shape == "plateau":
        return min(x**2, 0.98) if x < 1 else 1.0 + 0.01 * x
    r = random.Random(hash((rng_seed, k))).random()
    return r if x < 1 else 1.0 + 20.0 * r


@settings(max_examples=300, deadline=None)
@given(last=st.integers(0, 999), t=st.integers(-1, 1100), start=st.integers(0, 60),
       shape=st.sampled_from(SHAPES), seed=st.integers(0, 10**6), exponent=st.sampled_from([None, 0.01, 2.5, 50.0]),
       origin=st.sampled_from([-1.0, -0.5, 0.0, -250.0]))
def test_one_direction_ends_at_the_paper_scans_boundary(last, t, start, shape, seed, exponent, origin):
    calls: list[int] = []

    def probe(k):
        calls.append(k)
        return ("slipped" if k > t else "held"), _severity(shape, k, t, seed)

    found = guided_search(probe, -1, None, last, start, {}, origin, exponent)
    ref = paper_scan(lambda k: "slipped" if k > t else "held", last)
    assert found is not None
    assert found[0] == ref.index and (found[1] is None) == ref.capped
    assert len(set(calls)) == len(calls)
    assert len(calls) <= 4 * (last + 1).bit_length() + 4  # never much worse than plain bracket-and-bisect


def test_a_direction_searched_below_a_slip_and_an_invalid_trial():
    def probe(k):
        return ("slipped" if k > 40 else "held"), _severity("smooth", k, 40, 0)

    sev: dict[int, float] = {}
    assert guided_search(probe, -1, 90, 999, 31, sev) == (40, 41)
    assert all(k < 90 for k in sev)
    assert guided_search(lambda k: None, -1, None, 999, 31, {}) is None
    with pytest.raises(ValueError, match="zero force"):
        guided_search(probe, -1, None, 999, 31, {}, origin=1.0)


def _trial(slipped: bool, severity: float) -> TrialResult:
    return TrialResult(grip_force_n=50.0, mass_kg=1.0, displacement_m=0.02 * severity, rotation_deg=0.0,
                       slipped=slipped, valid=True, sim_seconds=0.5, wall_seconds=0.0)


@pytest.mark.parametrize("seed", range(40))
def test_guided_per_direction_equals_the_paper_scan_on_monotone_thresholds(seed):
    """Synthetic grasps: direction i slips above grid index t_i (monotone); paper's answer is min t_i."""
    rng = random.Random(seed)
    n, last = rng.choice([1, 3, 16, 50]), rng.choice([5, 60, 999])
    thresholds = [rng.randint(-1, last + 5) for _ in range(n)]  # > last: holds up to the cap
    shape = SHAPES[seed % len(SHAPES)]
    order = list(range(n))
    rng.shuffle(order)
    calls = []

    def disturb(f, i):
        k = int(round(f - 1.0))
        calls.append((k, i))
        return _trial(k > thresholds[i], _severity(shape, k, thresholds[i], seed * 100 + i))

    out = maxed._per_direction(disturb, order, last, lambda k: grid_value(1.0, 1.0, k), Ledger(), [],
                               np.eye(3)[np.arange(n) % 3], lambda r: r.displacement_m / 0.02, rng.randint(0, 40))
    ref = paper_scan(lambda k: "slipped" if any(k > t for t in thresholds) else "held", last)
    assert (out.index, out.capped) == (ref.index, ref.capped)
    assert len(set(calls)) == len(calls)


class _FakeGrasp:
    """A fake engine for the whole protocol: direction d slips above a smooth threshold field over the sphere
    (N), with smoothly growing severities; the settled hold always holds."""

    def __init__(self, seed: int):
        rng = np.random.default_rng(seed)
        self.a, self.b = rng.uniform(60, 200), rng.uniform(0.1, 0.5)
        self.u, self.v = rng.normal(size=3), rng.normal(size=3)
        self.config = TrialConfig()
        self.backend = SimpleNamespace(
            name="fake", version="fake 1", obj=SimpleNamespace(name="fake"), gripper_model="parametric",
            gripper=SimpleNamespace(gripper="two_finger", fingertip="pad"), contact_model=ContactModel(),
            config=self.config, settings=SimpleNamespace(model_dump=lambda: {}))

    def threshold_n(self, d: np.ndarray) -> float:
        u, v = self.u / np.linalg.norm(self.u), self.v / np.linalg.norm(self.v)
        return self.a * (1.0 + self.b * float(d @ u) + 0.5 * self.b * float(d @ v) ** 2)

    def trial(self, disturbance) -> TrialResult:
        if disturbance is None:
            return _trial(False, 0.01)
        f = np.asarray(disturbance.force_n)
        mag = float(np.linalg.norm(f))
        x = mag / self.threshold_n(f / mag)
        return _trial(x > 1.0, x**2.5)


@pytest.mark.parametrize("seed", range(6))
def test_fast_mode_equals_paper_mode_end_to_end_in_at_most_100_trials(monkeypatch, seed):
    fake = _FakeGrasp(seed)
    monkeypatch.setattr(maxed, "settled_hold", lambda b, f, m: (fake.trial(None), object()))
    monkeypatch.setattr(maxed, "run_trial", lambda b, f, m, d=None: fake.trial(d))
    monkeypatch.setattr(maxed, "run_disturbance", lambda b, snap, d, detached=False: fake.trial(d))
    monkeypatch.setattr(maxed, "static_bounds", lambda *a: None)
    n = 12  # paper mode tries every direction at every level: keep it short
    paper = maxed.max_external_disturbance(fake.backend, "paper", n_directions=n)
    guided = maxed.max_external_disturbance(fake.backend, "fast", n_directions=n)
    plain = maxed.max_external_disturbance(fake.backend, "fast", n_directions=n, algorithm="per_direction")
    expected = math.floor(min(fake.threshold_n(d) for d in fibonacci_sphere(n)))
    assert paper.value == guided.value == plain.value == expected
    assert guided.extra["algorithm"] == "guided" and plain.extra["algorithm"] == "per_direction"
    fifty = maxed.max_external_disturbance(fake.backend, "fast")
    assert fifty.value == math.floor(min(fake.threshold_n(d) for d in fibonacci_sphere(50)))
    assert fifty.trials <= 100, fifty.trials


ENGINES = [e for e in ("pybullet", "mujoco", "sapien") if is_installed(e)]
#: (engine, object, gripper) cases with fifty directions on pads
CASES = [(e, source, gripper) for e in ENGINES
         for source, gripper in (("builtin:cylinder", "three_finger"), ("builtin:banana", "two_finger"))]


@pytest.mark.engine
@pytest.mark.parametrize(("engine", "source", "gripper"), CASES)
def test_fifty_directions_on_pads_in_at_most_100_trials(engine, source, gripper):
    """The plain per-direction search took 91-106 trials on the cylinder; the guided one, the same value
    where the engine's slip is monotone, in at most 100."""
    obj = load_object(source)
    with get_backend(engine) as b:
        b.setup(obj, default_grasp(obj, gripper), ContactModel(), "pad")
        r = maxed.max_external_disturbance(b, "fast")
    assert r.status == "ok" and r.extra["algorithm"] == "guided"
    assert r.trials <= 100, r.trials
