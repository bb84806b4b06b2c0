"""Section 3, transfer and agreement: does an attack made against the analytic metrics work in each engine,
do the engines agree, and did the analytic change predict the simulated one?

Per method and metric: the fraction of attacks that succeeded in each engine (over the attacks that engine
judged), the fraction where every engine of the run gave the same verdict and Fleiss' kappa over the verdicts
(attacks judged by all engines only), and per engine the fraction where the analytic verdict equals the
simulated one. Disagreements are labelled with a documented engine deviation when one explains the direction
(backends.deviations); the rest are listed as unexplained, for a person to look at.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from advgrasp_xsim.backends.deviations import DEVIATIONS, Deviation, deviations_for
from advgrasp_xsim.reports.benchmark import figures
from advgrasp_xsim.reports.benchmark.document import ListBlock, Paragraph, Section, Table
from advgrasp_xsim.reports.benchmark.kappa import fleiss_kappa
from advgrasp_xsim.reports.benchmark.outcomes import Outcome
from advgrasp_xsim.reports.benchmark.provenance import provenance_note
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


def headline(outs: list[Outcome], engines: list[str], methods: list[str], metrics: list[str]) -> ListBlock | None:
    """One line per method: in how many attacks each engine saw the attack work, per metric."""
    items = []
    for m in methods:
        parts = []
        for metric in metrics:
            group = [o for o in outs if o.method == m and o.metric == metric and o.judged()]
            if not group:
                continue
            per = []
            for e in engines:
                vs = [o.engines[e].verdict for o in group if e in o.engines and o.engines[e].verdict in MEASURED]
                if vs:
                    per.append(f"{e} {sum(v is Verdict.SUCCEEDED for v in vs)}/{len(vs)}")
            if per:
                parts.append(f"{METRIC_LABELS[metric]} " + ", ".join(per))
        if parts:
            items.append(f"{m}: attack succeeded in " + "; ".join(parts))
    return ListBlock(items) if items else None


def _frac(k: int, n: int) -> str:
    return f"{k}/{n} ({100.0 * k / n:.0f} %)" if n else "—"


def transfer_section(idx: BenchmarkIndex, outs: list[Outcome], figdir: Path) -> Section:
    sec = Section("3. Transfer and agreement", "agreement")
    engines = idx.measured_engines
    methods, metrics = idx.methods, idx.metrics
    if not outs or not engines:
        sec.blocks.append(Paragraph("No attack has a finished measurement yet: nothing to compare."))
        return sec
    header = ["method", "metric"] + [f"succeeded in {e}" for e in engines] + ["analytic predicts success",
                                                                              "all engines agree", "Fleiss' kappa"]
    header += [f"analytic = {e}" for e in engines]
    rows, csv_rows = [], []
    fractions: dict[tuple[str, str, str], tuple[int, int]] = {}
    for m in methods:
        for metric in metrics:
            group = [o for o in outs if o.method == m and o.metric == metric and o.judged()]
            if not group:
                continue
            row: list[object] = [m, METRIC_LABELS[metric]]
            csv: list[object] = [m, metric]
            for e in engines:
                vs = [o.engines[e].verdict for o in group if e in o.engines and o.engines[e].verdict in MEASURED]
                k = sum(v is Verdict.SUCCEEDED for v in vs)
                fractions[(m, metric, e)] = (k, len(vs))
                row.append(_frac(k, len(vs)))
                csv += [k, len(vs)]
            av = [o.analytic.verdict for o in group if o.analytic is not None and o.analytic.verdict
                  is not Verdict.MISSING]
            ka = sum(v is Verdict.SUCCEEDED for v in av)
            fractions[(m, metric, "analytic")] = (ka, len(av))
            row.append(_frac(ka, len(av)))
            csv += [ka, len(av)]
            full = [[o.engines[e].verdict.value for e in engines] for o in group
                    if all(e in o.engines and o.engines[e].verdict is not Verdict.MISSING for e in engines)]
            same = sum(len(set(r)) == 1 for r in full)
            row.append(_frac(same, len(full)))
            kap = fleiss_kappa(full) if len(engines) > 1 else None
            row.append("—" if kap is None else f"{round(kap, 2) + 0.0:.2f}")
            csv += [same, len(full), kap]
            for e in engines:
                pairs = [(o.analytic.verdict, o.engines[e].verdict) for o in group if e in o.engines
                         and o.analytic is not None and o.analytic.verdict is not Verdict.MISSING
                         and o.engines[e].verdict in MEASURED]
                k = sum(a is s for a, s in pairs)
                row.append(_frac(k, len(pairs)))
                csv += [k, len(pairs)]
            rows.append(row)
            csv_rows.append(csv)
    if not rows:
        sec.blocks.append(Paragraph("No attack has both its original and its adversarial measurement in one engine "
                                    "yet: nothing to compare."))
        return sec
    csv_header = ["method", "metric"] + [f"{e}_{x}" for e in engines for x in ("succeeded", "judged")]
    csv_header += ["analytic_succeeded", "analytic_judged", "all_agree", "all_judged", "fleiss_kappa"]
    csv_header += [f"analytic_eq_{e}_{x}" for e in engines for x in ("agree", "pairs")]
    units = ", ".join(f"{METRIC_LABELS[m]} {METRIC_UNITS[m]}" for m in metrics) + "; fractions of attacks"
    sec.blocks.append(Paragraph(
        "An attack succeeded in an engine when it raised MinGF or lowered MaxLM / MaxED by more than two steps "
        "of the protocol's grid (0.2 N, 0.1 kg, 1 N); 'succeeded' counts over the attacks the engine judged "
        "(invalid and missing measurements excluded). 'All engines agree' and Fleiss' kappa use the attacks "
        f"every engine judged ({', '.join(engines)}), with the four verdicts as categories (invalid included). "
        "'analytic = engine': the analytic change, judged by the same rule, gives the engine's verdict."))
    sec.blocks.append(Table("agreement", "Transfer and agreement per method and metric", header, rows,
                            provenance_note(idx, units), csv_header, csv_rows))
    fig = figures.transfer_chart(figdir, fractions, methods, metrics, engines)
    if fig is not None:
        sec.blocks.append(fig)
    dis = disagreements(outs, engines)
    labelled = [d for d in dis if d.deviations]
    rest = [d for d in dis if not d.deviations]
    sec.blocks.append(Paragraph(
        f"{len(dis)} disagreements: {len(labelled)} explained by a documented engine deviation "
        f"(docs/AGREEMENT.md, docs/ENGINES.md), {len(rest)} unexplained, listed for a person to look at."))
    used = sorted({d.key for x in labelled for d in x.deviations})
    if used:
        sec.blocks.append(ListBlock([f"{d.key} ({', '.join(d.engines)}): {d.summary}; {d.where}"
                                     for d in DEVIATIONS if d.key in used]))
    for title, items, name in (("Disagreements explained by a documented deviation", labelled, "disagreements_explained"),
                               ("Unexplained disagreements", rest, "disagreements_unexplained")):
        if not items:
            continue
        h = ["grasp", "method", "metric", "kind"] + [f"{e} origin → adv." for e in engines] + ["analytic origin → adv."]
        h += [f"{e} verdict" for e in engines] + ["analytic verdict", "deviation"]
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
            r.append(", ".join(x.key for x in d.deviations) or "unexplained")
            rs.append(r)
        sec.blocks.append(Table(name, title, h, rs, provenance_note(idx, units)))
    return sec
