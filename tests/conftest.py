"""Shared fixtures: the scanned-objects directory (skipped with a reason where absent) and hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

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
