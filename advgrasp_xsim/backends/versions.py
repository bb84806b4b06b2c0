"""The engine versions the shipped results were measured with, and what happens with another one.

The Robotiq calibrations, `reports/quick/` and the figures in docs/ were measured with exactly these
releases (constraints.txt pins the same ones, checked by a test). A release of the same series (same
major.minor) is taken as tested; another series prints one warning line naming the tested version, because
contact solvers change between series (MuJoCo 4.1 against 4.0) and the shipped numbers may not reproduce.
Versions are read from the installed distributions' metadata, so checking imports no engine.
"""

from __future__ import annotations

import sys
import warnings
from importlib import metadata

#: engine -> the release every shipped figure and calibration was measured with
TESTED: dict[str, str] = {"pybullet": "3.2.7", "mujoco": "4.0.1", "sapien": "3.0.3"}


class EngineVersionWarning(UserWarning):
    """An installed engine outside the tested release series."""


_warned: set[str] = set()


def installed_version(engine: str) -> str | None:
    """The installed release of the engine's package (its pip name is the engine's name), None if absent."""
    try:
        return metadata.version(engine)
    except metadata.PackageNotFoundError:
        return None


def _series(version: str) -> tuple[str, ...]:
    return tuple(version.split("+")[0].split(".")[:2])


def in_tested_range(engine: str, version: str) -> bool:
    """True for the tested release's series (same major.minor); engines with no tested release pass."""
    tested = TESTED.get(engine)
    return tested is None or _series(version) == _series(tested)


def version_note(engine: str, version: str) -> str | None:
    """The one-line warning for a release outside the tested range, else None."""
    if in_tested_range(engine, version):
        return None
    tested = TESTED[engine]
    return (f"{engine} {version} is outside the tested range ({'.'.join(_series(tested))}.x; the shipped "
            f"calibrations and figures were measured with {engine} {tested}): pip install {engine}=={tested}")


def installed_note(engine: str) -> str | None:
    """The warning for the installed release of `engine`, None when it is tested or not installed."""
    version = installed_version(engine)
    return None if version is None else version_note(engine, version)


def warn_if_untested(engine: str) -> None:
    """Warn once per process when the installed engine is outside the tested range (the CLI prints it as one
    `warning:` line)."""
    note = None if engine in _warned else installed_note(engine)
    if note is not None:
        _warned.add(engine)
        warnings.warn(note, EngineVersionWarning, stacklevel=2)


def say_once_now(engine: str) -> None:
    """For a long run: print the warning line on stderr at its start (not when it ends), once per process; the
    run's worker processes keep quiet (`quiet_in_this_process`)."""
    note = None if engine in _warned else installed_note(engine)
    if note is not None:
        _warned.add(engine)
        sys.stderr.write(f"warning: {note}\n")


def quiet_in_this_process() -> None:
    """A worker of a run whose driver has already said it."""
    _warned.update(TESTED)
