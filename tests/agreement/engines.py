"""Which engines the agreement properties run in, and how many examples each property draws.

Every property is parametrised over the engines the issue names plus any other registered one; an engine that
is not registered yet (its backend is still on its branch) or not installed is skipped with that reason, so a
backend joins the suite by registering itself in `advgrasp_xsim/backends/registry.py`.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings

from advgrasp_xsim.backends.deviations import COUPLED_FRICTION
from advgrasp_xsim.backends.registry import ENGINES, available_engines, is_installed, not_installed_message
from advgrasp_xsim.testing.checks import COUPLING_MARGIN
from advgrasp_xsim.testing.engines import import_installed_backends

EXPECTED_ENGINES = ("pybullet", "mujoco", "sapien")

import_installed_backends()

#: COUPLED_FRICTION (advgrasp_xsim/backends/deviations.py): engines whose contact couples sliding and torsional
#: friction in one elliptic cone (docs/AGREEMENT.md, Finding 5): the lift properties run there only on cases where
#: that changes the analytic minimal force by at most COUPLING_MARGIN (checks.coupled_min_force);
#: tests/agreement/test_engine_deviations.py asserts the coupling itself, and fails, telling us to drop the engine
#: from the registry, when the engine stops coupling them.
__all__ = ["COUPLED_FRICTION", "COUPLING_MARGIN", "EXPECTED_ENGINES", "engine_params", "examples",
           "import_installed_backends", "property_settings"]


def engine_params(prop: str | None = None) -> list:
    """pytest params for every expected or registered engine (`prop` names the property, for the record)."""
    del prop
    out = []
    for name in sorted(set(EXPECTED_ENGINES) | set(available_engines())):
        marks = [pytest.mark.engine]
        if name not in ENGINES:
            marks.append(pytest.mark.skip(reason=f"engine {name!r} is not registered in backends/registry.py yet"))
        elif not is_installed(name):
            marks.append(pytest.mark.skip(reason=not_installed_message(name)))
        out.append(pytest.param(name, marks=marks, id=name))
    return out


#: Each property's share of the active profile's max_examples (ci 25, thorough 300), chosen so that a ci run of
#: every property in three engines stays within a few minutes on 2 cores (docs/AGREEMENT.md has the timing).
FRACTIONS = {"lift": 0.32, "lift-bounds": 0.2, "order": 0.12, "closure": 0.16, "no-closure": 0.16, "attack": 0.08}


def examples(prop: str, max_examples: int) -> int:
    """How many examples property `prop` draws under a profile with `max_examples`."""
    return max(1, round(max_examples * FRACTIONS[prop]))


def property_settings(prop: str) -> settings:
    """The active profile's settings with this property's share of its examples (`FRACTIONS`).

    Derandomised: the examples follow from the test's code, so every engine (and every CI run) checks the same
    examples and the attack property can share one attack per example across engines. Fresh examples come from
    `benchmarks/agreement.py --seed N`.
    """
    base = settings.default
    return settings(base, max_examples=examples(prop, base.max_examples), derandomize=True, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.differing_executors])
