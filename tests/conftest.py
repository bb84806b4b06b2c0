"""Shared fixtures: every registered engine, the scanned-objects directory, an isolated cache, hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from advgrasp_xsim.backends.registry import ENGINES, available_engines, is_installed

settings.register_profile("ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("ADVGRASP_HYPOTHESIS_PROFILE", "ci"))

_REPO = Path(__file__).resolve().parents[1]


def scanned_objects_dir() -> Path | None:
    """$ADVGRASP_OBJECTS, else ../shared/objects next to the repository, if it holds a MANIFEST.json."""
    env = os.environ.get("ADVGRASP_OBJECTS")
    for cand in ([Path(env)] if env else []) + [_REPO.parent / "shared" / "objects"]:
        if (cand / "MANIFEST.json").is_file():
            return cand
    return None


@pytest.fixture(scope="session")
def objects_dir() -> Path:
    d = scanned_objects_dir()
    if d is None:
        pytest.skip("scanned objects not available: set ADVGRASP_OBJECTS or place them in ../shared/objects")
    return d


@pytest.fixture(scope="session")
def grippers_dir() -> Path:
    """The Robotiq models (shared/grippers, read in place, never copied into the repository)."""
    from advgrasp_xsim.backends.robotiq.models import grippers_dir as find
    from advgrasp_xsim.errors import UserError

    try:
        return find()
    except UserError as err:
        pytest.skip(f"Robotiq models absent: {err}")


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Keep test decompositions out of the user's cache unless ADVGRASP_CACHE is set explicitly."""
    if "ADVGRASP_CACHE" not in os.environ:
        os.environ["ADVGRASP_CACHE"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(params=available_engines())
def engine(request: pytest.FixtureRequest) -> str:
    """Every registered engine; one not installed is skipped with the package to install."""
    name = request.param
    if not is_installed(name):
        pytest.skip(f"engine {name!r} not installed (pip install {ENGINES[name].package})")
    return name


@pytest.fixture
def late_first_finger(monkeypatch: pytest.MonkeyPatch) -> None:
    """Grippers are built with finger 0 starting 1.5 mm farther out than estimated (a late first contact)."""
    import dataclasses

    import advgrasp_xsim.backends.base as base_mod

    real = base_mod.build_gripper

    def late(*args, **kwargs):
        g = real(*args, **kwargs)
        f0 = g.fingers[0]
        f0 = dataclasses.replace(f0, tip_start_m=f0.tip_start_m - 0.0015 * f0.closing)
        return dataclasses.replace(g, fingers=(f0, *g.fingers[1:]))

    monkeypatch.setattr(base_mod, "build_gripper", late)
