"""Which engines the properties can run in (registered and installed), and loading them before drawing.

No hypothesis or pytest import: the `check` command and the pytest plugin both use this.
"""

from __future__ import annotations

from advgrasp_xsim.backends.registry import ENGINES, available_engines, backend_class, is_installed, require_installed
from advgrasp_xsim.errors import UserError


def import_installed_backends() -> None:
    """Import every installed backend module now. Hypothesis draws from constants it finds in the loaded local
    modules, so examples would otherwise change as engines are imported lazily: with all of them loaded up front,
    every engine and every run (whichever engines it runs) sees the same examples."""
    for name in available_engines():
        if is_installed(name):
            backend_class(name)


def installed_engines() -> list[str]:
    """Registered engines whose package is installed, sorted."""
    return sorted(e for e in available_engines() if is_installed(e))


def parse_engines(text: str | None) -> list[str]:
    """'pybullet,sapien' -> the engines, each registered and installed (a UserError names what is missing);
    None or 'all': every installed engine (a UserError if there is none)."""
    if text is None or text.strip() in ("", "all"):
        found = installed_engines()
        if not found:
            raise UserError("no physics engine is installed: pip install 'advgrasp-xsim[engines]'")
        return found
    out: list[str] = []
    for name in (t.strip() for t in text.split(",")):
        if not name:
            continue
        if name not in ENGINES:
            raise UserError(f"unknown engine {name!r}; registered: {', '.join(available_engines())}")
        require_installed(name)
        if name not in out:
            out.append(name)
    if not out:
        raise UserError("--engines names no engine")
    return out
