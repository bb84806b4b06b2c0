"""The paper's Table 1 (MinGF N, MaxLM kg) and Table 2 (MaxED N): per engine, for the engines' median and for
the paper's published values.

Shown narrow, one table per metric and gripper: a row per object and variant, a column per engine, the median
and the paper. The paper's own layout (a row per object; for two-finger and three-finger grasps, columns
Origin, ALC, AGS, AdvGrasp; 17 columns) is written as CSV per set. A cell is the mean over the object's suite
grasps of the store's values (a bound entered at its bound value, marked *), with the number of grasps in
brackets. The engines' median set takes, for each grasp, the median over the engines
that measured it, then the mean over grasps. As in the paper the strongest attack of each cell group is bold:
the largest MinGF (the largest increase over the same origin), the smallest MaxLM or MaxED.
"""

from __future__ import annotations

import json
import os
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from advgrasp_xsim.reports.benchmark.document import Cell, Paragraph, Section, Table
from advgrasp_xsim.reports.benchmark.store_index import GRIPPERS, BenchmarkIndex
from advgrasp_xsim.reports.benchmark.verdicts import ATTACK_DIRECTION, METRIC_LABELS, METRIC_UNITS, effective_value
from advgrasp_xsim.runner.records import VARIANTS

TABLE_METRICS: dict[str, tuple[str, ...]] = {"table1": ("mingf", "maxlm"), "table2": ("maxed",)}
TABLE_TITLES = {"table1": "Table 1 (counteracting gravity): MinGF in N, MaxLM in kg",
                "table2": "Table 2 (resisting external forces): MaxED in N"}
PAPER_KEYS = {"mingf": "mingf_n", "maxlm": "maxlm_kg", "maxed": "maxed_n"}
VARIANT_LABELS = {"origin": "Origin", "alc": "ALC", "ags": "AGS", "advgrasp": "AdvGrasp"}
GRIPPER_LABELS = {"two_finger": "two-finger", "three_finger": "three-finger"}
MEDIAN = "median"
PAPER_CITATION = ("AdvGrasp (IJCAI 2025), Table 1 (counteracting gravity) and Table 2 (resisting external "
                  "forces): PyBullet, Robotiq 2F-85 and 3-finger grippers, mu 0.6, gamma 0.3, 1 kg, 50 N per "
                  "finger, over the paper's own benchmark grasps (not published), so reference values to compare "
                  "with, not expected results for these grasps")


@dataclass(frozen=True)
class CellValue:
    mean: float | None
    n: int
    bounded: bool = False


def find_paper_tables(explicit: Path | None = None) -> Path | None:
    """--paper-tables, else $ADVGRASP_PAPER_TABLES, else shared/paper/advgrasp_tables.json beside the repo."""
    if explicit is not None:
        return explicit
    env = os.environ.get("ADVGRASP_PAPER_TABLES")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[3]
    for parent in repo.parents:
        cand = parent / "shared" / "paper" / "advgrasp_tables.json"
        if cand.is_file():
            return cand
    return None


def load_paper_tables(path: Path | None) -> dict[str, Any] | None:
    if path is None or not path.is_file():
        return None
    with open(path) as f:
        return json.load(f)


def engine_cell(idx: BenchmarkIndex, obj: str, gripper: str, variant: str, metric: str,
                engine: str) -> CellValue:
    """Mean over the object's grasps of one engine's values."""
    vals: list[float] = []
    bounded = False
    for key in idx.grasps(obj, gripper):
        rec = idx.measurement(key, variant, engine, metric)
        v = effective_value(rec)
        if v is not None:
            vals.append(v)
            bounded |= rec is not None and rec.value is None
    return CellValue(statistics.fmean(vals) if vals else None, len(vals), bounded)


def median_cell(idx: BenchmarkIndex, obj: str, gripper: str, variant: str, metric: str,
                engines: list[str]) -> CellValue:
    """Mean over the object's grasps of the per-grasp median over engines."""
    vals: list[float] = []
    bounded = False
    for key in idx.grasps(obj, gripper):
        per = []
        for e in engines:
            rec = idx.measurement(key, variant, e, metric)
            v = effective_value(rec)
            if v is not None:
                per.append(v)
                bounded |= rec is not None and rec.value is None
        if per:
            vals.append(statistics.median(per))
    return CellValue(statistics.fmean(vals) if vals else None, len(vals), bounded)


