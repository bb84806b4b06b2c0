"""The cross-engine property: on the same case, the engines' simulated MinGF (or their hold verdict at MinGF's
50 N start) agree within a stated tolerance, or the difference is a documented engine deviation.

Tolerance: max(ENGINE_ABS_TOL_N, ENGINE_REL_TOL x the engines' median MinGF), on the spread (largest minus
smallest). Why these numbers (docs/TESTING.md, measured with `benchmarks/agreement.py --properties
lift,lift-any-com --examples 30 --seed 3`, three engines): on 30 centred grasps the largest spread was 1.0 N at
27 N (3.7 %), 0.4 N at 7.4 N and otherwise at most one 0.2 N MinGF step; on 30 any-CoM grasps PyBullet and
SAPIEN never differed by more than 0.6 N (2.3 %) and all five spreads beyond the tolerance were MuJoCo above
the others (its coupled friction cone). MinGF's 0.2 N grid alone lets two answers differ by one step; 0.6 N is
three. An engine outside the band is explained when an engine-specific deviation (explain.py) accounts for its
value; the record is then "explained", not passed. An engine whose run went bad (invalid) is left out and named.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

from advgrasp_xsim.protocols import mingf
from advgrasp_xsim.protocols.tolerances import lift_gravity
from advgrasp_xsim.testing.cases import AnyCase
from advgrasp_xsim.testing.checks import Record, _backend, _describe, _measurable, _mingf, _value, analytic_min_force
from advgrasp_xsim.testing.explain import explaining

ENGINE_REL_TOL = 0.05
ENGINE_ABS_TOL_N = 0.6


def engines_tolerance_n(median_n: float) -> float:
    """Allowed spread (N) of the engines' MinGF around a median of `median_n` N."""
    return max(ENGINE_ABS_TOL_N, ENGINE_REL_TOL * median_n)


def simulated_mingf(engine: str, case: AnyCase, lift_record: Record | None = None) -> tuple[float | None, str, str]:
    """(MinGF in N or None, status, how it reads) in one engine; reuses a lift record's measurement if given."""
    if lift_record is not None and "status" in lift_record.numbers:
        v = lift_record.numbers.get("simulated_n")
        return v, lift_record.numbers["status"], lift_record.why
    obj = case.object()
    b = _backend(engine, obj, case.grasp, case.contact_model)
    try:
        f = analytic_min_force(obj, case.grasp, case.contact_model, obj.mass, lift_gravity(b.config))
        res = _mingf(b, obj.mass, f if _measurable(f) else None)
    finally:
        b.close()
    return _value(res), res.status, _describe(res)


def engines_agreement(engines: list[str], case: AnyCase, lift_records: dict[str, Record] | None = None) -> Record:
    """The engines' MinGF on `case` agree within `engines_tolerance_n`, or a documented deviation explains the
    engines outside the band. Not held at 50 N counts as MinGF above 50 N. Needs two engines with a valid run."""
    t0 = time.perf_counter()
    label = ",".join(engines)
    values: dict[str, float] = {}
    above: list[str] = []  # not held at MinGF's start
    invalid: dict[str, str] = {}
    for e in engines:
        v, status, how = simulated_mingf(e, case, (lift_records or {}).get(e))
        if status == "not_held_at_start":
            above.append(e)
        elif v is None:
            invalid[e] = how
        else:
            values[e] = float(v)
    nums: dict[str, Any] = {f"{e}_n": values.get(e) for e in engines}
    nums.update({f"{e}_status": "not held at 50 N" for e in above})
    nums.update({f"{e}_status": "invalid" for e in invalid})
    if len(values) + len(above) < 2:
        why = "fewer than two engines with a valid run" + (f" (invalid: {', '.join(invalid)})" if invalid else "")
        return Record("engines", label, case.describe(), None, nums, why, time.perf_counter() - t0)
    if not values:
        return Record("engines", label, case.describe(), True, nums,
                      f"no engine holds it at {mingf.START_N:g} N ({', '.join(above)})", time.perf_counter() - t0)
    # not held at the start: its MinGF is above START_N; compare with START_N (the most favourable value)
    eff = {**values, **{e: mingf.START_N for e in above}}
    med = statistics.median(eff.values())
    tol = engines_tolerance_n(med)
    lo, hi = min(eff.values()), max(eff.values())
    nums.update(median_n=med, spread_n=hi - lo, tolerance_n=tol)
    shown = ", ".join(f"{e} {eff[e]:g} N" if e not in above else f"{e} not held at {mingf.START_N:g} N" for e in eff)
    left_out = f"; left out (invalid): {', '.join(invalid)}" if invalid else ""
    if hi - lo <= tol + 1e-9:  # values on the 0.2 N grid: no float noise at the bound
        return Record("engines", label, case.describe(), True, nums,
                      f"MinGF {shown}: spread {hi - lo:.3g} N within {tol:.3g} N{left_out}", time.perf_counter() - t0)
    # which engines lie outside the band around the median, and does an engine-specific deviation explain each?
    outliers = [e for e in eff if abs(eff[e] - med) > tol / 2] or list(eff)
    if len(eff) == 2:
        outliers = list(eff)
    explanations: dict[str, tuple[str, ...]] = {
        e: explaining(e, case, eff[e], statistics.median(v for k, v in eff.items() if k != e)) for e in outliers}
    nums["outside"] = outliers
    rec = Record("engines", label, case.describe(), False, nums,
                 f"MinGF {shown}: spread {hi - lo:.3g} N beyond {tol:.3g} N{left_out}", time.perf_counter() - t0)
    explained = {e: k for e, k in explanations.items() if k}
    # two engines: one explained engine accounts for the pair; more: every outlier must be explained
    if (len(eff) == 2 and explained) or (len(eff) > 2 and len(explained) == len(outliers)):
        rec.explained_by = tuple(dict.fromkeys(k for ks in explained.values() for k in ks))
        rec.why += "; " + "; ".join(f"{e}: {', '.join(k)}" for e, k in explained.items())
    return rec
