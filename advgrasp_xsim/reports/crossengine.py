"""Formatting cross-engine protocol results: a table cell per result, the spread of the engines' values."""

from __future__ import annotations

from typing import Any


def short(res: dict[str, Any] | None, error: str | None) -> str:
    """A table cell: the value, a bound such as '> 50', 'invalid' or 'error'."""
    if error is not None:
        return "error"
    assert res is not None
    if res["status"] == "ok":
        return f"{res['value']:g}"
    if res["status"] == "invalid":
        return "invalid"
    return f"{res['bound']} {res['bound_value']:g}"


def spread(values: list[float]) -> tuple[float | None, float | None]:
    """max - min and (max - min) / mean of the engines' values (None with fewer than two values)."""
    if len(values) < 2:
        return None, None
    lo, hi = min(values), max(values)
    mean = sum(values) / len(values)
    return hi - lo, ((hi - lo) / mean if mean > 0 else None)
