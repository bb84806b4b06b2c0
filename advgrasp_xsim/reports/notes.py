"""Plain-language notes where a simulated result and the analytic model disagree about holding at all, so a
missing analytic value is explained instead of shown as a bare '-'."""

from __future__ import annotations

from typing import Any

NAMES = {"mingf": "MinGF", "maxlm": "MaxLM", "maxed": "MaxED"}


def analytic_disagreement(engine: str, metric: str, analytic: float | None,
                          result: dict[str, Any] | None) -> str | None:
    """A note when the engine held the object but the analytic model says the grasp cannot, or the reverse."""
    if result is None:
        return None
    held = result.get("status") in ("ok", "capped")
    name = NAMES.get(metric, metric)
    if analytic is None and held:
        return (f"{engine}: the grasp held in simulation ({result.get('display', name)}) although the analytic model "
                f"finds no contact forces that hold the object (no {name} prediction): the simulated fingers' friction "
                "and geometry resist more than the point-contact model, whose force closure is sufficient, not "
                "necessary, for a lift")
    if analytic is not None and result.get("status") == "not_held_at_start" and metric in ("mingf", "maxlm"):
        return (f"{engine}: not held in simulation at the search's start although the analytic model predicts "
                f"{name} {analytic:.3g}")
    return None
