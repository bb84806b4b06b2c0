"""docs/CLI.md, generated from the typer app: every command (sub-apps walked) with every option, its
default and its help text (ranges included, from `advgrasp_xsim.commands.options`).

Regenerate with `python -m advgrasp_xsim.commands.reference > docs/CLI.md`; tests/test_cli_reference.py
fails when the file is out of date or an option has no help text, so a newly registered command is
documented before it is merged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

HEADER = """# Command-line reference

Generated from the typer app by `python -m advgrasp_xsim.commands.reference > docs/CLI.md` (a test fails
when this file is out of date). Units are SI (m, kg, N, s). Every user error ends in one `error: ...` line
on stderr and exit code 2; ranges in brackets are checked before any work starts. Output folders (`--out`)
are checked for writability first and written all at once (a failed run leaves nothing behind). JSON output
is strict: a non-finite number is written as null and listed under a top-level `non_finite` field.

Physics profiles (`advgrasp-xsim profiles`, docs/PROFILES.md): `--profile NAME` sets the contact geometry,
friction and torsion at once; `--mu`, `--gamma`, `--fingertip` and `--gripper-model` override single fields
and the override is recorded with the result. Defaults: `demo` and `check` use **analytic** (point fingertips,
a 5 mm sphere with one contact per finger, mu 0.6 at the contact: the analytic LC / GS / grip-force model's
contact, so analytic and simulated numbers are comparable); `trial`, `xsim`, `suite build` and `bench run` use
**exact** (the flat Robotiq 2F-85-size pad, mu 0.6 at the contact); `report` reports the store's only profile.
**paper** (point fingertips, mu 0.6 on each body, 0.36 at the contact) is the setting that reproduces the
method's published tables.
"""


def _default(p: Any) -> str:
    if getattr(p, "required", False):
        return "required"
    d = getattr(p, "default", None)
    if getattr(p, "is_flag", False):
        if getattr(p, "secondary_opts", None):
            return p.opts[0] if d else p.secondary_opts[0]
        return "off" if not d else "on"
    if d is None or d == "":
        return "-"
    return f"`{d}`"


def _flags(p: Any) -> str:
    names = [*p.opts, *(getattr(p, "secondary_opts", None) or [])]
    return " / ".join(f"`{n}`" for n in names)


def commands(app: Any = None) -> list[tuple[str, Any]]:
    """(full name, click command) of every leaf command, sorted."""
    import typer.main

    if app is None:
        from advgrasp_xsim.cli import app
    root = typer.main.get_command(app)
    out: list[tuple[str, Any]] = []

    def walk(group: Any, prefix: str) -> None:
        for name in sorted(group.commands):
            cmd = group.commands[name]
            full = f"{prefix} {name}".strip()
            if hasattr(cmd, "commands"):
                walk(cmd, full)
            else:
                out.append((full, cmd))

    walk(root, "")
    return out


def options_of(cmd: Any) -> list[Any]:
    return [p for p in cmd.params if getattr(p, "opts", None) and p.opts[0].startswith("-") and p.opts[0] != "--help"]


def arguments_of(cmd: Any) -> list[Any]:
    """The command's positional arguments, in order."""
    return [p for p in cmd.params if getattr(p, "opts", None) and not p.opts[0].startswith("-")]


def undocumented(app: Any = None) -> list[str]:
    """'command --flag' for every option without help text, and every command without a docstring."""
    missing = [name for name, cmd in commands(app) if not (cmd.help or "").strip()]
    missing += [f"{name} {p.opts[0]}" for name, cmd in commands(app) for p in options_of(cmd)
                if not (getattr(p, "help", None) or "").strip()]
    return missing


def render(app: Any = None) -> str:
    lines = [HEADER]
    cmds = commands(app)
    lines.append("Commands: " + ", ".join(f"[`{n}`](#{n.replace(' ', '-')})" for n, _ in cmds) + ".\n")
    for name, cmd in cmds:
        doc = " ".join((cmd.help or "").split())
        args = arguments_of(cmd)
        usage = " ".join(["advgrasp-xsim", name, *(a.name.upper() for a in args), "[OPTIONS]"])
        lines += [f"## {name}", "", f"`{usage}`: {doc}", "", "| option | default | what |", "|---|---|---|"]
        for a in args:  # typer keeps an argument's help text on the parameter
            text = " ".join((getattr(a, "help", None) or "").split()).replace("|", "\\|")
            lines.append(f"| `{a.name.upper()}` | {_default(a)} | {text} |")
        for p in options_of(cmd):
            text = " ".join((getattr(p, "help", None) or "").split()).replace("|", "\\|")
            lines.append(f"| {_flags(p)} | {_default(p)} | {text} |")
        lines.append("")
    return "\n".join(lines)


def reference_path() -> Path:
    return Path(__file__).resolve().parents[2] / "docs" / "CLI.md"


if __name__ == "__main__":
    print(render(), end="")
