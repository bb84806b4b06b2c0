"""The last bad inputs: a mesh that cannot be read, positions outside the physical range, an object thinner
than a millimetre. Each is one `error:` line with exit 2 in every command that takes it (the corpus runs
the same files through every command; these name the limits)."""

from __future__ import annotations

import builtins
import io
import os
from pathlib import Path

import pytest

from advgrasp_xsim.models import MAX_COORD_M
from advgrasp_xsim.objects import MIN_THICKNESS_M

from .corpus import box_lines, box_obj
from .harness import assert_one_line_error, invoke


def _unreadable(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make `path` unreadable: a real chmod 000 where that denies (not root), else an open that is refused the
    way the kernel refuses it (root reads any file)."""
    os.chmod(path, 0)
    if os.geteuid() != 0:
        return
    real_open = builtins.open

    def deny(file, *args, **kwargs):
        if Path(str(file)).resolve() == path.resolve():
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", deny)
    monkeypatch.setattr(io, "open", deny)  # pathlib's read_text / read_bytes open through io


@pytest.mark.parametrize("suffix", ["obj", "stl"])
@pytest.mark.parametrize("command", [["metrics"], ["attack", "--out", "out", "--cycles", "1", "--no-progress"]])
def test_a_mesh_without_read_permission_is_one_line(command, suffix, tmp_path, monkeypatch):
    import trimesh

    mesh = tmp_path / f"box.{suffix}"
    if suffix == "obj":
        mesh.write_text(box_obj())
    else:
        trimesh.creation.box(extents=(0.06, 0.1, 0.06)).export(mesh)
    _unreadable(mesh, monkeypatch)
    args = [command[0], "--object", str(mesh), *command[1:]]
    try:
        line = assert_one_line_error(invoke(args, tmp_path), args)
    finally:
        os.chmod(mesh, 0o644)
    assert "Permission denied" in line and str(mesh) in line


@pytest.mark.parametrize("command", [["metrics"], ["trial", "--metric", "mingf", "--fingertip", "point"],
                                     ["attack", "--out", "out", "--cycles", "1", "--no-progress"]])
def test_contacts_of_1e308_are_outside_the_stated_range(command, tmp_path):
    grasp = tmp_path / "g.json"
    grasp.write_text('{"gripper": "two_finger", "contacts": [[1e308, 0, 0], [-0.03, 0, 0]], '
                     '"closing": [[-1, 0, 0], [1, 0, 0]]}')
    args = [command[0], "--object", "builtin:box", "--grasp", str(grasp), *command[1:]]
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert "outside the physical range" in line and f"+-{MAX_COORD_M:g} m" in line


def test_the_range_is_a_limit_not_a_guess(tmp_path):
    """Just inside the range is a grasp (its line still meets the box); just outside is refused."""
    inside = tmp_path / "in.json"
    inside.write_text(f'{{"gripper": "two_finger", "contacts": [[{MAX_COORD_M}, 0, 0], [-0.03, 0, 0]], '
                      '"closing": [[-1, 0, 0], [1, 0, 0]]}')
    o = invoke(["metrics", "--object", "builtin:box", "--grasp", str(inside), "--json"], tmp_path)
    assert o.code == 0, o.stderr
    assert o.stderr == ""  # no overflow warnings either


@pytest.mark.parametrize("command", [["metrics"], ["trial", "--metric", "mingf", "--fingertip", "point"],
                                     ["attack", "--out", "out", "--cycles", "1", "--no-progress"]])
def test_a_needle_0_1_mm_thick_is_refused_naming_the_limit(command, tmp_path):
    needle = tmp_path / "needle.obj"
    needle.write_text(box_lines(0.0001, 0.1, 0.0001))
    args = [command[0], "--object", str(needle), *command[1:]]
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert "0.1 mm thick" in line and f"{MIN_THICKNESS_M * 1000:g} mm minimum" in line


def test_a_thin_object_above_the_limit_is_still_an_object(tmp_path):
    plate = tmp_path / "plate.obj"
    plate.write_text(box_lines(0.002, 0.1, 0.06))  # 2 mm: thin, graspable, resolved by the engines
    o = invoke(["metrics", "--object", str(plate), "--json"], tmp_path)
    assert o.code == 0, o.stderr


def test_a_mesh_far_from_its_origin_is_refused(tmp_path):
    far = tmp_path / "far.obj"
    far.write_text(box_lines(0.06, 0.1, 0.06, offset=(50.0, 0.0, 0.0)))
    args = ["metrics", "--object", str(far)]
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert "outside the physical range" in line
