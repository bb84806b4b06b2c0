"""All or nothing, for every command that writes several files: every target is checked before any file
moves, and a move that fails half-way is undone, so a failure leaves the output folder exactly as it was.

Writers: `attack` and `demo` (atomic_dir into --out), `report` (a whole folder swapped in by publish_dir),
`dnn train` (the weights and their record, atomic_files)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from advgrasp_xsim import outputs
from advgrasp_xsim.attack.run import OUTPUT_FILES
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import atomic_dir, atomic_files, publish_dir
from advgrasp_xsim.reports.demo import DEMO_FILES

from .harness import assert_one_line_error, invoke


def _snapshot(root: Path) -> dict[str, str | None]:
    """Every path under root with its bytes (None for a folder): 'exactly as it was' made checkable."""
    return {str(p.relative_to(root)): (None if p.is_dir() else p.read_bytes().hex()) for p in sorted(root.rglob("*"))}


def _fail_on_call(monkeypatch: pytest.MonkeyPatch, n: int) -> None:
    """The n-th os.replace fails (ENOSPC, as a full or failing disk would); the undo's renames then work."""
    real = os.replace
    calls = {"n": 0}

    def replace(src, dst, *a, **k):
        calls["n"] += 1
        if calls["n"] == n:
            raise OSError(28, "No space left on device")
        return real(src, dst, *a, **k)

    monkeypatch.setattr(outputs.os, "replace", replace)


@pytest.mark.parametrize("taken", sorted(OUTPUT_FILES.values()))
def test_attack_refuses_a_directory_where_a_file_goes_before_it_runs(taken, tmp_path):
    out = tmp_path / "out"
    (out / taken).mkdir(parents=True)
    (out / "keep.txt").write_text("mine")
    before = _snapshot(tmp_path)
    args = ["attack", "--object", "builtin:box", "--out", str(out), "--no-progress"]  # a full attack if accepted
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert str(out / taken) in line and "is a directory" in line
    assert _snapshot(tmp_path) == before


def test_demo_refuses_a_directory_where_a_file_goes_before_it_runs(tmp_path):
    out = tmp_path / "demo"
    (out / "results.json").mkdir(parents=True)
    before = _snapshot(tmp_path)
    args = ["demo", "--out", str(out)]
    line = assert_one_line_error(invoke(args, tmp_path), args)
    assert "results.json" in line and "is a directory" in line
    assert _snapshot(tmp_path) == before
    assert {"attack.json", "SUMMARY.md", "results.json"} <= set(DEMO_FILES)


