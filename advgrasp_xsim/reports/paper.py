"""Reproducing the method's tables: our Origin values per object against the published ones, per engine and
contact-geometry candidate, with the residuals that choose the `paper` profile's geometry.

Input is the measurement rows of benchmarks/bench_paper.py (one per engine, candidate, object, grasp and
metric). A cell is the mean over an object's suite grasps of the valid values (a search that hit its limit
enters at the limit, counted in `bounded`); an object without a valid value has no ratio. The residuals of a
(engine, candidate, gripper, metric) set: the median ratio ours / paper, how many objects lie within 15 %,
the median |log ratio| and Spearman's rho over objects. Only formats: it runs nothing.
"""

from __future__ import annotations

import csv
import html
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from advgrasp_xsim.protocols.measure import UNITS
from advgrasp_xsim.reports.benchmark.tables import PAPER_KEYS, find_paper_tables, load_paper_tables

LABELS = {"mingf": "MinGF", "maxlm": "MaxLM", "maxed": "MaxED"}
TABLE_OF = {"mingf": "table1", "maxlm": "table1", "maxed": "table2"}
WITHIN = 0.15
ENGINE_COLOURS = {"pybullet": "tab:blue", "mujoco": "tab:orange", "sapien": "tab:green"}


@dataclass(frozen=True)
class ObjectCell:
    engine: str
    candidate: str
    gripper: str
    metric: str
    object: str
    ours: float | None
    paper: float | None
    grasps: int
    bounded: int
    invalid: int

    @property
    def ratio(self) -> float | None:
        if self.ours is None or not self.paper:
            return None
        return self.ours / self.paper


@dataclass(frozen=True)
class Residuals:
    engine: str
    candidate: str
    gripper: str
    metric: str
    n: int
    median_ratio: float | None
    within: int
    median_abs_log: float | None
    spearman: float | None
    median_ours: float | None
    median_paper: float | None


@dataclass
class Comparison:
    cells: list[ObjectCell]
    residuals: list[Residuals] = field(default_factory=list)
    paper_source: str = ""

    def sets(self) -> list[tuple[str, str, str, str]]:
        return sorted({(c.engine, c.candidate, c.gripper, c.metric) for c in self.cells})

    def cells_of(self, engine: str, candidate: str, gripper: str, metric: str) -> list[ObjectCell]:
        return [c for c in self.cells if (c.engine, c.candidate, c.gripper, c.metric) == (engine, candidate,
                                                                                         gripper, metric)]

    def residual(self, engine: str, candidate: str, gripper: str, metric: str) -> Residuals | None:
        for r in self.residuals:
            if (r.engine, r.candidate, r.gripper, r.metric) == (engine, candidate, gripper, metric):
                return r
        return None

    def text(self) -> str:
        return "\n".join(residual_lines(self))


def _value(row: dict[str, Any]) -> tuple[float | None, bool]:
    """A row's value for the mean: the value, or a limit it reached (bounded), or None (invalid / error)."""
    if row.get("value") is not None:
        return float(row["value"]), False
    if row.get("bound") in (">", ">=", "<", "<=") and row.get("bound_value") is not None:
        return float(row["bound_value"]), True
    return None, False


def _spearman(xs: list[float], ys: list[float]) -> float | None:
    if len(xs) < 3 or len(set(xs)) < 2 or len(set(ys)) < 2:
        return None  # undefined for fewer than three points or a constant column
    from scipy.stats import spearmanr

    rho = spearmanr(xs, ys).statistic
    return None if rho is None or not math.isfinite(float(rho)) else float(rho)


def residuals_of(cells: list[ObjectCell]) -> Residuals:
    c0 = cells[0]
    pairs = [(c.ours, c.paper, c.ratio) for c in cells if c.ratio is not None and c.ratio > 0]
    ratios = [r for _, _, r in pairs]
    ours = [o for o, _, _ in pairs if o is not None]
    paper = [p for _, p, _ in pairs if p is not None]
    return Residuals(
        c0.engine, c0.candidate, c0.gripper, c0.metric, len(pairs),
        statistics.median(ratios) if ratios else None,
        sum(abs(r - 1.0) <= WITHIN for r in ratios),
        statistics.median(abs(math.log(r)) for r in ratios) if ratios else None,
        _spearman(ours, paper),
        statistics.median(ours) if ours else None,
        statistics.median(paper) if paper else None)


