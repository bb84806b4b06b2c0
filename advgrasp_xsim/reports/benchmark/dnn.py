"""Section 5, DNN vs physics: how a learned grasp classifier and the engines judge the original and the
adversarial grasps.

The classifier's judgement is ClassifierRecord.good (score >= its threshold); physics' is the `hold`
measurement's `held` (50 N, 1 kg, bad beyond 0.03 m or 10 degrees) in each engine. Per classifier and engine:
the proportions judged good by each, on the original and on the adversarial objects, and the confusion
matrix (classifier good / bad against held / not held). Shown only when the store has classifier records.
"""

from __future__ import annotations

from pathlib import Path

from advgrasp_xsim.reports.benchmark import figures
from advgrasp_xsim.reports.benchmark.document import Paragraph, Section, Table
from advgrasp_xsim.reports.benchmark.provenance import provenance_note
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} ({100.0 * k / n:.0f} %)" if n else "—"


def _physics_only(idx: BenchmarkIndex, holds: dict, engines: list[str], note: str) -> Table:  # type: ignore[type-arg]
    """Held proportions of the original and the adversarial grasps per engine (no classifier to compare)."""
    rows, csv_rows = [], []
    for group, variants in (("original", ("origin",)), ("adversarial", tuple(idx.methods))):
        row: list[object] = [group]
        csv: list[object] = [group]
        for e in engines:
            valid = [h for (g, v, eng), h in holds.items() if eng == e and v in variants and h.status == "done"
                     and h.held is not None]
            k = sum(bool(h.held) for h in valid)
            row.append(_pct(k, len(valid)))
            csv += [k, len(valid)]
        rows.append(row)
        csv_rows.append(csv)
    return Table("physics_hold", "Proportion of grasps held by physics (no classifier records)",
                 ["grasps"] + [f"held in {e}" for e in engines], rows, note,
                 ["grasps"] + [f"{e}_{x}" for e in engines for x in ("held", "valid")], csv_rows)


def dnn_section(idx: BenchmarkIndex, figdir: Path) -> Section | None:
    classified = [c for c in idx.classifications.values() if c.status == "done" and c.good is not None]
    holds = {(k[0], k[1], k[2]): m for k, m in idx.measurements.items() if k[3] == "hold"}
    engines = sorted({k[2] for k in holds}, key=lambda e: idx.engines.index(e) if e in idx.engines else 99)
    note = provenance_note(idx, "counts of grasps; hold: 50 N per finger, 1 kg, bad beyond 0.03 m or 10 degrees")
    if not idx.data.classifications and not holds:
        return None
    sec = Section("5. DNN vs physics", "dnn")
    if not idx.data.classifications:
        sec.blocks.append(Paragraph("No classifier records in the store (bench run --classifier adds them): "
                                    "physics' side only."))
        sec.blocks.append(_physics_only(idx, holds, engines, note))
        return sec
    if not classified:
        sec.blocks.append(Paragraph(f"{len(idx.data.classifications)} classifier records, none finished."))
        return sec
    prop_rows, prop_csv, conf_rows, conf_csv = [], [], [], []
    good: dict[tuple[str, str, str], tuple[int, int]] = {}  # (classifier, group, judge) -> (good, judged)
    for clf in sorted({c.classifier for c in classified}):
        for group, variants in (("original", ("origin",)), ("adversarial", tuple(idx.methods))):
            cs = [c for c in classified if c.classifier == clf and c.variant in variants]
            k = sum(bool(c.good) for c in cs)
            good[(clf, group, "classifier")] = (k, len(cs))
            row: list[object] = [clf, group, _pct(k, len(cs))]
            csv: list[object] = [clf, group, k, len(cs)]
            for e in engines:
                hs = [holds.get(((c.grasp.object, c.grasp.family, c.grasp.rank), c.variant, e)) for c in cs]
                valid = [h for h in hs if h is not None and h.status == "done" and h.held is not None]
                kh = sum(bool(h.held) for h in valid)
                row.append(_pct(kh, len(valid)))
                csv += [kh, len(valid)]
                good[(clf, group, e)] = (kh, len(valid))
                tab = {(g, p): 0 for g in (True, False) for p in (True, False)}
                for c, h in zip(cs, hs):
                    if h is not None and h.status == "done" and h.held is not None:
                        tab[(bool(c.good), bool(h.held))] += 1
                conf_rows.append([clf, group, e, tab[(True, True)], tab[(True, False)], tab[(False, True)],
                                  tab[(False, False)]])
                conf_csv.append(conf_rows[-1])
            prop_rows.append(row)
            prop_csv.append(csv)
    sec.blocks.append(Paragraph("Judged good: by the classifier (score at or above its threshold) and by physics "
                                "(the grasp held in the engine's lift-and-hold trial)."))
    sec.blocks.append(Table("dnn_proportions", "Proportion judged good, classifier and physics",
                            ["classifier", "grasps", "classifier good"] + [f"held in {e}" for e in engines],
                            prop_rows, note,
                            ["classifier", "grasps", "classifier_good", "classified"]
                            + [f"{e}_{x}" for e in engines for x in ("held", "valid")], prop_csv))
    fig = figures.dnn_chart(figdir, good, sorted({c.classifier for c in classified}), engines)
    if fig is not None:
        sec.blocks.append(fig)
    if engines:
        sec.blocks.append(Table("dnn_confusion", "Confusion matrices: classifier against physics",
                                ["classifier", "grasps", "engine", "good & held", "good & not held",
                                 "bad & held", "bad & not held"], conf_rows, note))
    else:
        sec.blocks.append(Paragraph("No `hold` measurement in the store: physics' side is missing."))
    return sec
