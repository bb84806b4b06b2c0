"""A robustness card per adversarial object (object, grasp, method).

Per engine and metric: the original's and the adversarial object's value, the change, the noise band (two
protocol steps) and the verdict; the analytic prediction (LC and GS before and after, and the analytic value of
each metric); the deformation (Chamfer, Hausdorff, l2 in mm and relative to the bounding-box diagonal); the
attack's evaluations and seconds; and the picture of both shapes with the grasp's contacts.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import trimesh

from advgrasp_xsim.reports.benchmark import figures
from advgrasp_xsim.reports.benchmark.document import Block, Details, Paragraph, Section, Table, cells
from advgrasp_xsim.reports.benchmark.outcomes import Outcome
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex, GraspKey, grasp_label
from advgrasp_xsim.reports.benchmark.verdicts import METRIC_LABELS, METRIC_UNITS, display_value
from advgrasp_xsim.runner.records import AttackRecord

MeshLoader = Callable[[str], "trimesh.Trimesh | None"]
CARD_HEADER = ["metric", "engine", "original", "adversarial", "change", "noise band", "verdict"]


def _num(x: float | None, fmt: str = "{:.4f}") -> str:
    return "—" if x is None else fmt.format(x)


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{1000.0 * x:.2f} mm"


def attack_summary(a: AttackRecord | None) -> str:
    if a is None:
        return "No attack record in the store (its measurements are listed below)."
    if a.status != "done":
        return f"Attack {a.status}" + (f": {a.reason}" if a.reason else "") + "."
    rel = ""
    if a.diagonal_m:
        rel = " (relative to the {:.1f} mm diagonal: Chamfer {}, Hausdorff {}, l2 {})".format(
            1000.0 * a.diagonal_m, *(_num(None if v is None else v / a.diagonal_m) for v in
                                     (a.chamfer_m, a.hausdorff_m, a.l2_m)))
    return (f"Analytic: LC {_num(a.lc_before)} → {_num(a.lc_after)}, GS {_num(a.gs_before)} → {_num(a.gs_after)} "
            f"(dimensionless). Deformation: Chamfer {_mm(a.chamfer_m)}, Hausdorff {_mm(a.hausdorff_m)}, "
            f"l2 {_mm(a.l2_m)}{rel}. {a.evaluations if a.evaluations is not None else '—'} evaluations in "
            f"{_num(a.seconds, '{:.1f}')} s; seed {a.seed}, settings {a.settings_hash[:12]}.")


def _slug(key: GraspKey, method: str) -> str:
    return f"{key[0]}_{key[1]}_{key[2]}_{method}".replace("/", "_").replace(" ", "_")


def card_rows(outs: list[Outcome]) -> list[list[object]]:
    rows: list[list[object]] = []
    for o in outs:
        unit = METRIC_UNITS[o.metric]
        for e, c in o.engines.items():
            change = "—" if c.change is None else f"{c.change:+.2f}{' (bounded)' if c.bounded else ''}"
            rows.append([f"{METRIC_LABELS[o.metric]} ({unit})", e, display_value(c.origin),
                         display_value(c.adversarial), change, f"±{c.band:.2f}", c.verdict.value])
        a = o.analytic
        if a is not None and (a.origin is not None or a.adversarial is not None):
            rows.append([f"{METRIC_LABELS[o.metric]} ({unit})", "analytic", _num(a.origin, "{:.2f}"),
                         _num(a.adversarial, "{:.2f}"), "—" if a.change is None else f"{a.change:+.2f}", "",
                         a.verdict.value])
    return rows


def _origin_mesh(origin_shas: dict[str, str], obj: str, load: MeshLoader) -> trimesh.Trimesh | None:
    sha = origin_shas.get(obj)
    return load(sha) if sha else None


def cards_section(idx: BenchmarkIndex, outs: list[Outcome], figdir: Path, load: MeshLoader,
                  origin_shas: dict[str, str], shape_svg: bool = True) -> Section:
    sec = Section("Robustness cards", "cards")
    groups: dict[tuple[GraspKey, str], list[Outcome]] = {}
    for o in outs:
        groups.setdefault((o.grasp, o.method), []).append(o)
    if not groups:
        sec.blocks.append(Paragraph("No adversarial object in the store yet."))
        return sec
    sec.blocks.append(Paragraph(
        "One card per adversarial object (object, grasp, method). Change = adversarial − original in the "
        "metric's unit; a change within the noise band (two steps of the protocol's grid) is 'no effect'. "
        "Values shown as '>x' or '<x' are bounds from the protocol (e.g. above the force cap), compared at the "
        "bound. Pictures are missing where a mesh is not in the store's mesh folder."))
    units = "MinGF N, MaxLM kg, MaxED N, LC and GS dimensionless, deformation mm"
    note = f"Units: {units}."
    pictures = missing_pictures = 0
    all_rows: list[list[object]] = []
    cache: dict[str, trimesh.Trimesh | None] = {}

    def cached(sha: str) -> trimesh.Trimesh | None:
        if sha not in cache:
            cache[sha] = load(sha)
        return cache[sha]

    for (key, method), group in groups.items():
        a = idx.attack(key, method)
        title = f"{grasp_label(key)}, {method}"
        blocks: list[Block] = [Paragraph(attack_summary(a))]
        rows = card_rows(group)
        all_rows += [[key[0], key[1], key[2], method] + r for r in rows]
        if rows:
            blocks.append(Table(f"card_{_slug(key, method)}", f"{title}: per engine", CARD_HEADER, cells(rows), note,
                                csv=False))
        else:
            blocks.append(Paragraph("No measurement of this adversarial object yet."))
        fig = None
        if a is not None and a.status == "done" and a.mesh_sha256:
            fig = figures.shape_figure(figdir, f"shape_{_slug(key, method)}", title,
                                       _origin_mesh(origin_shas, key[0], cached), cached(a.mesh_sha256),
                                       a.result.get("contacts_before"), a.result.get("contacts_after"),
                                       svg=shape_svg)
        if fig is not None:
            blocks.append(fig)
            pictures += 1
        elif a is not None and a.status == "done":
            missing_pictures += 1
        sec.blocks.append(Details(title, blocks))
    if missing_pictures:
        sec.blocks.insert(1, Paragraph(f"{missing_pictures} card(s) have no picture: the original or the "
                                       "adversarial mesh is not in the store's mesh folder."))
    sec.blocks.append(Table("robustness_cards", "All cards' rows", ["object", "family", "rank", "method"]
                            + CARD_HEADER, cells(all_rows), note, hidden=True))
    return sec
