"""The first screen: one figure per question with a one-sentence answer beside it.

Questions, in order: does the attack work in each engine (success per method and engine with Wilson
intervals; the headline); how much grip does each variant need (MinGF survival curves); do the engines agree
(Cohen's and Fleiss' kappa); does a learned classifier agree with physics; does the store reproduce the
method's tables. Every answer is read from the numbers the sections compute (transfer_stats, dnn_stats, the
paper tables); where the store lacks the data the answer says what is missing instead.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Any

from advgrasp_xsim.protocols.mingf import START_N
from advgrasp_xsim.reports.benchmark import figures
from advgrasp_xsim.reports.benchmark.confidence import change_sentence
from advgrasp_xsim.reports.benchmark.dnn import DnnStats
from advgrasp_xsim.reports.benchmark.document import Answer
from advgrasp_xsim.reports.benchmark.store_index import GRIPPERS, BenchmarkIndex
from advgrasp_xsim.reports.benchmark.tables import MEDIAN, PAPER_KEYS, TABLE_METRICS, median_cell, engine_cell
from advgrasp_xsim.reports.benchmark.transfer import TransferStats
from advgrasp_xsim.reports.benchmark.verdicts import ATTACK_DIRECTION, METRIC_LABELS, METRIC_UNITS

Q_SUCCESS = "Does the attack work in each engine?"
Q_SURVIVAL = "How much grip does each variant need?"
Q_AGREEMENT = "Do the engines agree?"
Q_DNN = "Does a learned classifier agree with physics?"
Q_PAPER = "Does the store reproduce the method's tables?"


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def success_answer(ts: TransferStats, figdir: Path) -> Answer:
    if not ts.groups:
        return Answer(Q_SUCCESS, "Not answered yet: no attack has both its original and its adversarial "
                                 "measurement in one engine.", None, "agreement", headline=True)
    methods = [m for m in ts.methods if any(g.method == m for g in ts.groups)]
    fig = figures.success_chart(figdir, lambda metric, m, e: (g.success.get(e) if (g := ts.group(m, metric))
                                                              else None), methods, ts.metrics, ts.engines)
    metric = "mingf" if "mingf" in ts.metrics else ts.metrics[0]
    label = METRIC_LABELS[metric]
    resolved, unresolved = [], []
    for g in (x for x in ts.groups if x.metric == metric):
        for e in ts.engines:
            c = g.change[e]
            if c.n == 0:
                continue
            if c.resolved:
                resolved.append(f"{g.method} {change_sentence(c, ATTACK_DIRECTION[metric], label, e)} "
                                f"({c.mean:+.2f} {METRIC_UNITS[metric]} [{c.low:+.2f}, {c.high:+.2f}])")
            else:
                unresolved.append((g.method, e, c.n))
    if resolved:
        text = f"Beyond the 95 % bootstrap interval of the mean change: {_and(resolved)}"
        text += (f"; the other {len(unresolved)} method and engine pairs are not resolved with "
                 f"{_grasps(unresolved)}." if unresolved else ".")
    else:
        text = (f"No method changed {label} beyond the 95 % bootstrap interval of its mean change in any engine: "
                f"not resolved with {_grasps(unresolved)}.")
    return Answer(Q_SUCCESS, text, fig, "agreement", headline=True)


def _grasps(items: list[Any]) -> str:
    """'3 grasps', '1 grasp', '2-11 grasps' for the counts of the unresolved pairs."""
    ns = sorted({n for _, _, n in items})
    if not ns:
        return "no grasp"
    return f"{ns[0]} grasp{'s' if ns[-1] != 1 else ''}" if len(ns) == 1 else f"{ns[0]}-{ns[-1]} grasps"


def survival_thresholds(idx: BenchmarkIndex) -> dict[tuple[str, str], list[float]]:
    """(engine, variant) -> per grasp the grip force from which it holds: MinGF, the floor bound when the
    floor held, inf when even the start force did not hold. Invalid and missing measurements are left out."""
    out: dict[tuple[str, str], list[float]] = {}
    for (_key, variant, engine, metric), m in sorted(idx.measurements.items()):
        if metric != "mingf" or m.status != "done":
            continue
        if m.value is not None:
            t = m.value
        elif m.bound in ("<=", "<") and m.bound_value is not None:
            t = m.bound_value
        elif m.bound in (">", ">=") and m.bound_value is not None:
            t = math.inf
        else:
            continue
        out.setdefault((engine, variant), []).append(t)
    return out


def survival_answer(idx: BenchmarkIndex, figdir: Path) -> Answer:
    th = survival_thresholds(idx)
    engines = [e for e in idx.measured_engines if any(k[0] == e for k in th)]
    variants = [v for v in ("origin", *idx.methods) if any(k[1] == v for k in th)]
    if not engines:
        return Answer(Q_SURVIVAL, "Not answered yet: the store has no finished MinGF measurement.", None, "tables")
    fig = figures.survival_chart(figdir, th, engines, variants, START_N)

    def med(e: str, v: str) -> str:
        t = th.get((e, v))
        if not t:
            return "—"
        m = statistics.median(t)
        return f">{START_N:g}" if math.isinf(m) else f"{m:.1f}"

    parts = [f"{e} {' / '.join(med(e, v) for v in variants)}" for e in engines]
    text = (f"Median MinGF in N ({' / '.join(variants)}): {'; '.join(parts)}; a curve to the right of the "
            "original's needs more grip to hold.")
    return Answer(Q_SURVIVAL, text, fig, "tables")


def agreement_answer(ts: TransferStats, figdir: Path) -> Answer:
    if len(ts.engines) < 2:
        return Answer(Q_AGREEMENT, "Not answered: fewer than two engines have finished measurements.", None,
                      "agreement")
    if not ts.groups:
        return Answer(Q_AGREEMENT, "Not answered yet: no attack has verdicts in two engines.", None, "agreement")
    fig = figures.kappa_chart(figdir, ts.pooled_cohen, ts.pooled_fleiss, ts.engines)
    parts = []
    for metric in ts.metrics:
        k, n = ts.pooled_fleiss[metric]
        pairs = [(kp, p) for p, (kp, _) in ts.pooled_cohen[metric].items() if kp is not None]
        best = max(pairs) if pairs else None
        part = f"{METRIC_LABELS[metric]} {'undefined' if k is None else f'{k:.2f}'} ({n} attack{'s' * (n != 1)})"
        if best is not None:
            part += f", closest pair {best[1][0]}–{best[1][1]} {best[0]:.2f}"
        parts.append(part)
    text = ("Fleiss' kappa of the attack verdicts over " + ", ".join(ts.engines) + ": " + "; ".join(parts)
            + " (1 is full agreement, 0 what chance gives).")
    return Answer(Q_AGREEMENT, text, fig, "agreement")


def dnn_answer(ds: DnnStats, has_classifier: bool, figdir: Path) -> Answer:
    if not has_classifier:
        return Answer(Q_DNN, "Not answered: the store has no classifier records (bench run --classifier adds "
                             "them).", None, "dnn")
    if not ds.engines:
        return Answer(Q_DNN, "Not answered: the store has no hold measurement (bench run --metrics hold).", None,
                      "dnn")
    if not ds.rows:
        return Answer(Q_DNN, "Not answered yet: no grasp has both a classifier judgement and a valid hold trial.",
                      None, "dnn")
    clf = ds.classifiers[0]
    fig = figures.dnn_chart(figdir, lambda e, g, judge: (None if (r := ds.get(clf, e, g)) is None else
                                                        r.classifier_good if judge == "classifier" else r.held),
                            ds.engines, ds.groups)
    parts = []
    for e in ds.engines:
        o = ds.get(clf, e, "original")
        advs = [r for r in ds.rows if r.classifier == clf and r.engine == e and r.group != "original"]
        part = f"{e}: physics held {_pc(o.held.k, o.held.n) if o else '—'} of the originals"
        if advs:
            n_adv = sum(r.held.n for r in advs)
            part += (f" and {_pc(sum(r.held.k for r in advs), n_adv)} of the adversarial grasps, {clf} judged "
                     f"{_pc(sum(r.classifier_good.k for r in advs), n_adv)} of these good")
        ks = sorted(r.kappa for r in ds.rows if r.classifier == clf and r.engine == e and r.kappa is not None)
        part += ("" if not ks else f", kappa {ks[0]:.2f}" if ks[0] == ks[-1] else
                 f", kappa {ks[0]:.2f} to {ks[-1]:.2f}")
        parts.append(part)
    text = f"With the hold grip {' / '.join(rule_text(r) for r in ds.rules)}: " + "; ".join(parts) + "."
    return Answer(Q_DNN, text, fig, "dnn")


def rule_text(rule: str) -> str:
    """'origin:1.25' -> '1.25 x the original's MinGF'; '50' -> '50 N'."""
    head, colon, tail = rule.partition(":")
    return f"{tail} x the original's MinGF" if colon else f"{rule} N"