def strongest(metric: str, values: dict[str, float | None]) -> set[str]:
    """The attack(s) with the largest MinGF / smallest MaxLM or MaxED among those with a value (ties: all)."""
    attacks = {k: v for k, v in values.items() if k != "origin" and v is not None}
    if not attacks:
        return set()
    sign = ATTACK_DIRECTION[metric]
    best = max(sign * v for v in attacks.values())
    return {k for k, v in attacks.items() if abs(sign * v - best) <= 1e-9 * max(1.0, abs(best))}


def _fmt(metric: str, c: CellValue) -> str:
    if c.mean is None:
        return "—"
    digits = 1 if metric == "maxed" else 2
    return f"{c.mean:.{digits}f}{'*' if c.bounded else ''} ({c.n})"


def _set_table(idx: BenchmarkIndex, which: str, set_name: str, cells: dict[tuple[str, str, str, str], CellValue],
               variants: list[str], paper: bool = False) -> Table:
    metrics = TABLE_METRICS[which]
    header = ["object"]
    groups: list[tuple[str, int]] = [("", 1)]
    for g in GRIPPERS:
        for m in metrics:
            groups.append((f"{GRIPPER_LABELS[g]} {METRIC_LABELS[m]} ({METRIC_UNITS[m]})", len(variants)))
            header += [VARIANT_LABELS[v] for v in variants]
    objects = sorted({k[0] for k in cells})
    rows: list[list[Cell]] = []
    csv_rows: list[list[object]] = []
    for obj in objects:
        row = [Cell(obj)]
        for g in GRIPPERS:
            for m in metrics:
                vals = {v: cells[(obj, g, m, v)].mean if (obj, g, m, v) in cells else None for v in variants}
                best = strongest(m, vals)
                for v in variants:
                    c = cells.get((obj, g, m, v), CellValue(None, 0))
                    text = _fmt(m, c) if not paper else ("—" if c.mean is None else f"{c.mean:.1f}")
                    row.append(Cell(text, bold=(v in best)))
                    if (obj, g, m, v) in cells:
                        csv_rows.append([set_name, obj, g, m, METRIC_UNITS[m], v, c.mean, c.n, c.bounded,
                                         v in best])
        rows.append(row)
    units = ", ".join(f"{METRIC_LABELS[m]} {METRIC_UNITS[m]}" for m in metrics)
    if paper:
        note = f"Units: {units}. Source: {PAPER_CITATION}."
        caption = f"{TABLE_TITLES[which]}: the paper's published values"
    else:
        what = "the median over engines" if set_name == MEDIAN else set_name
        note = ("Each cell: mean over the object's suite grasps (number of grasps); * includes values known only "
                f"as a bound, entered at the bound; bold: the strongest attack of the group. Units: {units}.")
        caption = f"{TABLE_TITLES[which]}: {what}"
    return Table(name=f"{which}_{set_name}", caption=caption, header=header, rows=rows, note=note,
                 group_header=groups, hidden=True,
                 csv_header=["set", "object", "gripper", "metric", "unit", "variant", "mean", "n", "bounded",
                             "strongest"],
                 csv_rows=csv_rows)


