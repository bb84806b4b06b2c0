"""`advgrasp-xsim report`: the cross-engine robustness report from a benchmark store.

Reads the store with the runner's `load_benchmark_data` and the meshes from the store's mesh folder; the
content is built by `advgrasp_xsim.reports.benchmark`. Writes DIR/index.html (self-contained), DIR/REPORT.md,
DIR/figures/ (PNG, SVG) and DIR/tables/ (CSV), atomically.
"""

from __future__ import annotations

from pathlib import Path

import typer

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.reports.benchmark.document import DEFAULT_TITLE


def command(
    store: Path = typer.Option(..., "--store", help="the benchmark store (RUN.sqlite) written by `bench run`"),
    out: Path = typer.Option(..., "--out", help="output directory (replaced atomically)"),
    title: str = typer.Option(DEFAULT_TITLE, "--title", help="the report's title"),
    paper_tables: Path | None = typer.Option(None, "--paper-tables", help="the paper's published tables (JSON); "
                                             "default $ADVGRASP_PAPER_TABLES or ../shared/paper/advgrasp_tables.json"),
    shape_svg: bool = typer.Option(True, "--shape-svg/--no-shape-svg", help="also write each card's shape "
                                   "picture as SVG (the largest files; the PNG is always written)"),
) -> None:
    """Write the cross-engine robustness report (HTML, Markdown, figures, CSV tables) for a benchmark store."""
    if not store.is_file():
        raise UserError(f"--store {store} is not a file")
    from advgrasp_xsim.reports.benchmark.build import store_mesh_loader, write_report  # matplotlib: load late
    from advgrasp_xsim.runner.store import load_benchmark_data, mesh_dir

    data = load_benchmark_data(store)
    meshes = Path(data.mesh_dir) if data.mesh_dir else mesh_dir(store)
    files = write_report(data, out, store_mesh_loader(meshes), title=title, paper_tables=paper_tables,
                         shape_svg=shape_svg)
    typer.echo(f"wrote {files.html} and {files.markdown} ({files.figures} figures, {files.tables} tables)")
