"""Backends by name, imported lazily so the analytic core works with no engine installed.

`get_backend("pybullet")` imports the engine module only when asked; an engine whose Python package is
missing gives a one-line UserError naming the package to install.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass

from advgrasp_xsim.errors import UserError


@dataclass(frozen=True)
class BackendEntry:
    """Where a backend lives and which pip package its engine comes from."""

    module: str
    cls: str
    package: str  # pip name
    import_name: str  # top-level module the engine is imported as


ENGINES: dict[str, BackendEntry] = {
    "pybullet": BackendEntry("advgrasp_xsim.backends.pybullet", "PyBulletBackend", "pybullet", "pybullet"),
    "mujoco": BackendEntry("advgrasp_xsim.backends.mujoco", "MuJoCoBackend", "mujoco", "mujoco"),
    "sapien": BackendEntry("advgrasp_xsim.backends.sapien", "SapienBackend", "sapien", "sapien"),
}


def available_engines() -> list[str]:
    """Registered engine names, installed or not."""
    return sorted(ENGINES)


def is_installed(name: str) -> bool:
    """True when the engine's Python package can be imported."""
    entry = ENGINES.get(name)
    return entry is not None and importlib.util.find_spec(entry.import_name) is not None


def backend_class(name: str):
    """The Backend subclass registered as `name`; UserError for an unknown or uninstalled engine."""
    entry = ENGINES.get(name)
    if entry is None:
        raise UserError(f"unknown engine {name!r}; choose from {', '.join(available_engines())}")
    if not is_installed(name):
        raise UserError(f"engine {name!r} is not installed: pip install {entry.package}")
    return getattr(importlib.import_module(entry.module), entry.cls)


def get_backend(name: str, **kwargs):
    """A new, not yet set up, backend instance of engine `name` (kwargs go to its constructor)."""
    return backend_class(name)(**kwargs)
