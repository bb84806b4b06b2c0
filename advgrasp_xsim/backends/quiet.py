"""Keep engines' C-level chatter (PyBullet's "pybullet build time" banner, b3Warning lines) away from the user:
they print with printf/fprintf straight to file descriptors 1 and 2, below Python's sys.stdout/sys.stderr, so
the descriptors themselves point at /dev/null for the duration (libc's buffers are flushed before they are
restored). Python-level errors raised inside the block still propagate normally."""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager


_LIBC: ctypes.CDLL | None
try:
    _LIBC = ctypes.CDLL(None)
except OSError:  # pragma: no cover - no C library handle (not on Linux/macOS)
    _LIBC = None


def _flush_libc() -> None:
    try:
        if _LIBC is not None:
            _LIBC.fflush(None)
    except (AttributeError, TypeError):  # pragma: no cover
        pass


@contextmanager
def _silenced(fd: int) -> Iterator[None]:
    try:
        saved = os.dup(fd)
    except OSError:  # the descriptor is not open
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        _flush_libc()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


@contextmanager
def silenced_c_output(fds: tuple[int, ...] = (1, 2)) -> Iterator[None]:
    """Discard whatever C code writes to `fds` inside the block."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass
    _flush_libc()
    with ExitStack() as stack:
        for fd in fds:
            stack.enter_context(_silenced(fd))
        yield
