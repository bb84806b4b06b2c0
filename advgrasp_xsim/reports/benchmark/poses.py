"""Pose robustness (`bench run --pose-samples K`): how much each measurement moves when the grasp pose is
perturbed by a few mm and a few degrees (runner.jobs.perturbed_grasp).

Every other section already uses the per-grasp median over the nominal and the perturbed poses (the index
replaces the value); this section shows the spread: per engine and metric, how many slots have samples, the
median width of their interquartile range and how often the nominal value lies outside it; every slot's
nominal value, quartiles and count are in the CSV.
"""

from __future__ import annotations

import statistics

from advgrasp_xsim.reports.benchmark.document import Paragraph, Section, Table, cells
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex, grasp_label
from advgrasp_xsim.reports.benchmark.verdicts import METRIC_LABELS, METRIC_UNITS
from advgrasp_xsim.runner.jobs import POSE_SIGMA_DEG, POSE_SIGMA_M


def pose_section(idx: BenchmarkIndex) -> Section | None:
    spread = idx.pose_spread
    if not spread:
        return None
    sec = Section("Pose robustness", "poses")
    sec.blocks.append(Paragraph(
        f"Each measurement was repeated under perturbed grasp poses (translation sigma {1000 * POSE_SIGMA_M:g} mm, "
        f"rotation sigma {POSE_SIGMA_DEG:g} degrees per axis); every section uses the per-grasp median over the "
        "nominal and the perturbed poses. The spread below is the interquartile range (IQR) over those poses."))
    rows, full = [], []
    for e in idx.engines:
        for metric in ("mingf", "maxlm", "maxed"):
            slots = {k: v for k, v in spread.items() if k[2] == e and k[3] == metric}
            if not slots:
                continue
            widths = [q3 - q1 for _, q1, _, q3, _ in slots.values()]
            outside = sum(nom is not None and not q1 <= nom <= q3 for nom, q1, _, q3, _ in slots.values())
            rows.append([e, METRIC_LABELS[metric], len(slots), f"{statistics.median(widths):.2f}",
                         f"{outside}/{len(slots)}", max(n for *_, n in slots.values())])
    for (key, variant, e, metric), (nom, q1, med, q3, n) in sorted(spread.items()):
        full.append([grasp_label(key), variant, e, metric, METRIC_UNITS[metric], nom, q1, med, q3, n])
    sec.blocks.append(Table("poses", "Spread under perturbed poses, per engine and metric",
                            ["engine", "metric", "measurements", "median IQR", "nominal outside the IQR",
                             "poses each (max)"], cells(rows),
                            "Units: the metric's (MinGF N, MaxLM kg, MaxED N); every slot in tables/poses.csv.",
                            ["grasp", "variant", "engine", "metric", "unit", "nominal", "q1", "median", "q3",
                             "poses"], full))
    return sec
