"""Build the cross-engine robustness report from one BenchmarkData and write it atomically.

`build_document` is a pure function of the records, a mesh loader (sha256 -> trimesh.Trimesh or None) and the
paper's tables; it writes figures into the folder it is given. `write_report` builds into a temporary folder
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
from advgrasp_xsim.reports.benchmark.cards import cards_section
from advgrasp_xsim.reports.benchmark.deformation import deformation_section
from advgrasp_xsim.reports.benchmark.dnn import dnn_section
from advgrasp_xsim.reports.benchmark.document import DEFAULT_TITLE, Block, Document, ListBlock, Paragraph, Table
from advgrasp_xsim.reports.benchmark.html import render_html
from advgrasp_xsim.reports.benchmark.markdown import render_markdown
from advgrasp_xsim.reports.benchmark.outcomes import outcomes
from advgrasp_xsim.reports.benchmark.provenance import (engine_versions, package_versions, provenance_note,
                                                        settings_hashes)
from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex
from advgrasp_xsim.reports.benchmark.tables import find_paper_tables, load_paper_tables, paper_section
from advgrasp_xsim.reports.benchmark.transfer import headline, transfer_section
from advgrasp_xsim.runner.records import BenchmarkData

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


def _status_block(idx: BenchmarkIndex) -> list[Block]:
    d = idx.data
    m_status = Counter(m.status for m in d.measurements)
    a_status = Counter(a.status for a in d.attacks)
    # "unreachable" (the articulated hand cannot execute the grasp) only has a column where it occurs
    status_columns = ("done", "invalid", "failed") + (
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
    vers = engine_versions(idx)
    hashes = settings_hashes(idx)
    prov = [f"store: {d.store}",
            f"suite file: {d.suite_file or 'unknown'}" + (f" (sha256 {d.suite_sha256})" if d.suite_sha256 else ""),
            f"advgrasp-xsim: {', '.join(package_versions(idx)) or 'unknown'} (report built by {__version__})",
            "engines: " + ("; ".join(f"{e} {'/'.join(vers.get(e, [])) or 'version unknown'}, settings "
                                      f"{', '.join(hashes.get(e, [])) or '—'}" for e in idx.engines) or "none"),
            "attack settings: " + (", ".join(hashes.get("attack", [])) or "—")]
    if d.run_settings:
        prov.append("run: " + ", ".join(_flat(d.run_settings)))
    missing = idx.missing()
    unfinished = d.jobs_by_status.get("pending", 0) + d.jobs_by_status.get("running", 0)
    if missing and unfinished:
        first = Paragraph("Partial store, the report shows what is there. Missing: " + "; ".join(missing) + ".")
    elif missing:
        first = Paragraph("Every job the store knows of is finished. Not shown as results: " + "; ".join(missing)
                          + ".")
    else:
        first = Paragraph("Every job the store knows of is finished.")
    blocks: list[Block] = [first]
    blocks += [ListBlock(prov),
               Table("status", "What the store holds", header, rows,
                     "Counts of records by status; invalid: the simulation went bad (never counted as a result); "
                     "failed: the job raised, crashed or timed out; unreachable (robotiq hand): the real hand cannot "
                     "execute the grasp. " + provenance_note(idx, "counts of records"))]
    reasons = idx.failure_reasons()
    if reasons:
        blocks += [Paragraph("Why records failed or are invalid:"), ListBlock(reasons)]
    return blocks


def build_document(data: BenchmarkData, load: MeshLoader, figdir: Path, title: str = DEFAULT_TITLE,
                   paper: dict[str, Any] | None = None, paper_path: Path | None = None,
                   origin_shas: dict[str, str] | None = None, shape_svg: bool = True,
                   gripper_model: str = "parametric", heading: str | None = None) -> Document:
    """The report's content, `heading` (the physics profile) first; figures are written into `figdir`.
    `origin_shas` (object -> original mesh sha256) defaults to the store's `origin_meshes`."""
    idx = BenchmarkIndex.build(data, gripper_model)
    outs = outcomes(idx)
    sections = [paper_section(idx, paper, paper_path),
                cards_section(idx, outs, figdir, load, origin_shas if origin_shas is not None
                              else data.origin_meshes, shape_svg),
                transfer_section(idx, outs, figdir),
                deformation_section(idx, figdir)]
    dnn = dnn_section(idx, figdir)
    if dnn is not None:
        sections.append(dnn)
    status = _status_block(idx)
    intro = [Paragraph(heading)] * (heading is not None) + status[:1]
    glance = headline(outs, idx.measured_engines, idx.methods, idx.metrics)
    if glance is not None:
        intro += [Paragraph("At a glance (attacks whose change exceeds the noise band, of those each engine "
                            "judged; details in section 3):"), glance]
    intro += status[1:]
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
                 shape_svg: bool = True, gripper_model: str = "parametric", heading: str | None = None) -> ReportFiles:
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
        doc = build_document(data, load, figdir, title, paper, paper_path, origin_shas, shape_svg, gripper_model,
                             heading)
        tables = [t for t in doc.tables() if t.csv]
        for t in tables:
            _write_csv(t, tabdir)
        (tmp / "REPORT.md").write_text(render_markdown(doc))
        (tmp / "index.html").write_text(render_html(doc))
        os.chmod(tmp, 0o755)
        old = None
        if out.exists():
            old = parent / f".{out.name}.old.{os.getpid()}"
            out.rename(old)
        tmp.rename(out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ReportFiles(out, out / "index.html", out / "REPORT.md", len(list((out / "figures").glob("*.png"))),
                       len(tables))
