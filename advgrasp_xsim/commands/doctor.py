"""`advgrasp-xsim doctor`: what this installation would run with, before a long run finds out.

The installed engines against the tested releases (backends/versions.py), the shipped Robotiq calibrations
and the release each was measured with, the scanned-objects and gripper-model folders the tools would use,
and the convex-decomposition cache. It only reads; it never fails on what it finds (it reports it).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from advgrasp_xsim import __version__
from advgrasp_xsim.backends.registry import available_engines
from advgrasp_xsim.backends import versions
from advgrasp_xsim.backends.versions import TESTED, version_note
from advgrasp_xsim.commands import common
from advgrasp_xsim.errors import UserError


def _engines() -> list[dict]:
    rows = []
    for name in available_engines():
        v = versions.installed_version(name)
        status = "not installed" if v is None else ("untested" if version_note(name, v) else "tested")
        rows.append({"engine": name, "installed": v, "tested": TESTED.get(name), "status": status})
    return rows


def _calibrations() -> list[dict]:
    from advgrasp_xsim.backends.robotiq.calibration import load_transmission

    rows = []
    for name in available_engines():
        v = versions.installed_version(name)
        for model in ("robotiq_2f85", "robotiq_3f"):
            try:
                measured = load_transmission(name, model).engine_version
            except UserError as err:
                rows.append({"engine": name, "model": model, "measured_with": None, "status": str(err)})
                continue
            usable = v is not None and measured.split(" (")[0] == f"{name} {v}"
            rows.append({"engine": name, "model": model, "measured_with": measured,
                         "status": "matches" if usable else ("engine not installed" if v is None else
                                                             "refused: measured with another release")})
    return rows


def _objects() -> dict:
    from advgrasp_xsim.catalog import scanned_manifest
    from advgrasp_xsim.meshfiles import OBJECTS_ENV, objects_dir

    d = objects_dir()
    if d is None:
        return {"path": None, "status": f"${OBJECTS_ENV} is not set (objects:NAME needs it or --objects-dir)"}
    try:
        return {"path": str(d), "status": f"{len(scanned_manifest(d))} objects in MANIFEST.json"}
    except UserError as err:
        return {"path": str(d), "status": str(err)}


def _grippers() -> dict:
    from advgrasp_xsim.backends.robotiq.models import GRIPPERS_ENV, grippers_dir

    try:
        return {"path": str(grippers_dir()), "status": "Robotiq models found"}
    except UserError:
        d = os.environ.get(GRIPPERS_ENV) or "../shared/grippers beside the repository"
        return {"path": None, "status": f"no Robotiq models in {d} (set ${GRIPPERS_ENV}; --gripper-model robotiq "
                                        "needs them)"}


def _cache() -> dict:
    from advgrasp_xsim.backends.decomposition import cache_dir

    d = cache_dir()
    files = [p for p in d.glob("*") if p.is_file()] if d.is_dir() else []
    probe = d if d.is_dir() else next((p for p in d.parents if p.exists()), Path("/"))
    writable = os.access(probe, os.W_OK)
    return {"path": str(d), "exists": d.is_dir(), "files": len(files),
            "bytes": sum(p.stat().st_size for p in files), "writable": writable}


def doctor_data() -> dict:
    """Everything `doctor` prints, as one dict (its --json output)."""
    return {"package": __version__, "python": sys.version.split()[0], "engines": _engines(),
            "calibrations": _calibrations(), "objects": _objects(), "grippers": _grippers(), "cache": _cache()}


def command(json: bool = common.JsonOpt) -> None:
    """Installed engines and their versions against the tested ones, the objects and grippers folders found, and
    the cache."""
    data = doctor_data()
    if json:
        common.print_json(data)
        return
    out = Console()
    out.print(f"advgrasp-xsim {data['package']} on Python {data['python']}")
    t = Table(title="engines")
    for col in ("engine", "installed", "tested", "status"):
        t.add_column(col)
    for r in data["engines"]:
        t.add_row(r["engine"], r["installed"] or "-", r["tested"] or "-", r["status"])
    out.print(t)
    c = Table(title="Robotiq pad-force calibrations")
    for col in ("engine", "model", "measured with", "status"):
        c.add_column(col)
    for r in data["calibrations"]:
        c.add_row(r["engine"], r["model"], r["measured_with"] or "-", r["status"])
    out.print(c)
    out.print(f"objects:  {data['objects']['path'] or '-'}: {data['objects']['status']}")
    out.print(f"grippers: {data['grippers']['path'] or '-'}: {data['grippers']['status']}")
    k = data["cache"]
    state = (f"{k['files']} files, {k['bytes'] / 1e6:.1f} MB" if k["exists"] else "not created yet")
    out.print(f"cache:    {k['path']}: {state}, {'writable' if k['writable'] else 'NOT writable'}")
    for r in data["engines"]:
        if r["status"] == "untested":
            typer.echo(f"warning: {version_note(r['engine'], r['installed'])}", err=True)