def _old_folder(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    out.mkdir()
    for name in (*OUTPUT_FILES.values(), "other.txt"):
        (out / name).write_text(f"old {name}")
    return out


@pytest.mark.parametrize("failing_move", [1, 2, 3, 4, 5])
def test_atomic_dir_undoes_a_move_that_fails_half_way(failing_move, tmp_path, monkeypatch):
    """Three files replacing three old ones: whichever rename fails, the old three are back, byte for byte."""
    out = _old_folder(tmp_path)
    before = _snapshot(tmp_path)
    _fail_on_call(monkeypatch, failing_move)
    with pytest.raises(UserError, match="No space left on device"):
        with atomic_dir(out) as stage:
            for name in OUTPUT_FILES.values():
                (stage / name).write_text(f"new {name}")
    assert _snapshot(tmp_path) == before


def test_atomic_dir_checks_every_target_before_moving_any(tmp_path):
    out = _old_folder(tmp_path)
    (out / "attack.json").unlink()
    (out / "attack.json").mkdir()
    before = _snapshot(tmp_path)
    with pytest.raises(UserError, match="attack.json exists and is a directory"):
        with atomic_dir(out) as stage:
            for name in OUTPUT_FILES.values():  # adversarial.obj and .stl sort before attack.json
                (stage / name).write_text(f"new {name}")
    assert _snapshot(tmp_path) == before


def test_atomic_dir_replaces_all_when_nothing_fails(tmp_path):
    out = _old_folder(tmp_path)
    with atomic_dir(out) as stage:
        for name in OUTPUT_FILES.values():
            (stage / name).write_text(f"new {name}")
    assert {p.name: p.read_text() for p in out.iterdir()} == {
        **{n: f"new {n}" for n in OUTPUT_FILES.values()}, "other.txt": "old other.txt"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing set aside is left over


def test_the_attack_writer_is_all_or_nothing_over_an_old_result(tmp_path, monkeypatch):
    """save_outputs over a previous attack's folder, the disk failing on the last file: the previous three stay."""
    from advgrasp_xsim.attack import run as attack_run

    out = _old_folder(tmp_path)
    before = _snapshot(tmp_path)

    def fake_write(result, mesh, folder):
        for name in OUTPUT_FILES.values():
            (folder / name).write_text("new")

    monkeypatch.setattr(attack_run, "write_outputs", fake_write)
    _fail_on_call(monkeypatch, 3)
    with pytest.raises(UserError):
        attack_run.save_outputs(None, None, out)  # type: ignore[arg-type]
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("failing_move", [1, 2, 3])
def test_dnn_weights_and_record_are_written_together_or_not_at_all(failing_move, tmp_path, monkeypatch):
    """The two files `dnn train` writes (atomic_files): a failure on either leaves both old ones."""
    weights, record = tmp_path / "w.pt", tmp_path / "w.json"
    weights.write_bytes(b"old weights")
    record.write_text("old record")
    before = _snapshot(tmp_path)
    _fail_on_call(monkeypatch, failing_move)
    with pytest.raises(UserError, match="No space left"):
        with atomic_files([weights, record]) as (w_tmp, r_tmp):
            w_tmp.write_bytes(b"new weights")
            r_tmp.write_text("new record")
    assert _snapshot(tmp_path) == before


def test_dnn_train_keeps_the_old_weights_and_record_when_writing_fails(tmp_path, monkeypatch):
    """`run_training` itself (its data and training replaced by six random two-view clouds, two per split, and an
    untrained net): the record's move failing after the weights' leaves the previous pair, then a clean run
    replaces both."""
    pytest.importorskip("torch")
    import numpy as np

    from advgrasp_xsim.dnn import data, train
    from advgrasp_xsim.dnn.frame import N_POINTS
    from advgrasp_xsim.dnn.model import PointNetGPD

    rng = np.random.default_rng(0)
    ds = data.Dataset(clouds=(0.01 * rng.normal(size=(6, 2, N_POINTS, 3))).astype(np.float16),
                      labels=np.array([0, 1, 0, 1, 0, 1]), mu_min=np.full(6, np.nan),
                      split=np.array([0, 0, 1, 1, 2, 2]), obj=np.zeros(6, dtype=int))
    monkeypatch.setattr(data, "build_dataset", lambda *a, **k: ds)
    monkeypatch.setattr(train, "train_model", lambda *a, **k: (PointNetGPD().eval(), [{"epoch": 1}]))
    weights, record = tmp_path / "w.pt", tmp_path / "w.json"
    weights.write_bytes(b"old weights")
    record.write_text("old record")
    before = _snapshot(tmp_path)
    _fail_on_call(monkeypatch, 4)  # weights set aside, weights in, record set aside, record in: fails
    with pytest.raises(UserError, match="No space left"):
        train.run_training(weights, epochs=1, data_cache=tmp_path / "cache")
    assert _snapshot(tmp_path) == before
    monkeypatch.setattr(outputs.os, "replace", os.replace)
    train.run_training(weights, epochs=1, data_cache=tmp_path / "cache")
    assert weights.read_bytes() != b"old weights" and '"weights_sha256"' in record.read_text()


def test_a_directory_in_place_of_the_record_is_refused_before_any_move(tmp_path):
    weights, record = tmp_path / "w.pt", tmp_path / "w.json"
    record.mkdir()
    with pytest.raises(UserError, match="is a directory"):
        with atomic_files([weights, record]) as (w_tmp, _):
            w_tmp.write_bytes(b"new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]


def test_the_report_folder_is_swapped_in_whole_or_the_old_one_stays(tmp_path, monkeypatch):
    from advgrasp_xsim.reports.benchmark.build import write_report
    from advgrasp_xsim.runner.records import BenchmarkData

    out = tmp_path / "report"
    write_report(BenchmarkData(store="x.sqlite"), out, lambda sha: None)
    before = _snapshot(tmp_path)
    real = os.rename

    def rename(src, dst):  # the staged folder's move into place fails once; putting the old one back works
        if Path(dst) == out.resolve() and ".report." in Path(src).name and ".old-" not in str(src):
            raise OSError(5, "Input/output error")
        return real(src, dst)

    monkeypatch.setattr(outputs.os, "rename", rename)
    with pytest.raises(OSError):
        write_report(BenchmarkData(store="x.sqlite"), out, lambda sha: None, title="another title")
    assert _snapshot(tmp_path) == before
    monkeypatch.undo()
    write_report(BenchmarkData(store="x.sqlite"), out, lambda sha: None, title="another title")
    assert "another title" in (out / "REPORT.md").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_publish_dir_refuses_a_file_in_the_folders_place(tmp_path):
    (tmp_path / "out").write_text("a file")
    staged = tmp_path / "staged"
    staged.mkdir()
    with pytest.raises(UserError, match="is not a directory"):
        publish_dir(staged, tmp_path / "out")
    assert (tmp_path / "out").read_text() == "a file"
