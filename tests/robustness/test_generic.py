"""Generic bad-input cases for every command the app registers (discovered, not listed): missing required
options, unknown options, malformed numbers and vectors, unknown choices, nonexistent / garbage / directory
paths for input options, unwritable or empty output folders; and the corpus of malformed meshes, grasp
files and manifests for every command that takes `--object`, `--grasp` or `--objects-dir`.

Each case: exit 2, one `error:` line naming what was wrong, nothing left behind (see harness.py).
"""

from __future__ import annotations

import pytest

from . import corpus
from .harness import (BAD_CHOICE, BAD_FLOATS, BAD_INTS, BAD_VECTORS, COMMANDS, VALID_VALUES, assert_one_line_error,
                      base_args, invoke, missing_valid_values, with_option)


@pytest.fixture(autouse=True)
def _no_objects_env(monkeypatch):
    """objects:NAME must not resolve through the developer's $ADVGRASP_OBJECTS in these cases."""
    monkeypatch.delenv("ADVGRASP_OBJECTS", raising=False)


def _complete(cmd) -> bool:
    return all(o.flag in VALID_VALUES for o in cmd.options if o.required)


def _option_cases():
    for cmd in COMMANDS:
        yield pytest.param(cmd, "unknown", "--no-such-option", "1", id=f"{cmd.name}-unknown-option")
        for o in cmd.options:
            if o.required:
                yield pytest.param(cmd, "missing", o.flag, None, id=f"{cmd.name}-missing{o.flag}")
            values = {"float": BAD_FLOATS, "int": BAD_INTS, "vector": BAD_VECTORS,
                      "choice": (BAD_CHOICE, "")}.get(o.kind, ())
            for v in values:
                label = (v or "EMPTY") if len(v) < 12 else "1e30-as-integer"
                yield pytest.param(cmd, "value", o.flag, v, id=f"{cmd.name}{o.flag}={label}")
            if o.kind == "path":
                for what in ("nonexistent", "garbage", "empty"):
                    yield pytest.param(cmd, what, o.flag, None, id=f"{cmd.name}{o.flag}-{what}")


@pytest.mark.parametrize("cmd, case, flag, value", list(_option_cases()))
def test_bad_option(cmd, case, flag, value, tmp_path):
    base = base_args(cmd, tmp_path, drop=flag if case == "missing" else None)
    if case == "missing":
        args = base
    elif case == "nonexistent":
        value = str(tmp_path / "does_not_exist")
        args = with_option(base, flag, value)
    elif case == "garbage":
        value = corpus.garbage_file(tmp_path)
        args = with_option(base, flag, value)
    elif case == "empty":
        args = with_option(base, flag, "")
    else:
        args = with_option(base, flag, value)
    o = invoke(args, tmp_path)
    assert_one_line_error(o, args, mentions=(flag, value or "") if _complete(cmd) or case == "missing" else None)


def _corpus_cases():
    for cmd in COMMANDS:
        dirs = [o.flag for o in cmd.options if o.kind == "dir"]
        for flag in dirs:
            for cid, make in corpus.OUT_DIRS:
                yield pytest.param(cmd, flag, make, None, id=f"{cmd.name}{flag}-{cid}")
        for flag in [o.flag for o in cmd.options if o.kind == "outfile"]:
            for cid, make in corpus.OUT_FILES:
                yield pytest.param(cmd, flag, make, None, id=f"{cmd.name}{flag}-{cid}")
        if cmd.has("--object"):
            for cid, make in corpus.MESHES:
                yield pytest.param(cmd, "--object", make, None, id=f"{cmd.name}-mesh-{cid}")
        if cmd.has("--grasp"):
            for cid, make in corpus.GRASPS:
                yield pytest.param(cmd, "--grasp", make, None, id=f"{cmd.name}-grasp-{cid}")
        if cmd.has("--objects-dir") and cmd.has("--object"):
            for cid, make in corpus.MANIFESTS:
                yield pytest.param(cmd, "--objects-dir", make, "objects:box", id=f"{cmd.name}-manifest-{cid}")


@pytest.mark.parametrize("cmd, flag, make, obj", list(_corpus_cases()))
def test_corpus(cmd, flag, make, obj, tmp_path):
    args = with_option(base_args(cmd, tmp_path), flag, make(tmp_path))
    if obj is not None:
        args = with_option(args, "--object", obj)
    o = invoke(args, tmp_path)
    assert_one_line_error(o, args)


def test_every_required_option_has_a_valid_value():
    """A new command's required option needs a valid value in harness.VALID_VALUES, or its cases test nothing."""
    assert not missing_valid_values(COMMANDS), (
        "add a valid value for these required options to tests/robustness/harness.py VALID_VALUES: "
        + ", ".join(missing_valid_values(COMMANDS)))


def test_every_registered_command_is_covered():
    names = {c.name for c in COMMANDS}
    assert {"metrics", "attack", "trial", "xsim", "demo"} <= names
    assert sum(1 for _ in _option_cases()) + sum(1 for _ in _corpus_cases()) >= 300
