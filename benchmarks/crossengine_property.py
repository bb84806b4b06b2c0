"""Cross-engine property figures: the engines' MinGF on the agreement generators' cases, with the verdicts of
advgrasp_xsim.testing.crossengine (pass / explained / fail / n/a) and the spreads that justify its tolerance.

Draws the same pools as benchmarks/agreement.py (same strategies, same seed) and takes the first `--examples`
cases on which the lift property applies in the first engine. Progress on stderr.

Run:  python benchmarks/crossengine_property.py --examples 30 --seed 3 --json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(_REPO)]

from advgrasp_xsim.testing import checks, strategies  # noqa: E402
from advgrasp_xsim.testing.crossengine import engines_agreement  # noqa: E402
from advgrasp_xsim.testing.engines import import_installed_backends, parse_engines  # noqa: E402
from advgrasp_xsim.testing.explain import explain_lift  # noqa: E402


def _draw():
    """benchmarks/agreement.py's `draw` (the same pools from the same seed)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("agreement_benchmark", _REPO / "benchmarks" / "agreement.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.draw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--examples", type=int, default=30)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--engines", default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    import_installed_backends()
    engines = parse_engines(args.engines)
    t0 = time.perf_counter()
    out = {}
    for name, strat in (("centred", strategies.cases(centred=True)), ("any CoM", strategies.cases())):
        pool = _draw()(strat, 20 * args.examples, args.seed)
        verdicts: dict[str, int] = {}
        spreads, pair_spreads = [], {}
        rows = []
        seen = set()
        for case in pool:
            if len(rows) >= args.examples:
                break
            if case in seen:
                continue
            seen.add(case)
            lift = {e: explain_lift(checks.lift_agreement(e, case), case) for e in engines}
            if lift[engines[0]].ok is None:
                continue
            rec = engines_agreement(engines, case, lift)
            verdicts[rec.verdict] = verdicts.get(rec.verdict, 0) + 1
            vals = {e: r.numbers.get("simulated_n") for e, r in lift.items()}
            if all(v is not None for v in vals.values()):
                med = statistics.median(vals.values())
                spreads.append((max(vals.values()) - min(vals.values()), med))
                for i, a in enumerate(engines):
                    for b in engines[i + 1:]:
                        pair_spreads.setdefault(f"{a}-{b}", []).append(abs(vals[a] - vals[b]))
            rows.append({"verdict": rec.verdict, "why": rec.why, "explained_by": list(rec.explained_by),
                         "values": vals})
            print(f"[{time.perf_counter() - t0:6.1f} s] {name} {len(rows)}: {rec.verdict}: {rec.why[:150]}",
                  file=sys.stderr, flush=True)
        out[name] = {
            "cases": len(rows), "verdicts": verdicts,
            "largest_spread_n": max((s for s, _ in spreads), default=None),
            "largest_relative_spread": max((s / m for s, m in spreads if m > 0), default=None),
            "largest_pair_difference_n": {k: max(v) for k, v in pair_spreads.items()},
            "not_passed": [r for r in rows if r["verdict"] != "pass"],
        }
    summary = {"command": "python benchmarks/crossengine_property.py " + " ".join(sys.argv[1:]),
               "engines": engines, "wall_seconds": time.perf_counter() - t0, "figures": out}
    print(json.dumps(summary, indent=2) if args.json else json.dumps(
        {k: {kk: vv for kk, vv in v.items() if kk != "not_passed"} for k, v in out.items()}, indent=2))


if __name__ == "__main__":
    main()
