"""Every hypothesis property of the analytic core, the agreement suite and the testing API, run N times with fresh
examples: seeds 1-10, 300 examples each by default (not CI; docs/AGREEMENT.md records the counts).

Each seed is one pytest process with `--hypothesis-seed=SEED`; a plugin (below) overrides every property's settings
to `--examples` examples, not derandomised and without the example database, so a run sees the seed's examples
only (the agreement properties' CI settings are derandomised shares of the profile: docs/AGREEMENT.md), and counts
per property the examples run, the examples rejected by `assume` and the outcome. The engine properties
(`tests/agreement/test_{lift,order,closure,attack}.py`) run simulations: `--engine-files` adds them.

    python benchmarks/properties.py --jobs 2 --json --out out/properties.json  # analytic core + generators
    python benchmarks/properties.py --engine-files --seeds 1 --examples 10     # the simulation properties too
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
import tempfile
import time
from pathlib import Path


REPO = Path(__file__).resolve().parents[1]
#: Files whose properties need no physics engine (seconds per hundred examples).
ANALYTIC_FILES = ("tests/test_metrics.py", "tests/test_metrics_gs_exact.py", "tests/agreement/test_strategies.py",
                  "tests/test_testing_api.py")
#: The agreement properties that run simulations in every engine (minutes per hundred examples).
ENGINE_FILES = ("tests/agreement/test_lift.py", "tests/agreement/test_order.py", "tests/agreement/test_closure.py",
                "tests/agreement/test_attack.py")


class PropertyPlugin:
    """Every hypothesis test: `examples` examples, fresh (seeded) examples, no database; counts its calls."""

    def __init__(self, examples: int, report: Path):
        self.examples, self.report = examples, report
        self.counts: dict[str, dict] = {}

    def pytest_collection_modifyitems(self, items):
        from hypothesis import settings
        from hypothesis.errors import UnsatisfiedAssumption

        for item in items:
            fn = getattr(item, "obj", None)
            if not getattr(fn, "is_hypothesis_test", False):
                continue
            if not getattr(fn, "_properties_plugin", False):
                parent = fn._hypothesis_internal_use_settings
                fn._hypothesis_internal_use_settings = settings(parent, max_examples=self.examples, derandomize=False,
                                                                database=None)
                fn._properties_plugin = True
            inner = fn.hypothesis.inner_test
            if getattr(inner, "_counted", None) is not None:
                inner = inner._counted
            fn.hypothesis.inner_test = self._counting(inner, UnsatisfiedAssumption)

    def _counting(self, inner, unsatisfied):
        plugin = self

        def counted(*args, **kwargs):
            rec = plugin.counts.setdefault(plugin.current, {"calls": 0, "rejected": 0})
            rec["calls"] += 1
            try:
                return inner(*args, **kwargs)
            except unsatisfied:
                rec["rejected"] += 1
                raise

        counted._counted = inner
        return counted

    def pytest_runtest_setup(self, item):
        self.current = item.nodeid

    def pytest_runtest_logreport(self, report):
        if report.when == "call" or (report.when == "setup" and report.skipped):
            rec = self.counts.setdefault(report.nodeid, {"calls": 0, "rejected": 0})
            rec["outcome"] = report.outcome
            rec["seconds"] = round(report.duration, 2)
            if report.failed:
                crash = getattr(report.longrepr, "reprcrash", None)
                rec["failure"] = (crash.message if crash is not None else str(report.longrepr))[:500]

    def pytest_sessionfinish(self, session):
        self.report.write_text(json.dumps({k: v for k, v in self.counts.items() if "outcome" in v}, indent=1))


def run_seed(seed: int, files: list[str], examples: int) -> dict:
    """One pytest process for this seed: {nodeid: {calls, rejected, outcome, seconds[, failure]}}."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        code = (f"import sys, pathlib; sys.path.insert(0, {str(Path(__file__).parent)!r}); import properties, pytest; "
                "sys.exit(pytest.main(sys.argv[1:], "
                f"plugins=[properties.PropertyPlugin({examples:d}, pathlib.Path({str(report)!r}))]))")
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        cmd = [sys.executable, "-c", code, "-q", "-p", "no:cacheprovider", f"--hypothesis-seed={seed}",
               *files]
        proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
        if not report.exists():
            raise SystemExit(f"seed {seed}: pytest did not run (exit {proc.returncode}): "
                             f"{(proc.stderr or proc.stdout).strip().splitlines()[-1:]}")
        return {k: v for k, v in json.loads(report.read_text()).items() if v["calls"] or v["outcome"] != "passed"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=str, default="1-10", help="seeds, e.g. 1-10 or 3,5")
    ap.add_argument("--examples", type=int, default=300)
    ap.add_argument("--engine-files", action="store_true", help="also the simulation properties (slow)")
    ap.add_argument("--files", nargs="*", help="these test files instead of the default set")
    ap.add_argument("--jobs", type=int, default=1, help="seeds run at once (one pytest process each)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--out", type=Path, help="write every seed's per-property record here (JSON)")
    args = ap.parse_args()
    if "-" in args.seeds:
        lo, hi = (int(x) for x in args.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(x) for x in args.seeds.split(",")]
    files = list(args.files or (ANALYTIC_FILES + (ENGINE_FILES if args.engine_files else ())))
    t0 = time.perf_counter()
    runs = {}

    def one(s: int) -> None:
        t = time.perf_counter()
        runs[s] = run_seed(s, files, args.examples)
        failed = [k for k, v in runs[s].items() if v["outcome"] == "failed"]
        print(f"seed {s}: {len(runs[s])} properties, {len(failed)} failed ({time.perf_counter() - t:.0f} s)"
              + "".join(f"\n  FAILED {k}: {runs[s][k].get('failure', '')}" for k in failed), file=sys.stderr,
              flush=True)
        if args.out:  # every finished seed at once, so that a stopped run keeps what it measured
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.with_suffix(".partial.json").write_text(json.dumps(dict(sorted(runs.items())), indent=1))

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        list(pool.map(one, seeds))
    runs = dict(sorted(runs.items()))
    summary: dict[str, dict] = {}
    for s, recs in runs.items():
        for k, v in recs.items():
            row = summary.setdefault(k, {"runs": 0, "passed": 0, "failed": 0, "skipped": 0, "calls": 0,
                                         "rejected": 0, "seconds": 0.0, "failed_seeds": []})
            row["runs"] += 1
            row["seconds"] = round(row["seconds"] + v.get("seconds", 0.0), 1)
            row[v["outcome"]] += 1
            row["calls"] += v["calls"]
            row["rejected"] += v["rejected"]
            if v["outcome"] == "failed":
                row["failed_seeds"].append(s)
    result = {"seeds": seeds, "examples": args.examples, "files": files,
              "wall_s": round(time.perf_counter() - t0, 1), "properties": summary}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"summary": result, "runs": runs}, indent=1))
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for k, row in summary.items():
            print(f"{k}: {row['passed']}/{row['runs']} runs passed, {row['calls']} examples, {row['seconds']:.0f} s "
                  f"({row['rejected']} rejected by assume)" + (f", FAILED seeds {row['failed_seeds']}"
                                                               if row["failed"] else ""))
    if any(row["failed"] for row in summary.values()):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
