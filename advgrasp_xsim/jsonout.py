"""Strict JSON output (RFC 8259): no NaN or Infinity anywhere, ever.

A non-finite float becomes null, and the document says where and what it was in a top-level
`"non_finite"` status field ({"path.to.value": "nan" | "inf" | "-inf"}), so a reader can tell a missing
value from a computation that overflowed. numpy scalars and arrays are converted; `json.dumps` runs with
`allow_nan=False` so a value that slipped through is a bug, not silently invalid output.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

STATUS_KEY = "non_finite"


def _clean(value: Any, path: str, found: dict[str, str]) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isfinite(v):
            return v
        found[path or "$"] = "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _clean(v, f"{path}.{k}" if path else str(k), found) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v, f"{path}[{i}]", found) for i, v in enumerate(value)]
    if hasattr(value, "model_dump"):
        return _clean(value.model_dump(mode="python"), path, found)
    return str(value)


def strict(data: Any) -> Any:
    """`data` with every non-finite float replaced by null and a `non_finite` status field (dicts only)."""
    found: dict[str, str] = {}
    clean = _clean(data, "", found)
    if found:
        if isinstance(clean, dict):
            clean = {**clean, STATUS_KEY: found}
        else:
            clean = {"value": clean, STATUS_KEY: found}
    return clean


def dumps(data: Any, indent: int | None = 2) -> str:
    """Strict JSON text of `data`."""
    return json.dumps(strict(data), indent=indent, allow_nan=False)
