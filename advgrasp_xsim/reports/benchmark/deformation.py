"""Deformation and cost: Chamfer, Hausdorff and l2 per object and method (the paper's bar chart),
and each attack's evaluations and seconds, as the attack records hold them (metres in the store, shown in mm).
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from advgrasp_xsim.reports.benchmark import figures
from advgrasp_xsim.reports.benchmark.document import Paragraph, Section, Table, cells
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex, grasp_label, grasp_key


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{1000.0 * x:.2f}"


def deformation_section(idx: BenchmarkIndex, figdir: Path) -> Section:
    sec = Section("Deformation and attack cost", "deformation")
    attacks = idx.done_attacks()
    if not attacks:
        sec.blocks.append(Paragraph("No finished attack in the store yet."))
        return sec
    rows: list[dict[str, Any]] = [{"object": a.grasp.object, "method": a.method, "chamfer_m": a.chamfer_m,
                                   "hausdorff_m": a.hausdorff_m, "l2_m": a.l2_m} for a in attacks]
    methods = [m for m in idx.methods if any(a.method == m for a in attacks)]
    fig = figures.deformation_chart(figdir, rows, methods)
    if fig is not None:
        sec.blocks.append(fig)
    summary, csv_summary = [], []
    for obj in sorted({a.grasp.object for a in attacks}):
        for m in methods:
            group = [a for a in attacks if a.grasp.object == obj and a.method == m]
            if not group:
                continue

            def mean(field: str) -> float | None:
                vals = [getattr(a, field) for a in group if getattr(a, field) is not None]  # noqa: B023 - called at once, in this iteration
                return statistics.fmean(vals) if vals else None

            vals = [mean(f) for f in ("chamfer_m", "hausdorff_m", "l2_m", "evaluations", "seconds")]
            summary.append([obj, m, len(group), _mm(vals[0]), _mm(vals[1]), _mm(vals[2]),
                            "—" if vals[3] is None else f"{vals[3]:.0f}", "—" if vals[4] is None else f"{vals[4]:.1f}"])
            csv_summary.append([obj, m, len(group)] + vals)
    note = "Units: Chamfer, Hausdorff, l2 mm (store: m); time s."
    sec.blocks.append(Table("deformation", "Deformation per object and method (mean over attacked grasps)",
                            ["object", "method", "attacks", "Chamfer (mm)", "Hausdorff (mm)", "l2 (mm)",
                             "evaluations", "seconds"], cells(summary), note,
                            ["object", "method", "attacks", "chamfer_m", "hausdorff_m", "l2_m", "evaluations",
                             "seconds"], csv_summary))
    per, csv_per = [], []

    def sec_text(x: float | None) -> str:
        return "—" if x is None else f"{x:.1f}"

    for a in attacks:
        job_s, cpu_s = a.job_seconds, a.cpu_seconds
        per.append([grasp_label(grasp_key(a)), a.method, a.seed, _mm(a.chamfer_m), _mm(a.hausdorff_m), _mm(a.l2_m),
                    "—" if a.evaluations is None else a.evaluations, sec_text(a.seconds), sec_text(job_s),
                    sec_text(cpu_s)])
        csv_per.append([a.grasp.object, a.grasp.family, a.grasp.rank, a.method, a.seed, a.chamfer_m, a.hausdorff_m,
                        a.l2_m, a.diagonal_m, a.evaluations, a.seconds, job_s, cpu_s])
    sec.blocks.append(Table("attacks", "Each attack: deformation, evaluations and seconds (the attack's own time; "
                                       "the whole job's wall and CPU time in its worker)",
                            ["grasp", "method", "seed", "Chamfer (mm)", "Hausdorff (mm)", "l2 (mm)", "evaluations",
                             "attack s", "job s", "CPU s"], cells(per), note,
                            ["object", "family", "rank", "method", "seed", "chamfer_m", "hausdorff_m", "l2_m",
                             "diagonal_m", "evaluations", "seconds", "job_seconds", "cpu_seconds"], csv_per))
    return sec
