"""DNN vs physics: how a learned grasp classifier and the engines judge the original and the adversarial grasps.

The classifier's judgement is ClassifierRecord.good (score >= its threshold); physics' is the `hold`
measurement's `held` in each engine (one trial with 1 kg at the `--hold-force` grip, by default 1.25 x the
original's MinGF in the same engine: the grip that lifts the original; bad beyond 0.03 m or 10 degrees). Per
classifier, engine and grasp group (the originals, each method's adversarial grasps): the proportion judged
good by each with its Wilson interval, the confusion counts and Cohen's kappa between classifier and physics,
over the grasps both judged. Computed once (`dnn_stats`), then rendered.
"""

from __future__ import annotations

from dataclasses import dataclass

from advgrasp_xsim.reports.benchmark.confidence import Rate, wilson
from advgrasp_xsim.reports.benchmark.document import Paragraph, Section, Table, cells
from advgrasp_xsim.reports.benchmark.kappa import cohen_kappa
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex

HOLD_NOTE = "hold: 1 kg at the grip of the hold-force rule, bad beyond 0.03 m or 10 degrees"


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} ({100.0 * k / n:.0f} %)" if n else "—"


@dataclass(frozen=True)
class Judged:
    """One classifier, engine and group: the grasps both judged."""

    classifier: str
    engine: str
    group: str  # "original" or a method
    classifier_good: Rate
    held: Rate
    confusion: tuple[int, int, int, int]  # good & held, good & not held, bad & held, bad & not held
    kappa: float | None


@dataclass
class DnnStats:
    classifiers: list[str]
    engines: list[str]
    groups: list[str]
    rows: list[Judged]
    rules: list[str]  # the hold-force rules of the store's hold records
    classified: int

    def get(self, classifier: str, engine: str, group: str) -> Judged | None:
        return next((r for r in self.rows if (r.classifier, r.engine, r.group) == (classifier, engine, group)), None)


def hold_rules(idx: BenchmarkIndex) -> list[str]:
    """The hold-force rules the store's hold records were measured with ('50' for records before the rule)."""
    return sorted({m.hold_force or "50" for m in idx.data.measurements if m.metric == "hold"})


def dnn_stats(idx: BenchmarkIndex) -> DnnStats:
    classified = [c for c in idx.classifications.values() if c.status == "done" and c.good is not None]
    holds = {(k[0], k[1], k[2]): m for k, m in idx.measurements.items() if k[3] == "hold"}
    engines = sorted({k[2] for k in holds}, key=lambda e: idx.engines.index(e) if e in idx.engines else 99)
    classifiers = sorted({c.classifier for c in classified})
    groups = ["original"] + [m for m in idx.methods if any(c.variant == m for c in classified)]
    rows: list[Judged] = []
    for clf in classifiers:
        for e in engines:
            for g in groups:
                variant = "origin" if g == "original" else g
                pairs = []
                for c in classified:
                    if c.classifier != clf or c.variant != variant:
                        continue
                    h = holds.get(((c.grasp.object, c.grasp.family, c.grasp.rank), c.variant, e))
                    if h is not None and h.status == "done" and h.held is not None:
                        pairs.append((bool(c.good), bool(h.held)))
                if not pairs:
                    continue
                conf = tuple(sum(p == q for p in pairs) for q in ((True, True), (True, False), (False, True),
                                                                  (False, False)))
                rows.append(Judged(clf, e, g, wilson(sum(p[0] for p in pairs), len(pairs)),
                                   wilson(sum(p[1] for p in pairs), len(pairs)), conf,  # type: ignore[arg-type]
                                   cohen_kappa([p[0] for p in pairs], [p[1] for p in pairs])))
    return DnnStats(classifiers, engines, groups, rows, hold_rules(idx), len(classified))


def _physics_only(idx: BenchmarkIndex, engines: list[str], note: str) -> Table:
    """Held proportions of the original and the adversarial grasps per engine (no classifier to compare)."""
    holds = {(k[0], k[1], k[2]): m for k, m in idx.measurements.items() if k[3] == "hold"}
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
                 ["grasps"] + [f"held in {e}" for e in engines], cells(rows), note,
                 ["grasps"] + [f"{e}_{x}" for e in engines for x in ("held", "valid")], csv_rows)


def _kappa(k: float | None) -> str:
    return "—" if k is None else f"{round(k, 2) + 0.0:.2f}"


def dnn_section(idx: BenchmarkIndex, ds: DnnStats) -> Section | None:
    """The tables behind the DNN-vs-physics answer; None when the store has neither classifier nor hold records."""
    rules = ", ".join(ds.rules) or "none"
    note = f"Counts of grasps; {HOLD_NOTE}; hold-force rule of these records: {rules}."
    if not idx.data.classifications and not ds.engines:
        return None
    sec = Section("DNN vs physics", "dnn")
    if not idx.data.classifications:
        sec.blocks.append(Paragraph("No classifier records in the store (bench run --classifier adds them): "
                                    "physics' side only."))
        sec.blocks.append(_physics_only(idx, ds.engines, note))
        return sec
    if not ds.classified:
        sec.blocks.append(Paragraph(f"{len(idx.data.classifications)} classifier records, none finished."))
        return sec
    if not ds.engines:
        sec.blocks.append(Paragraph("No `hold` measurement in the store: physics' side is missing."))
        return sec
    if not ds.rows:
        sec.blocks.append(Paragraph("No grasp has both a classifier judgement and a valid hold trial yet."))
        return sec
    sec.blocks.append(Paragraph(
        f"Judged good: by the classifier (score at or above its threshold) and by physics (the grasp held in the "
        f"engine's lift-and-hold trial; hold-force rule {rules}), over the grasps both judged, with 95 % Wilson "
        "intervals; Cohen's kappa between the two judges ('—': undefined, one judge gave one answer only)."))
    prop = [[r.classifier, r.engine, r.group, r.classifier_good.text(), r.held.text(), _kappa(r.kappa)]
            for r in ds.rows]
    prop_csv = [[r.classifier, r.engine, r.group, r.classifier_good.k, r.held.k, r.held.n, r.classifier_good.low,
                 r.classifier_good.high, r.held.low, r.held.high, r.kappa, *r.confusion] for r in ds.rows]
    sec.blocks.append(Table("dnn_proportions", "Proportion judged good, classifier and physics, per engine and "
                                               "grasp group",
                            ["classifier", "engine", "grasps", "classifier good (95 % CI)", "physics held (95 % CI)",
                             "Cohen's kappa"], cells(prop), note,
                            ["classifier", "engine", "grasps", "classifier_good", "held", "judged",
                             "classifier_low", "classifier_high", "held_low", "held_high", "cohen_kappa",
                             "good_held", "good_not_held", "bad_held", "bad_not_held"], prop_csv))
    sec.blocks.append(Table("dnn_confusion", "Confusion counts: classifier against physics",
                            ["classifier", "engine", "grasps", "good & held", "good & not held", "bad & held",
                             "bad & not held"],
                            cells([r.classifier, r.engine, r.group, *r.confusion] for r in ds.rows), note))
    return sec
