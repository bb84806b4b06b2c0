"""Transfer and agreement: does an attack made against the analytic metrics work in each engine, do the
engines agree, and did the analytic change predict the simulated one?

Computed once (`transfer_stats`), then rendered (`transfer_section`, and the first screen's answers read the
same numbers). Per method, metric and engine: the attacks that succeeded over those the engine judged, with a
95 % Wilson interval, and the mean change over grasps with a seeded bootstrap interval; per method and metric:
the fraction where every engine gave the same verdict, Fleiss' kappa over the engines and Cohen's kappa of
each pair (attacks judged by the raters compared; invalid is a category, missing is no judgement), and per
engine the fraction where the analytic verdict equals the simulated one. Disagreements are labelled with a
documented engine deviation when one explains the direction (backends.deviations) and grouped by that cause.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass
from itertools import combinations

from advgrasp_xsim.backends.deviations import DEVIATIONS, Deviation, deviations_for
from advgrasp_xsim.protocols.tolerances import grid_steps_text
from advgrasp_xsim.reports.benchmark.confidence import MeanChange, Rate, bootstrap_mean, change_sentence, wilson
from advgrasp_xsim.reports.benchmark.document import Block, Details, ListBlock, Paragraph, Section, Table, cells
from advgrasp_xsim.reports.benchmark.kappa import cohen_kappa, fleiss_kappa
from advgrasp_xsim.reports.benchmark.outcomes import Outcome
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex, grasp_label
from advgrasp_xsim.reports.benchmark.verdicts import (ATTACK_DIRECTION, MEASURED, METRIC_LABELS, METRIC_UNITS,
                                                      Verdict, display_value, effective_value)


@dataclass(frozen=True)
class Disagreement:
    outcome: Outcome
    kind: str  # "engines" or "analytic vs <engine>"
    engines: tuple[str, ...]  # the engine(s) that depart
    deviations: tuple[Deviation, ...]


def _harder(metric: str, diff: float, noise: float) -> str | None:
    """'higher' when a value difference means the engine needs more force (MinGF up, MaxLM/MaxED down)."""
    signed = diff * ATTACK_DIRECTION[metric]
    if signed > noise:
        return "higher"
    if signed < -noise:
        return "lower"
    return None


def _explain_engine(o: Outcome, e: str, others: list[str]) -> tuple[Deviation, ...]:
    """Engine-specific deviations whose direction matches e's MinGF against the other engines' median (the
    deviations are measured on MinGF, so other metrics are not labelled with them)."""
    c = o.engines[e]
    found: list[Deviation] = []
    if o.metric != "mingf":
        return ()
    for rec_attr in ("origin", "adversarial"):
        mine = effective_value(getattr(c, rec_attr))
        theirs = [effective_value(getattr(o.engines[x], rec_attr)) for x in others]
        theirs_v = [v for v in theirs if v is not None]
        if mine is None or not theirs_v:
            continue
        d = _harder(o.metric, mine - statistics.median(theirs_v), c.band)
        for dev in deviations_for(e):
            if len(dev.engines) == 1 and dev.mingf_effect in (d, "either") and d is not None and dev not in found:
                found.append(dev)
    return tuple(found)


def _explain_analytic(o: Outcome, e: str) -> tuple[Deviation, ...]:
    """Deviations that explain an engine departing from the analytic prediction.

    The attack worked analytically but not in the engine: the convex pieces fill its dents (convex-hull-fill).
    Otherwise (MinGF only: the deviations are measured on it) the engine's adversarial value departs from the
    analytic one in a direction an engine-specific deviation names; a deviation of every engine
    (off-centre-tilt) also needs the same departure on the original, so it is a property of the grasp and not
    of the attack.
    """
    c = o.engines[e]
    a = o.analytic
    if a is None:
        return ()
    if a.verdict is Verdict.SUCCEEDED and c.verdict is Verdict.NO_EFFECT:
        return tuple(d for d in DEVIATIONS if d.key == "convex-hull-fill" and e in d.engines)
    sim_adv, sim_org = effective_value(c.adversarial), effective_value(c.origin)
    if o.metric != "mingf" or sim_adv is None or a.adversarial is None:
        return ()
    d_adv = _harder(o.metric, sim_adv - a.adversarial, c.band)
    d_org = None if sim_org is None or a.origin is None else _harder(o.metric, sim_org - a.origin, c.band)
    return tuple(dev for dev in deviations_for(e) if d_adv is not None and dev.mingf_effect == d_adv
                 and (len(dev.engines) == 1 or d_org == d_adv))


def disagreements(outs: list[Outcome], engines: list[str]) -> list[Disagreement]:
    out: list[Disagreement] = []
    for o in outs:
        judged = {e: v for e, v in o.judged().items() if v is not Verdict.INVALID}
        if len(set(judged.values())) > 1:
            counts = Counter(judged.values())
            top = max(counts.values())
            majority = [v for v, n in counts.items() if n == top]
            odd = [e for e, v in judged.items() if len(majority) > 1 or v != majority[0]]
            devs: list[Deviation] = []
            for e in odd:
                devs += [d for d in _explain_engine(o, e, [x for x in judged if x != e]) if d not in devs]
            out.append(Disagreement(o, "engines", tuple(odd), tuple(devs)))
        if o.analytic is not None and o.analytic.verdict is not Verdict.MISSING:
            for e, v in judged.items():
                if v is not o.analytic.verdict:
                    out.append(Disagreement(o, f"analytic vs {e}", (e,), _explain_analytic(o, e)))
    return out


def _frac(k: int, n: int) -> str:
    return f"{k}/{n} ({100.0 * k / n:.0f} %)" if n else "—"


def _kappa_text(k: float | None) -> str:
    return "—" if k is None else f"{round(k, 2) + 0.0:.2f}"


@dataclass
class GroupStats:
    """One method and metric: per engine the success rate and the mean change; agreement of the engines."""

    method: str
    metric: str
    success: dict[str, Rate]  # engine or "analytic" -> rate
    change: dict[str, MeanChange]  # engine -> mean change over grasps (adversarial - origin, metric's unit)
    all_agree: tuple[int, int]
    fleiss: float | None
    cohen: dict[tuple[str, str], tuple[float | None, int]]  # engine pair -> (kappa, attacks both judged)
    analytic_agree: dict[str, tuple[int, int]]


@dataclass
class TransferStats:
    engines: list[str]
    methods: list[str]
    metrics: list[str]
    groups: list[GroupStats]
    pooled_cohen: dict[str, dict[tuple[str, str], tuple[float | None, int]]]  # metric -> pair -> (kappa, n)
    pooled_fleiss: dict[str, tuple[float | None, int]]  # metric -> (kappa, attacks every engine judged)
    disagreements: list[Disagreement]

    def group(self, method: str, metric: str) -> GroupStats | None:
        return next((g for g in self.groups if g.method == method and g.metric == metric), None)


def _judged_by(o: Outcome, e: str) -> bool:
    return e in o.engines and o.engines[e].verdict is not Verdict.MISSING


def _pairs(group: list[Outcome], engines: list[str]) -> dict[tuple[str, str], tuple[float | None, int]]:
    out = {}
    for a, b in combinations(engines, 2):
        both = [o for o in group if _judged_by(o, a) and _judged_by(o, b)]
        out[(a, b)] = (cohen_kappa([o.engines[a].verdict.value for o in both],
                                   [o.engines[b].verdict.value for o in both]), len(both))
    return out


def _fleiss(group: list[Outcome], engines: list[str]) -> tuple[float | None, list[list[str]]]:
    full = [[o.engines[e].verdict.value for e in engines] for o in group if all(_judged_by(o, e) for e in engines)]
    return (fleiss_kappa(full) if len(engines) > 1 else None), full


def transfer_stats(idx: BenchmarkIndex, outs: list[Outcome]) -> TransferStats:
    """Every number of the transfer and agreement section, computed once."""
    engines, methods, metrics = idx.measured_engines, idx.methods, idx.metrics
    groups: list[GroupStats] = []
    for m in methods:
        for metric in metrics:
            group = [o for o in outs if o.method == m and o.metric == metric and o.judged()]
            if not group:
                continue
            success: dict[str, Rate] = {}
            change: dict[str, MeanChange] = {}
            agree: dict[str, tuple[int, int]] = {}
            for e in engines:
                cs = [o.engines[e] for o in group if e in o.engines and o.engines[e].verdict in MEASURED]
                success[e] = wilson(sum(c.verdict is Verdict.SUCCEEDED for c in cs), len(cs))
                change[e] = bootstrap_mean([c.change for c in cs if c.change is not None])
                pairs = [(o.analytic.verdict, o.engines[e].verdict) for o in group if e in o.engines
                         and o.analytic is not None and o.analytic.verdict is not Verdict.MISSING
                         and o.engines[e].verdict in MEASURED]
                agree[e] = (sum(a is s for a, s in pairs), len(pairs))
            av = [o.analytic.verdict for o in group if o.analytic is not None
                  and o.analytic.verdict is not Verdict.MISSING]
            success["analytic"] = wilson(sum(v is Verdict.SUCCEEDED for v in av), len(av))
            kap, full = _fleiss(group, engines)
            groups.append(GroupStats(m, metric, success, change, (sum(len(set(r)) == 1 for r in full), len(full)),
                                     kap, _pairs(group, engines), agree))
    pooled_cohen, pooled_fleiss = {}, {}
    for metric in metrics:
        group = [o for o in outs if o.metric == metric and o.judged()]
        pooled_cohen[metric] = _pairs(group, engines)
        kap, full = _fleiss(group, engines)
        pooled_fleiss[metric] = (kap, len(full))
    return TransferStats(engines, methods, metrics, groups, pooled_cohen, pooled_fleiss,
                         disagreements(outs, engines))


def disagreement_cause(d: Disagreement) -> str:
    return ", ".join(x.key for x in d.deviations) or "unexplained"


def disagreement_groups(dis: list[Disagreement]) -> list[tuple[str, str, int, str]]:
    """(cause, kind, count, an example grasp) per cause and kind ('engines' / 'analytic vs engine'), largest
    first."""
    groups: dict[tuple[str, str], list[Disagreement]] = {}
    for d in dis:
        kind = "engines differ" if d.kind == "engines" else "analytic vs engine"
        groups.setdefault((disagreement_cause(d), kind), []).append(d)
    rows = [(cause, kind, len(ds), f"{grasp_label(ds[0].outcome.grasp)} {ds[0].outcome.method} "
             f"{METRIC_LABELS[ds[0].outcome.metric]} ({', '.join(ds[0].engines)})")
            for (cause, kind), ds in groups.items()]
    return sorted(rows, key=lambda r: (r[0] == "unexplained", -r[2], r[0], r[1]))


def transfer_section(idx: BenchmarkIndex, ts: TransferStats) -> Section:
    """The tables of transfer and agreement (the figures are on the first screen)."""
    sec = Section("Transfer and agreement", "agreement")
    engines, metrics = ts.engines, ts.metrics
    if not engines:
        sec.blocks.append(Paragraph("No attack has a finished measurement yet: nothing to compare."))
        return sec
    if not ts.groups:
        sec.blocks.append(Paragraph("No attack has both its original and its adversarial measurement in one engine "
                                    "yet: nothing to compare."))
        return sec
    sec.blocks.append(Paragraph(
        "An attack succeeded in an engine when it raised MinGF or lowered MaxLM / MaxED by more than two steps "
        f"of the protocol's grid ({grid_steps_text()}), counted over the attacks the engine judged (invalid and "
        "missing excluded), with a 95 % Wilson interval. The mean change (adversarial − original) is over the "
        "same grasps with a 95 % bootstrap interval (seeded, 9,999 resamples); a direction is stated only where "
        "the interval excludes zero. 'analytic = engine': the analytic change, judged by the same rule, gives "
        "the engine's verdict."))
    for metric in metrics:
        unit = METRIC_UNITS[metric]
        rows, csv_rows = [], []
        for g in (x for x in ts.groups if x.metric == metric):
            for e in engines:
                r, c = g.success[e], g.change[e]
                k, n = g.analytic_agree[e]
                rows.append([g.method, e, r.text(), c.text(unit), change_sentence(c, ATTACK_DIRECTION[metric],
                                                                                  METRIC_LABELS[metric], e),
                             _frac(k, n)])
                csv_rows.append([g.method, e, r.k, r.n, r.low, r.high, c.mean, c.low, c.high, c.n, k, n])
            a = g.success["analytic"]
            rows.append([g.method, "analytic", a.text(), "", "", ""])
            csv_rows.append([g.method, "analytic", a.k, a.n, a.low, a.high, None, None, None, None, None, None])
        if rows:
            sec.blocks.append(Table(
                f"success_{metric}", f"{METRIC_LABELS[metric]}: attack success and mean change per method and engine",
                ["method", "engine", "succeeded (95 % CI)", f"mean change, {unit} [95 % CI]", "conclusion",
                 "analytic = engine"], cells(rows), f"Units: {METRIC_LABELS[metric]} {unit}; counts of attacks.",
                ["method", "engine", "succeeded", "judged", "rate_low", "rate_high", "mean_change", "change_low",
                 "change_high", "grasps", "analytic_agree", "analytic_pairs"], csv_rows))
    pairs = list(combinations(engines, 2))
    rows = [[g.method, METRIC_LABELS[g.metric], _frac(*g.all_agree), _kappa_text(g.fleiss)]
            + [f"{_kappa_text(g.cohen[p][0])} ({g.cohen[p][1]})" for p in pairs] for g in ts.groups]
    sec.blocks.append(Table(
        "agreement_summary", "Engine agreement per method and metric", ["method", "metric", "all engines agree",
                                                                        "Fleiss' kappa"]
        + [f"Cohen {a}–{b}" for a, b in pairs], cells(rows),
        f"Fleiss' kappa over the attacks every engine judged ({', '.join(engines)}); Cohen's kappa over the "
        "attacks both engines of the pair judged (count in brackets); the four verdicts are the categories "
        "(invalid included); '—': undefined (every verdict the same).", csv=False))
    # the full table of the former layout, as CSV
    header = ["method", "metric"] + [f"succeeded in {e}" for e in engines] + ["analytic predicts success",
                                                                              "all engines agree", "Fleiss' kappa"]
    header += [f"analytic = {e}" for e in engines]
    full_rows, csv_rows = [], []
    for g in ts.groups:
        row: list[object] = [g.method, METRIC_LABELS[g.metric]]
        csv: list[object] = [g.method, g.metric]
        for e in engines + ["analytic"]:
            r = g.success[e]
            row.append(_frac(r.k, r.n))
            csv += [r.k, r.n, r.low, r.high]
        row += [_frac(*g.all_agree), _kappa_text(g.fleiss)]
        csv += [*g.all_agree, g.fleiss]
        for e in engines:
            row.append(_frac(*g.analytic_agree[e]))
            csv += list(g.analytic_agree[e])
        csv += [g.cohen[p][0] for p in pairs]
        full_rows.append(row)
        csv_rows.append(csv)
    csv_header = ["method", "metric"] + [f"{e}_{x}" for e in engines + ["analytic"]
                                         for x in ("succeeded", "judged", "rate_low", "rate_high")]
    csv_header += ["all_agree", "all_judged", "fleiss_kappa"]
    csv_header += [f"analytic_eq_{e}_{x}" for e in engines for x in ("agree", "pairs")]
    csv_header += [f"cohen_{a}_{b}" for a, b in pairs]
    sec.blocks.append(Table("agreement", "Transfer and agreement per method and metric", header, cells(full_rows),
                            "Units: fractions of attacks.", csv_header, csv_rows, hidden=True))
    sec.blocks += _disagreement_blocks(ts)
    return sec


def _disagreement_blocks(ts: TransferStats) -> list[Block]:
    dis, engines = ts.disagreements, ts.engines
    labelled = [d for d in dis if d.deviations]
    blocks: list[Block] = [Paragraph(
        f"{len(dis)} disagreements: {len(labelled)} explained by a documented engine deviation "
        f"(docs/AGREEMENT.md, docs/ENGINES.md), {len(dis) - len(labelled)} unexplained, for a person to look at "
        "(every row in tables/disagreements_explained.csv and tables/disagreements_unexplained.csv).")]
    if not dis:
        return blocks
    used = sorted({d.key for x in labelled for d in x.deviations})
    if used:
        blocks.append(ListBlock([f"{d.key} ({', '.join(d.engines)}): {d.summary}; {d.where}"
                                 for d in DEVIATIONS if d.key in used]))
    blocks.append(Table("disagreement_causes", "Disagreements by cause", ["cause", "disagreement", "count",
                                                                          "example"],
                        cells(disagreement_groups(dis)), "Counts of (attack, metric) pairs."))
    h = ["grasp", "method", "metric", "kind"] + [f"{e} origin → adv." for e in engines] + ["analytic origin → adv."]
    h += [f"{e} verdict" for e in engines] + ["analytic verdict", "deviation"]
    for name, items in (("disagreements_explained", labelled),
                        ("disagreements_unexplained", [d for d in dis if not d.deviations])):
        rs = []
        for d in items:
            o = d.outcome
            r: list[object] = [grasp_label(o.grasp), o.method, METRIC_LABELS[o.metric], d.kind]
            for e in engines:
                c = o.engines.get(e)
                r.append("—" if c is None else f"{display_value(c.origin)} → {display_value(c.adversarial)}")
            a = o.analytic
            r.append("—" if a is None or a.origin is None or a.adversarial is None
                     else f"{a.origin:.2f} → {a.adversarial:.2f}")
            r += [o.engines[e].verdict.value if e in o.engines else "—" for e in engines]
            r.append(a.verdict.value if a is not None else "—")
            r.append(disagreement_cause(d))
            rs.append(r)
        if rs:
            blocks.append(Table(name, name.replace("_", " "), h, cells(rs), "Values in the metric's unit.",
                                hidden=True))
    every: list[str] = []
    for d in dis:
        o = d.outcome
        vals = "; ".join(f"{e} {display_value(o.engines[e].origin)} → {display_value(o.engines[e].adversarial)}"
                         for e in engines if e in o.engines)
        every.append(f"{disagreement_cause(d)}: {grasp_label(o.grasp)} {o.method} {METRIC_LABELS[o.metric]}, "
                     f"{d.kind} ({vals})")
    blocks.append(Details(f"Every disagreement ({len(dis)})", [ListBlock(every)]))
    return blocks
