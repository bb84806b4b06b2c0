"""`advgrasp-xsim report`: the cross-engine robustness report from a benchmark store.

Reads the store with the runner's `load_benchmark_data` and the meshes from the store's mesh folder; the
content is built by `advgrasp_xsim.reports.benchmark`. Writes DIR/index.html (self-contained), DIR/REPORT.md,
DIR/figures/ (PNG, SVG) and DIR/tables/ (CSV), atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from advgrasp_xsim.commands import common, options
from advgrasp_xsim.runner.records import BenchmarkData
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.reports.benchmark.document import DEFAULT_TITLE


def _paper_tables(text: str) -> Path:
    """--paper-tables, checked at parse time: a readable file holding a JSON object (the published tables)."""
    path = options.check_input_file(str(text), "--paper-tables")
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UserError(f"--paper-tables {path}: not a JSON file ({type(err).__name__}: {err})") from None
    except OSError as err:
        raise UserError(f"--paper-tables {path}: cannot read it ({err.strerror})") from None
    if not isinstance(data, dict):
        raise UserError(f"--paper-tables {path}: the published tables must be a JSON object, got "
                        f"{type(data).__name__}")
    return path


_paper_tables.__name__ = "FILE"


def one_profile(data: BenchmarkData, profile: str | None, gripper_model: str) -> tuple[BenchmarkData, str | None]:
    """The store's measurements of one physics profile (the named one, else the only one among the hand's
    measurements) and its label; two profiles and no --profile is a one-line error naming both."""
    from advgrasp_xsim.profiles import get_profile, record_label

    labels = {id(m): record_label(m.profile, m.contact_model, m.fingertip, m.gripper_model)
              for m in data.measurements}
    present = sorted({labels[id(m)] for m in data.measurements if m.gripper_model == gripper_model})
    if profile is None:
        if len(present) > 1:
            raise UserError(f"the store holds measurements of several profiles ({', '.join(present)}); "
                            "pick one with --profile")
        return data, present[0] if present else None
    get_profile(profile)
    keep = [m for m in data.measurements if labels[id(m)].split("+")[0] == profile]
    chosen = sorted({labels[id(m)] for m in keep if m.gripper_model == gripper_model})
    if not chosen:
        raise UserError(f"--profile {profile}: the store holds no measurement of it (it has "
                        f"{', '.join(present) or 'none'})")
    if len(chosen) > 1:
        raise UserError(f"--profile {profile}: the store holds it with different overrides ({', '.join(chosen)})")
    return data.model_copy(update={"measurements": keep}), chosen[0]


def profile_hashes(data: BenchmarkData, label: str) -> str:
    """The hash of the profile `label` as recorded by its measurements (exact's, for the measurements
    from before profiles, which record none)."""
    from advgrasp_xsim.profiles import resolve

    shas = sorted({m.profile["sha256_16"] for m in data.measurements if m.profile and m.profile["name"] == label})
    if shas:
        return "hash " + ", ".join(shas)
    m = next((m for m in data.measurements if m.profile is None), None)
    exact = resolve("exact") if m is None else resolve("exact", m.contact_model.get("mu"), m.contact_model.get(
        "gamma"), m.fingertip, m.gripper_model)
    return f"hash {exact.sha}"


def command(
    store: Path = typer.Option(..., "--store", help="the benchmark store (RUN.sqlite) written by `bench run`"),
    out: Path = options.out_dir_option(..., "--out", help="output directory (replaced atomically)"),
    title: str = typer.Option(DEFAULT_TITLE, "--title", help="the report's title"),
    paper_tables: Path | None = typer.Option(
        None, "--paper-tables", parser=_paper_tables,
        help="the paper's published tables (JSON); default $ADVGRASP_PAPER_TABLES or "
             "../shared/paper/advgrasp_tables.json"),
    shape_svg: bool = typer.Option(True, "--shape-svg/--no-shape-svg", help="also write each card's shape "
                                   "picture as SVG (the largest files; the PNG is always written)"),
    gripper_model: str | None = common.GripperModelOpt,
    profile: str | None = options.profile_option("the store's", help="report the measurements of this physics "
                                                 "profile (default: the store's only one; a store with several "
                                                 "needs it)"),
) -> None:
    """Write the cross-engine robustness report (HTML, Markdown, figures, CSV tables) for a benchmark store."""
    # The store is checked here, first (the other options were checked at parse time, so theirs is the error
    # named when several are wrong), before matplotlib is imported or anything is read.
    store = options.check_store_file(store, "--store", must_exist=True)
    from advgrasp_xsim.reports.benchmark.build import store_mesh_loader, write_report  # matplotlib: load late
    from advgrasp_xsim.runner.store import load_benchmark_data, mesh_dir

    data = load_benchmark_data(store)
    data, label = one_profile(data, profile, gripper_model or "parametric")
    heading = None if label is None else f"Physics profile: {label} ({profile_hashes(data, label)})."
    meshes = Path(data.mesh_dir) if data.mesh_dir else mesh_dir(store)
    files = write_report(data, out, store_mesh_loader(meshes), title=title, paper_tables=paper_tables,
                         shape_svg=shape_svg, gripper_model=gripper_model or "parametric", heading=heading)
    typer.echo(f"wrote {files.html} and {files.markdown} ({files.figures} figures, {files.tables} tables)")
