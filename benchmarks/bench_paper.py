"""Benchmark: the Origin MinGF, MaxLM and MaxED of the suite grasps against the method's published tables.

For each candidate contact geometry under the `paper` friction (point tips, the parametric pads, the robotiq
hand) and each engine, every selected suite grasp is measured once (fast mode) and cached, one JSON line per
measurement, in `--cache`: an interrupted run resumes where it stopped. `--report DIR` then writes the
comparison (advgrasp_xsim.reports.paper: per object the ratio ours / paper, the median |log ratio|,
Spearman's rho, every candidate's residuals, a scatter figure). Run from the repository root, e.g.

    nice -n 10 python benchmarks/bench_paper.py --engines pybullet --metrics maxlm,mingf \\
        --candidates point,pad,robotiq --ranks 1 --cache out/bench_paper.jsonl
    python benchmarks/bench_paper.py --cache out/bench_paper.jsonl --no-run --report reports/paper
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advgrasp_xsim.objects import load_object
from advgrasp_xsim.profiles import PROFILES, Profile, with_overrides
from advgrasp_xsim.protocols.jobs import run_job
from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction
from advgrasp_xsim.suite.model import FAMILY_GRIPPER, load_suite

#: The candidate contact geometries of the `paper` profile: (fingertip, gripper model).
CANDIDATES: dict[str, tuple[str, str]] = {"point": ("point", "parametric"), "pad": ("pad", "parametric"),
                                          "robotiq": ("pad", "robotiq")}


def candidate_profile(candidate: str, base: str = "paper") -> Profile:
    """The `base` profile with the candidate's contact geometry; a profile's own name (`exact`) is that
    profile as it stands, the reference the candidates are compared with."""
    if candidate in PROFILES:
        return PROFILES[candidate]
    tip, hand = CANDIDATES[candidate]
    return with_overrides(PROFILES[base], fingertip=tip, gripper_model=hand)


def cache_key(row: dict) -> str:
    return json.dumps([row["engine"], row["candidate"], row["profile_sha"], row["object"], row["family"],
                       row["rank"], row["metric"]])


def load_cache(path: Path) -> dict[str, dict]:
    rows: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                rows[cache_key(r)] = r
    return rows


def measure_one(engine: str, candidate: str, name: str, obj, sg, metric: str) -> dict:
    prof = candidate_profile(candidate)
    cm = prof.contact_model()
    opts = MetricOptions()
    analytic = analytic_prediction(obj, sg.grasp, cm, metric, opts)  # type: ignore[arg-type]
    t0 = time.process_time()
    out = run_job(engine, metric, "fast", obj, sg.grasp, cm, prof.fingertip, opts,
                  analytic if metric != "maxed" else None, 0, None, prof.gripper_model)
    res = out.get("result", {})
    return {"engine": engine, "candidate": candidate, "profile": prof.label, "profile_sha": prof.sha,
            "object": name, "family": sg.family, "rank": sg.rank, "gripper": FAMILY_GRIPPER[sg.family],
            "metric": metric, "value": res.get("value"), "bound": res.get("bound"),
            "bound_value": res.get("bound_value"), "status": res.get("status", "error"),
            "error": out.get("error"), "reasons": res.get("invalid_reasons", [])[:2], "trials": res.get("trials"),
            "cpu_s": round(time.process_time() - t0, 2),
            "analytic": analytic}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="suites/advgrasp20.json")
    ap.add_argument("--objects-dir", default=None)
    ap.add_argument("--objects", default="", help="comma-separated object names (default: all)")
    ap.add_argument("--engines", default="pybullet")
    ap.add_argument("--candidates", default="point,pad,robotiq",
                    help=f"comma-separated: {', '.join(CANDIDATES)} (the paper friction), or a profile's name")
    ap.add_argument("--metrics", default="maxlm,mingf")
    ap.add_argument("--families", default="dexnet,graspnet")
    ap.add_argument("--ranks", default="1", help="comma-separated ranks, measured rank by rank")
    ap.add_argument("--cache", default="out/bench_paper.jsonl")
    ap.add_argument("--also-read", default="", help="comma-separated further caches to include in the summary")
    ap.add_argument("--no-run", action="store_true", help="only summarise / report the cache")
    ap.add_argument("--report", default=None, help="write the comparison (REPORT.md, index.html, CSV, figure)")
    a = ap.parse_args()

    cache_path = Path(a.cache)
    cache_path.parent.mkdir(parents=True, exist_ok=True)
    rows = load_cache(cache_path)
    if not a.no_run:
        suite = load_suite(a.suite)
        odir = Path(a.objects_dir) if a.objects_dir else None  # None: $ADVGRASP_OBJECTS
        names = [x for x in a.objects.split(",") if x] or [o.name for o in suite.objects]
        loaded = {}
        for rank in [int(x) for x in a.ranks.split(",")]:
            for engine in a.engines.split(","):
                for candidate in a.candidates.split(","):
                    for metric in a.metrics.split(","):
                        for name in names:
                            so = suite.object(name)
                            for fam in a.families.split(","):
                                sgs = [g for g in so.family_grasps(fam) if g.rank == rank]
                                for sg in sgs:
                                    prof = candidate_profile(candidate)
                                    probe = {"engine": engine, "candidate": candidate, "profile_sha": prof.sha,
                                             "object": name, "family": fam, "rank": rank, "metric": metric}
                                    if cache_key(probe) in rows:
                                        continue
                                    if name not in loaded:
                                        loaded[name] = load_object(so.source, odir)
                                    row = measure_one(engine, candidate, name, loaded[name], sg, metric)
                                    rows[cache_key(row)] = row
                                    with cache_path.open("a") as f:
                                        f.write(json.dumps(row) + "\n")
                                    print(f"{engine} {candidate} {metric} {name} {fam}#{rank}: "
                                          f"{row['bound'] or ''}{row['value']} {row['status']} "
                                          f"({row['cpu_s']} CPU s)", flush=True)
    from advgrasp_xsim.reports.paper import best_candidate, build_comparison, target_notes, write_report

    for extra in [x for x in a.also_read.split(",") if x]:
        rows.update(load_cache(Path(extra)))
    comp = build_comparison(list(rows.values()))
    print(comp.text())
    chosen = best_candidate(comp, among=tuple(CANDIDATES)) or "point"
    notes = [f"Best candidate by PyBullet's two-finger residuals (mean of MaxLM's and MinGF's median |log ratio|): "
             f"`{chosen}`; the `paper` profile uses `{PROFILES['paper'].fingertip}` tips on the "
             f"{PROFILES['paper'].gripper_model} hand.", "", *target_notes(comp, chosen)]
    print("\n".join(notes))
    if a.report:
        write_report(comp, Path(a.report), " ".join(["python", "benchmarks/bench_paper.py", *sys.argv[1:]]),
                     chosen, notes)


if __name__ == "__main__":
    main()
