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


def not_installed_message(name: str) -> str:
    """The one-line message for a registered engine whose Python package is missing, naming what to install."""
    return f"engine {name!r} is not installed: pip install {ENGINES[name].package}"


def require_installed(name: str, flag: str | None = None) -> None:
    """UserError (prefixed by the option `flag`, if given) unless the registered engine `name` is installed."""
    if not is_installed(name):
        raise UserError(f"{flag}: {not_installed_message(name)}" if flag else not_installed_message(name))


def backend_class(name: str):
    """The Backend subclass registered as `name`; UserError for an unknown or uninstalled engine."""
    entry = ENGINES.get(name)
    if entry is None:
        raise UserError(f"unknown engine {name!r}; choose from {', '.join(available_engines())}")
    require_installed(name)
    from advgrasp_xsim.backends.versions import warn_if_untested

    warn_if_untested(name)
    return getattr(importlib.import_module(entry.module), entry.cls)


#: the articulated Robotiq hand of each engine (backends/robotiq/<engine>_hand.py)
ROBOTIQ: dict[str, tuple[str, str]] = {
    "pybullet": ("advgrasp_xsim.backends.robotiq.pybullet_hand", "PyBulletRobotiqBackend"),
    "mujoco": ("advgrasp_xsim.backends.robotiq.mujoco_hand", "MuJoCoRobotiqBackend"),
    "sapien": ("advgrasp_xsim.backends.robotiq.sapien_hand", "SapienRobotiqBackend"),
}


def backend_class_for(name: str, gripper_model: str = "parametric"):
    """The Backend subclass of engine `name` with the given hand (parametric or robotiq)."""
    cls = backend_class(name)
    if gripper_model == "parametric":
        return cls
    if gripper_model != "robotiq":
        raise UserError(f"unknown gripper model {gripper_model!r}; use parametric or robotiq")
    module, attr = ROBOTIQ[name]
    if importlib.util.find_spec(module) is None:
        raise UserError(f"the robotiq gripper model is not available in {name} yet")
    return getattr(importlib.import_module(module), attr)


def get_backend(name: str, gripper_model: str = "parametric", **kwargs):
    """A new, not yet set up, backend instance of engine `name` with the given hand (kwargs go to its constructor)."""
    return backend_class_for(name, gripper_model)(**kwargs)