def build_comparison(rows: list[dict[str, Any]], paper_tables: dict[str, Any] | None = None) -> Comparison:
    """Per object cells and per set residuals from the benchmark's rows and the published tables."""
    src = find_paper_tables()
    tables = paper_tables if paper_tables is not None else load_paper_tables(src)
    groups: dict[tuple[str, str, str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["engine"], r["candidate"], r["gripper"], r["metric"], r["object"]), []).append(r)
    cells = []
    for (engine, cand, gripper, metric, obj), rs in sorted(groups.items()):
        vals = [_value(r) for r in rs]
        good = [v for v, _ in vals if v is not None]
        paper = None
        if tables is not None:
            paper = (tables.get(TABLE_OF[metric], {}).get(obj, {}).get(gripper, {})
                     .get(PAPER_KEYS[metric], {}).get("origin"))
        cells.append(ObjectCell(engine, cand, gripper, metric, obj, statistics.fmean(good) if good else None,
                                paper, len(good), sum(b for v, b in vals if v is not None),
                                sum(v is None for v, _ in vals)))
    comp = Comparison(cells, paper_source=(tables or {}).get("source", ""))
    comp.residuals = [residuals_of(comp.cells_of(*s)) for s in comp.sets()]
    return comp


def _f(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


RESIDUAL_HEADER = ("engine", "candidate", "gripper", "metric", "objects", "median ratio", "within 15 %",
                   "median abs log ratio", "Spearman rho", "median ours", "median paper")


def residual_row(r: Residuals) -> list[str]:
    return [r.engine, r.candidate, r.gripper, LABELS[r.metric], str(r.n), _f(r.median_ratio),
            f"{r.within}/{r.n}", _f(r.median_abs_log), _f(r.spearman), _f(r.median_ours), _f(r.median_paper)]


def residual_lines(comp: Comparison) -> list[str]:
    rows = [list(RESIDUAL_HEADER)] + [residual_row(r) for r in comp.residuals]
    widths = [max(len(row[i]) for row in rows) for i in range(len(RESIDUAL_HEADER))]
    return ["  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)) for row in rows]


def _md_table(header: list[str] | tuple[str, ...], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |"
                                                                             for r in rows]


def write_csv(comp: Comparison, path: Path) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["engine", "candidate", "gripper", "metric", "object", "ours", "paper", "ratio", "grasps",
                    "bounded", "invalid"])
        for c in comp.cells:
            w.writerow([c.engine, c.candidate, c.gripper, c.metric, c.object, _f(c.ours, 4), _f(c.paper, 4),
                        _f(c.ratio, 4), c.grasps, c.bounded, c.invalid])


def write_scatter(comp: Comparison, path: Path, candidate: str) -> None:
    """Ours against the paper's, per metric and gripper, one colour per engine, with the y = x line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(c.gripper, c.metric) for c in comp.cells if c.candidate == candidate})
    fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(4.2 * max(len(panels), 1), 4.0), squeeze=False)
    for ax, (gripper, metric) in zip(axes[0], panels, strict=False):
        top = 0.0
        for engine, colour in ENGINE_COLOURS.items():
            pts = [(c.paper, c.ours) for c in comp.cells_of(engine, candidate, gripper, metric)
                   if c.ours is not None and c.paper is not None]
            if pts:
                ax.scatter([p for p, _ in pts], [o for _, o in pts], s=18, color=colour, label=engine)
                top = max(top, *(max(p, o) for p, o in pts))
        ax.plot([0, top * 1.05], [0, top * 1.05], "k--", lw=0.8, label="y = x")
        ax.set_xlabel(f"paper Origin {LABELS[metric]} ({UNITS[metric]})")
        ax.set_ylabel(f"ours ({UNITS[metric]})")
        ax.set_title(f"{gripper.replace('_', '-')} {LABELS[metric]}, {candidate}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report_markdown(comp: Comparison, chosen: str, command: str, notes: list[str]) -> str:
    lines = ["# Reproducing the method's tables", "",
             f"Profile `paper` (contact mu 0.36: 0.6 on the fingers times 0.6 on the object, PyBullet's product "
             f"rule; gamma 0.3 m), fast mode, 1 kg / 50 N per finger; candidates point, pad and robotiq are its "
             f"contact geometries, `exact` is that profile (mu 0.6 at the contact, pads) for reference. Paper: "
             f"{comp.paper_source}.", "",
             f"Built by `{command}`.", "",
             "## Every candidate's residuals (per object: the mean over its suite grasps; ratio = ours / paper)", ""]
    lines += _md_table(RESIDUAL_HEADER, [residual_row(r) for r in comp.residuals])
    lines += ["", *notes, ""]
    lines += [f"## Per object, candidate `{chosen}`", "", "![scatter](scatter.png)", ""]
    hdr = ["engine", "gripper", "metric", "object", "ours", "paper", "ratio", "grasps (bounded, invalid)"]
    rows = [[c.engine, c.gripper, LABELS[c.metric], c.object, _f(c.ours), _f(c.paper), _f(c.ratio),
             f"{c.grasps} ({c.bounded}, {c.invalid})"] for c in comp.cells if c.candidate == chosen]
    lines += _md_table(hdr, rows)
    lines += ["", "All cells of all candidates: [comparison.csv](comparison.csv).", ""]
    return "\n".join(lines)


def report_html(markdown_text: str) -> str:
    """A plain page: the markdown's tables as HTML tables, paragraphs as paragraphs."""
    out = ["<!doctype html><html><head><meta charset='utf-8'><title>Reproducing the method's tables</title>",
           "<style>body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
           "td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}</style></head><body>"]
    in_table = False
    for line in markdown_text.splitlines():
        if line.startswith("|"):
            cells = [x.strip() for x in line.strip("|").split("|")]
            if all(set(x) <= {"-"} for x in cells):
                continue
            tag = "th" if not in_table else "td"
            if not in_table:
                out.append("<table>")
                in_table = True
            out.append("<tr>" + "".join(f"<{tag}>{html.escape(x)}</{tag}>" for x in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("!["):
            out.append("<img src='scatter.png' alt='ours against the paper'>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(comp: Comparison, out: Path, command: str, chosen: str = "point",
                 notes: list[str] | None = None) -> None:
    """REPORT.md, index.html, scatter.png and comparison.csv in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    md = report_markdown(comp, chosen, command, notes or [])
    (out / "REPORT.md").write_text(md)
    (out / "index.html").write_text(report_html(md))
    write_csv(comp, out / "comparison.csv")
    write_scatter(comp, out / "scatter.png", chosen)


def best_candidate(comp: Comparison, engine: str = "pybullet", gripper: str = "two_finger",
                   among: tuple[str, ...] | None = None) -> str | None:
    """The candidate (of `among`, default all) with the smallest mean over MaxLM and MinGF of the median
    |log ratio| (PyBullet, the engine of the method's tables); a candidate missing either metric is not ranked."""
    scores: dict[str, float] = {}
    for cand in sorted({c.candidate for c in comp.cells if among is None or c.candidate in among}):
        rs = [comp.residual(engine, cand, gripper, m) for m in ("maxlm", "mingf")]
        if all(r is not None and r.median_abs_log is not None for r in rs):
            scores[cand] = statistics.fmean(r.median_abs_log for r in rs if r is not None and r.median_abs_log
                                            is not None)
    return min(scores, key=scores.__getitem__) if scores else None


def _median_over(cells: list[ObjectCell], objects: set[str]) -> float | None:
    vals = [c.ours for c in cells if c.object in objects and c.ours is not None]
    return statistics.median(vals) if vals else None


def target_notes(comp: Comparison, candidate: str) -> list[str]:
    """The issue's targets for `candidate`, each met or not, with its figures; and the far objects."""
    notes = []
    ml = comp.residual("pybullet", candidate, "two_finger", "maxlm")
    gf = comp.residual("pybullet", candidate, "two_finger", "mingf")
    if ml is not None and ml.median_ratio is not None:
        ok = ml.within >= 14 and 0.9 <= ml.median_ratio <= 1.1
        notes.append(f"- Target (PyBullet two-finger MaxLM within 15 % on >= 14 of 20 objects, median ratio "
                     f"0.9-1.1): {'met' if ok else 'not met'}: {ml.within} of {ml.n} objects within 15 %, median "
                     f"ratio {ml.median_ratio:.2f}.")
    if gf is not None and gf.median_ratio is not None:
        ok = 0.8 <= gf.median_ratio <= 1.25
        notes.append(f"- Target (PyBullet two-finger MinGF median ratio 0.8-1.25): {'met' if ok else 'not met'}: "
                     f"median ratio {gf.median_ratio:.2f} over {gf.n} objects.")
    for metric in ("mingf", "maxlm"):
        pb = {c.object: c for c in comp.cells_of("pybullet", candidate, "two_finger", metric) if c.ours is not None}
        for engine in ("mujoco", "sapien"):
            other = [c for c in comp.cells_of(engine, candidate, "two_finger", metric) if c.ours is not None]
            common = {c.object for c in other} & set(pb)
            if not common:
                notes.append(f"- Target ({engine} within 10 % of PyBullet on the median Origin {LABELS[metric]}): "
                             f"not measured.")
                continue
            a, b = _median_over(list(pb.values()), common), _median_over(other, common)
            if a and b is not None:
                ok = abs(b / a - 1.0) <= 0.10
                notes.append(f"- Target ({engine} within 10 % of PyBullet on the median Origin {LABELS[metric]}): "
                             f"{'met' if ok else 'not met'}: {b:.2f} against {a:.2f} {UNITS[metric]} "
                             f"({b / a:.2f}) over the {len(common)} objects both measured.")
    for metric in ("maxlm", "mingf"):
        far = [c for c in comp.cells_of("pybullet", candidate, "two_finger", metric)
               if c.ratio is not None and c.ratio > 0 and abs(math.log(c.ratio)) > math.log(1.5)]
        if far:
            notes.append(f"- Far (PyBullet two-finger {LABELS[metric]}, ratio beyond 1.5x either way): "
                         + ", ".join(f"{c.object} {c.ratio:.2f}" for c in far) + ".")
    return notes
