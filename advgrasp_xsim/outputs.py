"""Output folders written atomically: all files or none, checked for writability before any long work.

`check_out_dir(path)` answers "can this folder be created/filled?" up front (an empty path, an existing file,
a parent that is a file or not writable are UserErrors), so no one waits for a whole optimisation to learn
that `--out` is wrong. `atomic_dir(path)` yields a staging folder beside `path` (same filesystem); when the
block ends normally its files are moved into `path` with `os.replace` (each rename atomic, and only after
every file was written completely), otherwise the staging folder is removed: a failed run (a full disk, an
exception half-way) leaves nothing behind, never a truncated file. Folders that had to be created for
`path` are removed again on failure. `check_out_file` / `atomic_file` do the same for a single output file
(a temporary file beside it, renamed over it at the end); `atomic_files` for several files in different
places (a weights file and its record).

All or nothing also when `path` already exists: every target is checked before any file moves (a
directory where a file goes is refused, naming it), the files it replaces are set aside, and if one move
fails the ones already made are undone and the set-aside files put back, so the folder is left exactly as
it was. `publish_dir` swaps a whole staged folder into place the same way.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from advgrasp_xsim.errors import UserError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_out_dir(path: str | Path, flag: str = "--out", names: tuple[str, ...] = ()) -> Path:
    """Validate an output folder without leaving anything behind; returns it as a Path. `names`: the files
    that will be written into it, each checked not to be a directory already there."""
    if str(path).strip() == "":
        raise UserError(f"{flag} needs a folder name (got an empty string)")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"{flag} {out} exists and is not a directory")
    base = _nearest_existing(out.absolute())
    if not base.is_dir():
        raise UserError(f"{flag} {out}: {base} is not a directory, so the folder cannot be created there")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {out}: the folder is not writable")
    try:  # a real probe: os.access says yes to root even on a read-only filesystem
        probe = tempfile.mkdtemp(prefix=".advgrasp-probe-", dir=out if out.is_dir() else base)
        os.rmdir(probe)
    except OSError as err:
        raise UserError(f"{flag} {out}: cannot write there ({err.strerror})") from None
    for name in names:
        _check_target(out / name, flag)
    return out


def _check_target(target: Path, flag: str) -> None:
    if target.is_dir() and not target.is_symlink():
        raise UserError(f"{flag}: {target} exists and is a directory, so the output file cannot take its place")


def _publish(moves: list[tuple[Path, Path]], flag: str) -> None:
    """Rename each staged source onto its target, all or none: every target is checked first, replaced files
    are set aside and restored if a later rename fails."""
    for _, target in moves:
        _check_target(target, flag)
    if len(moves) == 1:  # one rename is atomic by itself: readers never see the file missing
        os.replace(*moves[0])
        return
    holds: list[Path] = []  # one folder per replaced file, beside it, where its old version waits
    aside: list[tuple[Path, Path]] = []  # (target, its old version)
    done: list[Path] = []
    try:
        for src, target in moves:
            if target.exists() or target.is_symlink():
                holds.append(Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent)))
                os.replace(target, holds[-1] / target.name)
                aside.append((target, holds[-1] / target.name))
            os.replace(src, target)
            done.append(target)
    except BaseException:
        for target in done:
            target.unlink(missing_ok=True)
        for target, old in aside:
            os.replace(old, target)
        for hold in holds:
            shutil.rmtree(hold, ignore_errors=True)
        raise
    for hold in holds:
        shutil.rmtree(hold, ignore_errors=True)


def publish_dir(staged: Path, out: Path, flag: str = "--out") -> None:
    """Put the staged folder at `out` in one rename, replacing a folder there; if that fails, the old one is
    put back."""
    if out.exists() and not out.is_dir():
        raise UserError(f"{flag} {out} exists and is not a directory")
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent)) / out.name
        os.rename(out, old)
    try:
        os.rename(staged, out)
    except BaseException:
        if old is not None:
            os.rename(old, out)
            old.parent.rmdir()
        raise
    if old is not None:
        shutil.rmtree(old.parent, ignore_errors=True)


@contextmanager
def atomic_dir(path: str | Path, flag: str = "--out") -> Iterator[Path]:
    """Stage files in a temporary folder beside `path`; publish them all at the end, or nothing on failure."""
    out = check_out_dir(path, flag).absolute()
    base = _nearest_existing(out)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=base))
    os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes it private; the published folder gets the usual mode
    created: list[Path] = []
    try:
        yield staging
        parents = [p for p in reversed(out.parents) if not p.exists()]
        for p in parents:
            p.mkdir()
            created.append(p)
        if not out.exists():
            os.rename(staging, out)
            created.append(out)
        else:
            _publish([(f, out / f.name) for f in sorted(staging.iterdir())], flag)
            staging.rmdir()
    except OSError as err:
        _cleanup(staging, created)
        raise UserError(f"cannot write into {out}: {err.strerror or err}") from None
    except BaseException:
        _cleanup(staging, created)
        raise


def _cleanup(staged: Path | list[Path], created: list[Path]) -> None:
    for path in staged if isinstance(staged, list) else [staged]:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    for p in reversed(created):
        shutil.rmtree(p, ignore_errors=True)


def check_out_file(path: str | Path, flag: str = "--out") -> Path:
    """Validate an output file path (its folder must exist or be creatable and writable; not a directory)."""
    if str(path).strip() == "":
        raise UserError(f"{flag} needs a file name (got an empty string)")
    out = Path(path)
    if out.is_dir():
        raise UserError(f"{flag} {out} is a directory, not a file")
    check_out_dir(out.parent if str(out.parent) else ".", flag)
    return out


@contextmanager
def atomic_file(path: str | Path, flag: str = "--out") -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it replaces `path` in one rename, else it is removed."""
    with atomic_files([path], flag) as (tmp,):
        yield tmp


@contextmanager
def atomic_files(paths: list[str | Path], flag: str = "--out") -> Iterator[list[Path]]:
    """`atomic_file` for several files at once: a temporary path beside each; on success all replace their
    targets together (checked first, undone if one rename fails), else none does."""
    outs = [check_out_file(p, flag).absolute() for p in paths]
    created: list[Path] = []
    for out in outs:
        for p in reversed(out.parents):
            if not p.exists():
                p.mkdir()
                created.append(p)
    tmps: list[Path] = []
    try:
        for out in outs:
            fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.partial-", dir=out.parent)
            os.close(fd)
            os.chmod(tmp, 0o666 & ~_umask())
            tmps.append(Path(tmp))
        yield tmps
        _publish(list(zip(tmps, outs)), flag)
    except OSError as err:
        _cleanup(tmps, created)
        raise UserError(f"cannot write {', '.join(map(str, outs))}: {err.strerror or err}") from None
    except BaseException:
        _cleanup(tmps, created)
        raise

