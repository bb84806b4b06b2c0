"""Regression baselines for `check`: every case's verdicts and numbers, and what drifted since.

A baseline (JSON, BASELINE_VERSION) holds the run's settings (contact model, engines and their versions,
properties, seed, toolkit version) and one entry per record, keyed by property, engine and case id. Comparing a
run with it reports, per key present in both:

- a changed verdict (pass, fail, explained, n/a): drift;
- a simulated number (a key containing "simulated", an engine's MinGF in the cross-engine record, or "median_n")
  that moved by more than max(DRIFT_ABS_N, DRIFT_REL x the baseline value) for forces (N; one MinGF step) or
  max(DRIFT_ABS_KG, DRIFT_REL x value) for masses (kg; one MaxLM step): drift;
- an analytic number (a key starting with "analytic", "lc_", "gs", "moment_free_n", "coupled") that moved by more
  than ANALYTIC_REL_TOL relative (they are deterministic: a change means the model or a setting changed): drift.

Changed settings (for example mu) and engine versions are listed with the drift, and records present in only one
of the two runs are listed without failing the comparison (a run with fewer `--examples`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from advgrasp_xsim import jsonout
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import atomic_file
from advgrasp_xsim.testing.run import Checked

BASELINE_VERSION = 1
DRIFT_ABS_N = 0.2
DRIFT_ABS_KG = 0.1
DRIFT_REL = 0.02
ANALYTIC_REL_TOL = 1e-6


def strict(v: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars and tuples become plain values."""
    if isinstance(v, dict):
        return {str(k): strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [strict(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


def key_of(c: Checked) -> str:
    return f"{c.record.prop}|{c.record.engine}|{c.case_id}"


def entries(results: list[Checked]) -> dict[str, dict[str, Any]]:
    return {key_of(c): {"verdict": c.record.verdict, "why": c.record.why, "explained_by": list(c.record.explained_by),
                        "numbers": strict(c.record.numbers)} for c in results}


def save(path: Path, results: list[Checked], settings: dict[str, Any]) -> None:
    data = {"version": BASELINE_VERSION, "settings": strict(settings), "records": entries(results)}
    with atomic_file(path, "--save-baseline") as tmp:  # all or nothing: a failed run leaves no half baseline
        tmp.write_text(jsonout.dumps(data, indent=1) + "\n")


def load(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise UserError(f"baseline file not found: {path}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise UserError(f"{path} is not a baseline JSON file") from None
    if not isinstance(data, dict) or data.get("version") != BASELINE_VERSION or "records" not in data:
        raise UserError(f"{path}: not a check baseline of version {BASELINE_VERSION}")
    return data


def _kind(key: str, engines: list[str]) -> str | None:
    if key.startswith(("analytic", "lc_", "coupled")) or key in ("gs", "moment_free_n"):
        return "analytic"
    if "simulated" in key or key == "median_n" or key in {f"{e}_n" for e in engines}:
        return "mass" if key.endswith("_kg") else "force"
    return None


def tolerance(kind: str, before: float) -> float:
    """Allowed |after - before| for a number of this kind."""
    if kind == "analytic":
        return ANALYTIC_REL_TOL * max(abs(before), 1e-12)
    floor = DRIFT_ABS_KG if kind == "mass" else DRIFT_ABS_N
    return max(floor, DRIFT_REL * abs(before))


def compare(base: dict[str, Any], results: list[Checked], settings: dict[str, Any]) -> dict[str, Any]:
    """The drift report: changed settings, drifted records (beyond tolerance), and records in only one run."""
    now = entries(results)
    old = base["records"]
    engines = list(settings.get("engines", [])) + list(base.get("settings", {}).get("engines", []))
    settings_changed = {k: {"baseline": base.get("settings", {}).get(k), "now": v}
                        for k, v in strict(settings).items()
                        if k != "command" and base.get("settings", {}).get(k) != v}
    drift = []
    for key in sorted(set(old) & set(now)):
        a, b = old[key], now[key]
        prop, engine, case_id = key.split("|", 2)
        changes = []
        if a["verdict"] != b["verdict"]:
            changes.append({"what": "verdict", "baseline": a["verdict"], "now": b["verdict"]})
        for name, va in a["numbers"].items():
            kind = _kind(name, engines)
            vb = b["numbers"].get(name)
            if kind is None or isinstance(va, bool) or isinstance(vb, bool):
                continue
            if not isinstance(va, (int, float)) or not isinstance(vb, (int, float)):
                if va != vb:
                    changes.append({"what": name, "baseline": va, "now": vb})
                continue
            tol = tolerance(kind, float(va))
            if abs(vb - va) > tol:
                changes.append({"what": name, "baseline": va, "now": vb, "change": vb - va, "tolerance": tol})
        if changes:
            drift.append({"property": prop, "engine": engine, "case": case_id, "changes": changes})
    return {"settings_changed": settings_changed, "drifted": drift,
            "only_in_baseline": sorted(set(old) - set(now)), "only_in_this_run": sorted(set(now) - set(old)),
            "beyond_tolerance": bool(drift)}
