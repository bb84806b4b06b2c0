"""Build the cross-engine robustness report from one BenchmarkData and write it atomically.

`build_document` is a pure function of the records, a mesh loader (sha256 -> trimesh.Trimesh or None) and the
paper's tables; it writes figures into the folder it is given. The page's order: the answers (a figure and a
sentence per question) first, then the tables, the robustness cards (folded) and an appendix with the
provenance, said once. `write_report` builds into a temporary folder
beside the output, writes index.html, REPORT.md, figures/ and tables/, then renames it into place, so a reader
never sees half a report and a failed build leaves the previous one untouched.
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import trimesh

from advgrasp_xsim import __version__
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import publish_dir
from advgrasp_xsim.reports.benchmark.answers import (agreement_answer, dnn_answer, reproduction_answer,
                                                     success_answer, survival_answer)
from advgrasp_xsim.reports.benchmark.cards import cards_section
from advgrasp_xsim.reports.benchmark.deformation import deformation_section
from advgrasp_xsim.reports.benchmark.dnn import dnn_section, dnn_stats
from advgrasp_xsim.reports.benchmark.document import (DEFAULT_TITLE, Block, Document, ListBlock, Paragraph, Section,
                                                      Table, cells)
from advgrasp_xsim.reports.benchmark.html import render_html
from advgrasp_xsim.reports.benchmark.markdown import render_markdown
from advgrasp_xsim.reports.benchmark.outcomes import outcomes
from advgrasp_xsim.reports.benchmark.poses import pose_section
from advgrasp_xsim.reports.benchmark.provenance import provenance_items
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex
from advgrasp_xsim.reports.benchmark.tables import find_paper_tables, load_paper_tables, paper_section
from advgrasp_xsim.reports.benchmark.transfer import transfer_section, transfer_stats
from advgrasp_xsim.runner.records import (AttackRecord, BenchmarkData, ClassifierRecord, JobStatus,
                                          MeasurementRecord)

MeshLoader = Callable[[str], "trimesh.Trimesh | None"]
def store_mesh_loader(folder: Path) -> MeshLoader:
    """sha -> mesh from `<folder>/<sha>.obj` (the store's mesh folder, runner.store.mesh_path); None if absent."""
    folder = Path(folder)

    def load(sha: str) -> trimesh.Trimesh | None:
        p = folder / f"{sha}.obj"
        if not p.is_file():
            return None
        mesh = trimesh.load(p, file_type="obj", force="mesh", process=False)
        return mesh if isinstance(mesh, trimesh.Trimesh) else None

    return load


def _flat(settings: dict[str, Any], prefix: str = "") -> list[str]:
    """Run settings as 'key=value' items: nested dicts dotted, lists comma-joined, None left out."""
    out: list[str] = []
    for k, v in sorted(settings.items()):
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flat(v, name + ".") if v else []
        elif isinstance(v, (list, tuple)):
            out.append(f"{name}={','.join(str(x) for x in v)}")
        elif v is not None:
            out.append(f"{name}={v}")
    return out


def _status_line(idx: BenchmarkIndex) -> Paragraph:
    """One line under the title: how complete the store is; the details are in the appendix."""
    d = idx.data
    unfinished = d.jobs_by_status.get("pending", 0) + d.jobs_by_status.get("running", 0)
    records: list[AttackRecord | MeasurementRecord | ClassifierRecord] = [*d.attacks, *d.measurements,
                                                                          *d.classifications]
    unusable = sum(1 for r in records if r.status in ("failed", "invalid", "unreachable"))
    n = (f"{len(d.attacks)} attacks, {len(d.measurements)} measurements, {len(d.classifications)} classifier "
         f"records")
    if unfinished:
        head = f"Partial store ({unfinished} jobs unfinished), the report shows what is there: {n}"
    else:
        head = f"Every job the store knows of is finished: {n}"
    tail = f"; {unusable} not usable as results (see the appendix)." if unusable else "."
    if idx.pose_spread:
        most = max(x[4] for x in idx.pose_spread.values())
        tail += f" Values are per-grasp medians over up to {most} grasp poses (see Pose robustness)."
    return Paragraph(head + tail)


def _appendix(idx: BenchmarkIndex, store_label: str) -> Section:
    """Provenance once, the store's status counts, what is missing and why records failed."""
    d = idx.data
    sec = Section("Appendix: provenance and store status", "appendix")
    m_status = Counter(m.status for m in d.measurements)
    a_status = Counter(a.status for a in d.attacks)
    # "unreachable" (the articulated hand cannot execute the grasp) only has a column where it occurs
    status_columns: tuple[JobStatus, ...] = ("done", "invalid", "failed") + (
        ("unreachable",) if m_status.get("unreachable") or d.jobs_by_status.get("unreachable") else ())
    rows: list[list[object]] = []
    for kind, counts in (("attacks", a_status), ("measurements", m_status),
                         ("classifications", Counter(c.status for c in d.classifications))):
        rows.append([kind] + [counts.get(s, 0) for s in status_columns])
    if d.jobs_by_status:
        rows.append(["all jobs (store)"] + [d.jobs_by_status.get(s, 0) for s in status_columns])
    header = ["records", *status_columns]
    if d.jobs_by_status:
        header.append("pending / running")
        for r in rows:
            r.append("" if r[0] != "all jobs (store)" else
                     f"{d.jobs_by_status.get('pending', 0)} / {d.jobs_by_status.get('running', 0)}")
    prov = provenance_items(idx, store_label) + [f"report built by advgrasp-xsim {__version__}"]
    if d.run_settings:
        prov.append("run: " + ", ".join(_flat(d.run_settings)))
    sec.blocks += [Paragraph("Where every number comes from (said once for the whole report):"), ListBlock(prov)]
    missing = idx.missing()
    blocks: list[Block] = [Paragraph("Not shown as results: " + "; ".join(missing) + "." if missing else
                                     "Nothing is missing: every job the store knows of gave a result.")]
    blocks.append(Table("status", "What the store holds", header, cells(rows),
                        "Counts of records by status; invalid: the simulation went bad (never counted as a result); "
                        "failed: the job raised, crashed or timed out; unreachable (robotiq hand): the real hand "
                        "cannot execute the grasp."))
    reasons = idx.failure_reasons()
    if reasons:
        blocks += [Paragraph("Why records failed or are invalid:"), ListBlock(reasons)]
    sec.blocks += blocks
    return sec


def build_document(data: BenchmarkData, load: MeshLoader, figdir: Path, title: str = DEFAULT_TITLE,
                   paper: dict[str, Any] | None = None, paper_path: Path | None = None,
                   origin_shas: dict[str, str] | None = None, shape_svg: bool = True,
                   gripper_model: str = "parametric", store_label: str | None = None,
                   heading: str | None = None) -> Document:
    """The report's content, `heading` (the physics profile) first; figures are written into `figdir`.
    `origin_shas` (object -> original mesh sha256) defaults to the store's `origin_meshes`; `store_label` is how
    the appendix names the store (write_report: its path relative to the report; default: the file name)."""
    idx = BenchmarkIndex.build(data, gripper_model)
    outs = outcomes(idx)
    ts = transfer_stats(idx, outs)
    ds = dnn_stats(idx)
    intro: list[Block] = [] if heading is None else [Paragraph(heading)]
    intro += [_status_line(idx),
              success_answer(ts, figdir), survival_answer(idx, figdir), agreement_answer(ts, figdir),
              dnn_answer(ds, bool(data.classifications), figdir),
              reproduction_answer(idx, paper, figdir)]
    sections: list[Section] = [paper_section(idx, paper, paper_path), transfer_section(idx, ts)]
    sections += [x for x in (dnn_section(idx, ds), pose_section(idx)) if x is not None]
    sections += [deformation_section(idx, figdir),
                 cards_section(idx, outs, figdir, load, origin_shas if origin_shas is not None
                               else data.origin_meshes, shape_svg),
                 _appendix(idx, store_label if store_label is not None else Path(data.store).name)]
    return Document(title, intro, sections)


def _write_csv(t: Table, folder: Path) -> None:
    header = t.csv_header or t.header
    rows = t.csv_rows if t.csv_rows is not None else [[c.text for c in r] for r in t.rows]
    with open(folder / f"{t.name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow(["" if v is None else v for v in r])


@dataclass(frozen=True)
class ReportFiles:
    out: Path
    html: Path
    markdown: Path
    figures: int
    tables: int


def write_report(data: BenchmarkData, out: Path, load: MeshLoader, title: str = DEFAULT_TITLE,
                 paper_tables: Path | None = None, origin_shas: dict[str, str] | None = None,
                 shape_svg: bool = True, gripper_model: str = "parametric",
                 heading: str | None = None) -> ReportFiles:
    """Build the report into a temporary folder beside `out`, then rename it to `out`."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a directory")
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as err:
        raise UserError(f"cannot write beside {out}: {err.strerror}") from None
    try:
        paper_path = find_paper_tables(paper_tables)
        if paper_tables is not None and not paper_tables.is_file():
            raise UserError(f"--paper-tables {paper_tables} is not a file")
        paper = load_paper_tables(paper_path)
        figdir, tabdir = tmp / "figures", tmp / "tables"
        figdir.mkdir()
        tabdir.mkdir()
        store_label = os.path.relpath(Path(data.store).resolve(), out.resolve())
        doc = build_document(data, load, figdir, title, paper, paper_path, origin_shas, shape_svg, gripper_model,
                             store_label, heading)
        tables = [t for t in doc.tables() if t.csv]
        for t in tables:
            _write_csv(t, tabdir)
        (tmp / "REPORT.md").write_text(render_markdown(doc))
        (tmp / "index.html").write_text(render_html(doc))
        os.chmod(tmp, 0o755)
        publish_dir(tmp, out.resolve())
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ReportFiles(out, out / "index.html", out / "REPORT.md", len(list((out / "figures").glob("*.png"))),
                       len(tables))
