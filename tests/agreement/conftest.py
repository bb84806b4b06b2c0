"""Pin the constants hypothesis mixes into the agreement properties' derandomised examples.

Hypothesis draws integers (|k| >= 100) from constants it finds in every loaded local module (its "local
constants" pool), so the examples of these derandomised properties changed whenever any module of the package
gained or lost such a literal (a camera resolution, a default count), and even with which other test files were
collected. The properties' premises and tolerances were measured on a fixed sample (docs/AGREEMENT.md), so the
sample must follow from the properties' own code only. The pool is pinned here to the integers it held when that
sample was measured; the strategies draw only integers (grids), so that is the whole pool they can see.
If hypothesis' internals move, the pin is skipped and the examples may change: the properties still run.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

#: The integers in hypothesis' local-constants pool within the strategies' ranges when the agreement sample of
#: docs/AGREEMENT.md was measured.
PINNED_INTEGERS = (-600, 100, 255, 600)


@pytest.fixture(autouse=True)
def _pinned_local_constants(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    try:
        from hypothesis.internal.conjecture import providers
        from hypothesis.internal.floats import float_to_int
        from sortedcontainers import SortedSet
    except ImportError:  # pragma: no cover - another hypothesis layout: run unpinned
        yield
        return
    if not hasattr(providers, "_get_local_constants") or not hasattr(providers, "CONSTANTS_CACHE"):
        yield  # pragma: no cover
        return
    pinned = providers.Constants(integers=SortedSet(PINNED_INTEGERS), floats=SortedSet(key=float_to_int),
                                 bytes=SortedSet(), strings=SortedSet())
    monkeypatch.setattr(providers, "_get_local_constants", lambda: pinned)
    providers.CONSTANTS_CACHE.cache.clear()  # permitted-value tuples computed from another pool
    yield
    providers.CONSTANTS_CACHE.cache.clear()