def _narrow(which: str, metric: str, gripper: str, sets: dict[str, dict[tuple[str, str, str, str], CellValue]],
            variants: list[str]) -> Table | None:
    """One metric and gripper: a row per object and variant, a column per set (engines, median, paper)."""
    names = [n for n, cells in sets.items() if any(k[1] == gripper and k[2] == metric for k in cells)]
    objects = sorted({k[0] for n in names for k in sets[n] if k[1] == gripper and k[2] == metric
                      and sets[n][k].mean is not None})
    rows: list[list[Cell]] = []
    for obj in objects:
        if not any((obj, gripper, metric, v) in sets[n] and sets[n][(obj, gripper, metric, v)].mean is not None
                   for n in names if n != "paper" for v in variants):
            continue
        best = {n: strongest(metric, {v: sets[n].get((obj, gripper, metric, v), CellValue(None, 0)).mean
                                      for v in variants}) for n in names}
        for v in variants:
            if all(sets[n].get((obj, gripper, metric, v), CellValue(None, 0)).mean is None for n in names):
                continue
            row = [Cell(obj), Cell(VARIANT_LABELS[v])]
            for n in names:
                c = sets[n].get((obj, gripper, metric, v), CellValue(None, 0))
                text = ("—" if c.mean is None else f"{c.mean:.1f}") if n == "paper" else _fmt(metric, c)
                row.append(Cell(text, bold=v in best[n]))
            rows.append(row)
    if not rows:
        return None
    unit = METRIC_UNITS[metric]
    return Table(f"{which}_{metric}_{gripper}", f"{TABLE_TITLES[which].split(':')[0]}: {GRIPPER_LABELS[gripper]} "
                                                f"{METRIC_LABELS[metric]} ({unit})",
                 ["object", "variant"] + [("engines' median" if n == MEDIAN else n) for n in names], rows,
                 f"Units: {METRIC_LABELS[metric]} {unit}. Each cell: mean over the object's suite grasps (number of "
                 "grasps); * includes values known only as a bound; bold: the strongest attack of the object. The "
                 f"paper's 17-column layout: tables/{which}_<engine>.csv.", csv=False)


def paper_section(idx: BenchmarkIndex, paper: dict[str, Any] | None, paper_path: Path | None) -> Section:
    """Section 1: Table 1 and Table 2 per engine, for the median, and the paper's reference values."""
    sec = Section("The paper's tables, per engine", "tables")
    engines = idx.measured_engines
    variants = [v for v in VARIANTS if v == "origin" or v in idx.methods]
    sec.blocks.append(Paragraph(
        "The paper's Table 1 and Table 2, a table per metric and gripper. Engines measured: "
        + (", ".join(engines) or "none")
        + ". Grasps are grouped by gripper (two-finger: dexnet and graspnet families; three-finger: gendex)."))
    for which, metrics in TABLE_METRICS.items():
        if not any(m in idx.metrics for m in metrics):
            sec.blocks.append(Paragraph(f"{TABLE_TITLES[which]}: no measurement of "
                                        f"{' or '.join(METRIC_LABELS[m] for m in metrics)} in the store."))
            continue
        sets: dict[str, dict[tuple[str, str, str, str], CellValue]] = {}
        for e in engines + ([MEDIAN] if len(engines) > 1 else []):
            cells: dict[tuple[str, str, str, str], CellValue] = {}
            for obj in idx.objects:
                for g in GRIPPERS:
                    if not idx.grasps(obj, g):
                        continue
                    for m in metrics:
                        for v in variants:
                            cells[(obj, g, m, v)] = (median_cell(idx, obj, g, v, m, engines) if e == MEDIAN
                                                     else engine_cell(idx, obj, g, v, m, e))
            sets[e] = cells
            sec.blocks.append(_set_table(idx, which, e, cells, variants))
        if paper is not None and which in paper:
            cells = {}
            for obj in sorted(set(idx.objects) | set(idx.expected("objects", ()))):
                for g in GRIPPERS:
                    for m in metrics:
                        for v in VARIANTS:
                            val = paper[which].get(obj, {}).get(g, {}).get(PAPER_KEYS[m], {}).get(v)
                            if val is not None:
                                cells[(obj, g, m, v)] = CellValue(float(val), 1)
            if cells:
                sets["paper"] = {k: c for k, c in cells.items() if k[3] in variants}
                sec.blocks.append(_set_table(idx, which, "paper", cells, list(VARIANTS), paper=True))
        for metric in metrics:
            for g in GRIPPERS:
                t = _narrow(which, metric, g, sets, variants)
                if t is not None:
                    sec.blocks.append(t)
    if paper is None:
        where = f" ({paper_path} not found)" if paper_path is not None else ""
        sec.blocks.append(Paragraph("The paper's published values are absent: pass --paper-tables or set "
                                    f"ADVGRASP_PAPER_TABLES{where}."))
    else:
        sec.blocks.append(Paragraph(f"Reference values: {PAPER_CITATION}."))
    return sec
