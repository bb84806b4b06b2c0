"""Property cases: hypothesis draws malformed meshes, grasp and manifest files, option values and output
folders; every draw must end as one `error:` line, exit 2, nothing left behind (25 draws each in CI)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from advgrasp_xsim.models import Grasp

from . import strategies as S
from .corpus import box_obj
from .harness import assert_one_line_error, base_args, commands_with, invoke, with_option

OBJECT_COMMANDS = commands_with("--object")
GRASP_COMMANDS = commands_with("--grasp")
MANIFEST_COMMANDS = [c for c in commands_with("--objects-dir") if c.has("--object")]


@pytest.fixture(autouse=True)
def _no_objects_env(monkeypatch):
    monkeypatch.delenv("ADVGRASP_OBJECTS", raising=False)


@given(S.obj_with_bad_vertex(), st.sampled_from(OBJECT_COMMANDS))
def test_a_bad_vertex_line_is_named(case, cmd):
    text, line = case
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "m.obj").write_text(text)
        args = with_option(base_args(cmd, tmp), "--object", str(tmp / "m.obj"))
        err = assert_one_line_error(invoke(args, tmp), args)
        assert f"line {line} " in err, err


@given(S.not_a_grasp(), st.sampled_from(GRASP_COMMANDS))
def test_a_malformed_grasp_file_is_refused(data, cmd):
    try:
        Grasp.model_validate(data)
        valid = True
    except Exception:  # noqa: BLE001 - any validation failure means the draw is malformed, as wanted
        valid = False
    if valid:
        return  # a draw that happens to be a grasp says nothing here
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "g.json").write_text(json.dumps(data))
        args = with_option(base_args(cmd, tmp), "--grasp", str(tmp / "g.json"))
        assert_one_line_error(invoke(args, tmp), args)


@given(S.not_a_manifest(), st.sampled_from(MANIFEST_COMMANDS))
def test_a_malformed_manifest_is_refused(data, cmd):
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        root = tmp / "objects"
        (root / "box").mkdir(parents=True)
        (root / "box" / "mesh.obj").write_text(box_obj())
        (root / "MANIFEST.json").write_text(json.dumps(data))
        args = with_option(with_option(base_args(cmd, tmp), "--object", "objects:box"), "--objects-dir", str(root))
        assert_one_line_error(invoke(args, tmp), args)


@given(S.refused_number(0.0, 10.0), st.sampled_from(["metrics", "trial", "attack"]))
def test_a_number_out_of_bounds_is_refused(text, command):
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        extra = {"metrics": [], "trial": ["--metric", "mingf"], "attack": ["--out", str(tmp / "out")]}[command]
        args = [command, "--object", "builtin:box", *extra, f"--mu={text}"]
        assert_one_line_error(invoke(args, tmp), args, mentions="--mu")


@given(st.lists(S.SEGMENTS, min_size=1, max_size=3))
def test_an_output_folder_below_a_file_is_refused_before_any_work(parts):
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "file").write_text("x")
        out = tmp.joinpath("file", *parts)
        args = ["attack", "--object", "builtin:box", "--out", str(out), "--no-progress"]
        assert_one_line_error(invoke(args, tmp), args, mentions="--out")