def _pc(k: int, n: int) -> str:
    return f"{100.0 * k / n:.0f} %" if n else "—"


def reproduction_values(idx: BenchmarkIndex, paper: dict[str, Any] | None) -> dict[tuple[str, str, str], float]:
    """(metric, set, variant) -> mean over the objects the paper and the store share (two-finger grasps) of
    the paper's value and of each engine's and the engines' median."""
    if paper is None:
        return {}
    engines = idx.measured_engines
    sets = engines + ([MEDIAN] if len(engines) > 1 else [])
    variants = ["origin", *idx.methods]
    out: dict[tuple[str, str, str], float] = {}
    for which, metrics in TABLE_METRICS.items():
        for metric in metrics:
            if metric not in idx.metrics:
                continue
            objs = [o for o in idx.objects if idx.grasps(o, GRIPPERS[0]) and all(
                paper.get(which, {}).get(o, {}).get(GRIPPERS[0], {}).get(PAPER_KEYS[metric], {}).get(v) is not None
                for v in variants)]
            if not objs:
                continue
            for v in variants:
                out[(metric, "paper", v)] = statistics.fmean(
                    float(paper[which][o][GRIPPERS[0]][PAPER_KEYS[metric]][v]) for o in objs)
                for s in sets:
                    cells = [median_cell(idx, o, GRIPPERS[0], v, metric, engines) if s == MEDIAN
                             else engine_cell(idx, o, GRIPPERS[0], v, metric, s) for o in objs]
                    vals = [c.mean for c in cells if c.mean is not None]
                    if len(vals) == len(objs):
                        out[(metric, s, v)] = statistics.fmean(vals)
    return out


