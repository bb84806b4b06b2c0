"""Robotiq tests need the gripper models from shared/grippers (never copied into the repository)."""

from __future__ import annotations

import pytest

from advgrasp_xsim.errors import UserError


@pytest.fixture(scope="session")
def grippers_dir():
    from advgrasp_xsim.backends.robotiq.models import grippers_dir as find

    try:
        return find()
    except UserError as err:
        pytest.skip(f"Robotiq models absent: {err}")
