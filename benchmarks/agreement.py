"""Agreement figures: the property generators of advgrasp_xsim.testing run directly (no pytest), per engine.

For every property the same hypothesis strategy as the test draws cases from `--seed`; each case runs in every
engine (the same cases in all engines), until the property has its number of applicable examples (the test's
share of the profile's max_examples, or `--examples`). Nothing stops at a failure: every example is counted.

Figures per engine: examples; lift agreement (worst and mean relative error, share within tolerance) on the
centred population the test uses and on any CoM (the literal population of the target); order agreement rates
(MinGF; LC vs MaxLM); closure agreement counts (clear closure held at the analytic bound; GS = 0 failing to
hold, by construction and by LC); attack agreement (examples, holds, largest MinGF drop).

Run:  python benchmarks/agreement.py --profile thorough --json > agreement.json
      python benchmarks/agreement.py --profile ci --engines pybullet --examples 5
Progress goes to stderr; `--records FILE` also writes every example's record as JSON lines.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any
from collections.abc import Callable

_REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(_REPO), str(_REPO / "tests")]  # this checkout, never an installed copy

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

from advgrasp_xsim.backends.registry import available_engines, get_backend, is_installed  # noqa: E402
from advgrasp_xsim.testing import checks, strategies  # noqa: E402
from agreement.engines import EXPECTED_ENGINES, examples  # noqa: E402

PROFILES = {"ci": 25, "thorough": 300}  # max_examples of the two profiles in tests/conftest.py


def draw(strategy, n: int, seed_value: int) -> list[Any]:
    """Up to n values of a strategy, reproducibly from a seed (hypothesis' generate phase only)."""
    out: list[Any] = []

    @seed(seed_value)
    @settings(max_examples=n, phases=[Phase.generate], database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def collect(value):
        out.append(value)

    collect()
    return out


def run_property(name: str, pool: list[Any], check: Callable[[str, Any], checks.Record], engines: list[str], n: int,
                 log, pre: Callable[[Any], bool] | None = None) -> list[checks.Record]:
    """Take drawn cases until `n` are applicable; each applicable case runs in every engine."""
    records: list[checks.Record] = []
    applicable = 0
    seen: set[Any] = set()
    for case in pool:
        if applicable >= n:
            break
        if case in seen:  # the generate phase can repeat a value; count each case once
            continue
        seen.add(case)
        if pre is not None and not pre(case):
            continue
        first = check(engines[0], case)
        if first.ok is None:
            continue
        applicable += 1
        recs = [first] + [check(e, case) for e in engines[1:]]
        for r in recs:
            r.numbers["example"] = applicable
            records.append(r)
            log(f"{name} {applicable}/{n} {r.engine}: {'ok' if r.ok else ('n/a' if r.ok is None else 'FAIL')} "
                f"({r.wall_s:.1f} s) {r.why[:140]}")
    return records


def _worst(values: list[float]) -> float | None:
    return max(values, key=abs) if values else None


def summarise(records: list[checks.Record], engines: list[str]) -> dict[str, Any]:
    by: dict[tuple[str, str], list[checks.Record]] = defaultdict(list)
    for r in records:
        by[(r.prop, r.engine)].append(r)
    out: dict[str, Any] = {}
    for e in engines:
        s: dict[str, Any] = {}
        rs = [r for r in by[("lift", e)] if r.ok is not None]
        errs = [r.numbers["relative_error"] for r in rs if "relative_error" in r.numbers]
        s["lift"] = {"examples": len(rs), "within_tolerance": sum(bool(r.ok) for r in rs),
                     "no_value": len(rs) - len(errs), "worst_relative_error": _worst(errs),
                     "mean_abs_relative_error": (sum(abs(x) for x in errs) / len(errs)) if errs else None,
                     "below_analytic": sum(x < 0 for x in errs)}
        rs = [r for r in by[("lift-bounds", e)] if r.ok is not None]
        errs = [r.numbers["relative_error"] for r in rs if "relative_error" in r.numbers]
        s["lift-any-com"] = {"examples": len(rs), "within_tolerance": sum(bool(r.numbers.get("within_tolerance"))
                                                                         for r in rs),
                             "within_bounds": sum(bool(r.ok) for r in rs), "no_value": len(rs) - len(errs),
                             "worst_relative_error": _worst(errs),
                             "mean_abs_relative_error": (sum(abs(x) for x in errs) / len(errs)) if errs else None,
                             "below_analytic": sum(x < 0 for x in errs)}
        rs = [r for r in by[("order", e)] if r.ok is not None]
        m = [r.numbers["mingf_order_ok"] for r in rs]
        lm = [r.numbers["maxlm_order_ok"] for r in rs if r.numbers.get("maxlm_order_ok") is not None]
        s["order"] = {"pairs": len(rs), "mingf_agree": sum(m), "mingf_rate": (sum(m) / len(m)) if m else None,
                      "maxlm_pairs": len(lm), "lc_maxlm_agree": sum(lm),
                      "lc_maxlm_rate": (sum(lm) / len(lm)) if lm else None}
        clear = [r for r in by[("closure", e)] if r.ok is not None and r.numbers["gs"] > 0]
        none = [r for r in by[("no-closure", e)] if r.ok is not None]
        groups: dict[str, dict[str, int]] = defaultdict(lambda: {"examples": 0, "agree": 0, "invalid": 0})
        for r in none:
            key = f"{r.numbers['kind']}, LC {'= 0' if r.numbers['lc'] == 0 else '> 0'}"
            if "swing_to_rest_deg" in r.numbers and r.numbers["lc"] == 0:
                key += ", swing to rest " + ("> 20 deg (tested)" if r.numbers["swing_to_rest_deg"] > 20
                                             else "<= 20 deg")
            groups[key]["examples"] += 1
            groups[key]["agree"] += bool(r.ok)
            groups[key]["invalid"] += r.numbers.get("hold") == "invalid" or "invalid" in r.numbers
        s["closure"] = {"clear_closure": len(clear), "clear_closure_held_bound": sum(bool(r.ok) for r in clear),
                        "no_closure": dict(groups)}
        rs = [r for r in by[("attack", e)] if r.ok is not None]
        drops = [r.numbers["change_n"] for r in rs if "change_n" in r.numbers]
        s["attack"] = {"examples": len(rs), "agree": sum(bool(r.ok) for r in rs),
                       "largest_mingf_drop_n": -min(drops) if drops and min(drops) < 0 else 0.0,
                       "adversarial_not_held_at_50n": sum(r.numbers.get("status_after") == "not_held_at_start"
                                                          for r in rs)}
        out[e] = s
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", choices=sorted(PROFILES), default="ci")
    ap.add_argument("--examples", type=int, default=None, help="examples per property (default: the profile's share)")
    ap.add_argument("--engines", default=None, help="comma-separated (default: every installed registered engine)")
    ap.add_argument("--properties", default="lift,lift-any-com,order,closure,no-closure,attack")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    ap.add_argument("--records", type=Path, default=None, help="write every record as JSON lines here")
    args = ap.parse_args()

    names = args.engines.split(",") if args.engines else sorted(set(EXPECTED_ENGINES) | set(available_engines()))
    engines = [e for e in names if e]
    missing = [e for e in engines if e not in available_engines() or not is_installed(e)]
    engines = [e for e in engines if e not in missing]
    if not engines:
        sys.exit("error: no engine to run (none registered and installed among those asked for)")
    props = args.properties.split(",")
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def n_for(prop: str) -> int:
        return args.examples if args.examples is not None else examples(prop, PROFILES[args.profile])

    def no_closure(engine, case):
        r = checks.closure_agreement(engine, case)
        r.prop = "no-closure"
        r.numbers["kind"] = case.label.split(",")[0]
        r.numbers["lc"] = checks.lift_capability_of(case)
        if case.gamma_m == 0.0:
            r.numbers["swing_to_rest_deg"] = checks.swing_to_rest_deg(case)
        return r

    plan = {
        "lift": (strategies.cases(centred=True), checks.lift_agreement, None, "lift"),
        "lift-any-com": (strategies.cases(), checks.lift_bounds, None, "lift-bounds"),
        "order": (strategies.grasp_pairs(), lambda e, p: checks.order_agreement(e, *p), None, "order"),
        "closure": (strategies.cases(), checks.closure_agreement, None, "closure"),
        "no-closure": (strategies.no_closure_cases(), no_closure, None, "no-closure"),
        "attack": (strategies.attack_cases(), checks.attack_agreement, None, "attack"),
    }
    records: list[checks.Record] = []
    timings: dict[str, float] = {}
    for prop in props:
        if prop not in plan:
            sys.exit(f"error: unknown property {prop!r}; choose from {', '.join(plan)}")
    # Every pool is drawn before any case runs (agreement.engines imported every backend already): hypothesis
    # draws from constants of the loaded modules, so the cases depend only on the seed, not on the engines run.
    pools = {prop: draw(plan[prop][0], 20 * n_for(plan[prop][3]), args.seed) for prop in props}
    for prop in props:
        _, fn, pre, share = plan[prop]
        t = time.perf_counter()
        recs = run_property(prop, pools[prop], fn, engines, n_for(share), log, pre)
        records += recs
        timings[prop] = time.perf_counter() - t
    summary = {
        "command": "python benchmarks/agreement.py " + " ".join(sys.argv[1:]),
        "profile": args.profile, "seed": args.seed, "engines": engines, "not_run": missing,
        "engine_versions": {e: get_backend(e).version for e in engines},
        "machine": {"python": platform.python_version(), "cpu_count": __import__("os").cpu_count(),
                    "platform": platform.platform()},
        "wall_seconds": time.perf_counter() - t0, "property_seconds": timings,
        "figures": summarise(records, engines),
        "failures": [{"prop": r.prop, "engine": r.engine, "why": r.why, "case": r.case,
                      "numbers": {k: v for k, v in r.numbers.items() if _jsonable(v)}}
                     for r in records if r.ok is False],
    }
    if args.records is not None:
        with args.records.open("w") as fh:
            for r in records:
                fh.write(json.dumps({"prop": r.prop, "engine": r.engine, "ok": r.ok, "why": r.why, "case": r.case,
                                     "wall_s": r.wall_s,
                                     "numbers": {k: v for k, v in r.numbers.items() if _jsonable(v)}}) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2, default=_default))
    else:
        print(json.dumps(summary["figures"], indent=2, default=_default))


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v, default=_default)
        return True
    except (TypeError, ValueError):
        return False


def _default(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if hasattr(v, "tolist"):
        return v.tolist()
    raise TypeError(type(v))


if __name__ == "__main__":
    main()