def reproduction_answer(idx: BenchmarkIndex, paper: dict[str, Any] | None, figdir: Path) -> Answer:
    if paper is None:
        return Answer(Q_PAPER, "Not answered: the paper's published values are absent (--paper-tables or "
                               "ADVGRASP_PAPER_TABLES).", None, "tables")
    values = reproduction_values(idx, paper)
    if not values:
        return Answer(Q_PAPER, "Not answered: the store has no two-finger measurement of an object the paper's "
                               "tables list, for every variant.", None, "tables")
    engines = idx.measured_engines
    sets = ["paper", *engines] + ([MEDIAN] if len(engines) > 1 else [])
    variants = ["origin", *idx.methods]
    fig = figures.reproduction_chart(figdir, values, list(PAPER_KEYS), variants, sets)
    parts = []
    here = MEDIAN if len(engines) > 1 else engines[0]
    for metric in PAPER_KEYS:
        sign = ATTACK_DIRECTION[metric]
        best = {}
        for s in ("paper", here):
            found = {v: values.get((metric, s, v)) for v in idx.methods}
            got = {v: x for v, x in found.items() if x is not None}
            if got:
                best[s] = max(got, key=lambda v: sign * got[v])
        if len(best) == 2:
            same = "the same" if best["paper"] == best[here] else f"{best[here]} here"
            parts.append(f"{METRIC_LABELS[metric]} {best['paper']} in the paper, {same}")
    what = "the engines' median" if here == MEDIAN else here
    text = ("The strongest attack on two-finger grasps (mean over the shared objects; here " + what + "): "
            + ("; ".join(parts) if parts else "no metric with every variant on both sides") + ".")
    return Answer(Q_PAPER, text, fig, "tables")
