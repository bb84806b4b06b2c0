"""Run a function in a forked copy of this process and hand back its result; CPU time that counts such copies.

Why: an engine whose state cannot be saved completely (SAPIEN: PhysX's contact caches) can only be restored
exactly by re-simulating up to the snapshot. A fork copies the whole process, caches included, in about a
millisecond: the copy runs the disturbance and is discarded, and the original stays at the snapshot for
the next one. Results are those of the uninterrupted run, bit for bit.

Safe here because the copy only goes on computing on the calling thread (PhysX runs single-threaded, on
the caller's thread), touches nothing it shares with the parent but the result pipe, and leaves with
`os._exit` (no atexit handlers, no flushing of inherited buffers). `multiprocessing` is not used: it
refuses to start children from daemonic processes and adds its own start-up work to every call.
"""

from __future__ import annotations

import ctypes
import gc
import os
import pickle
import resource
import signal
import sys
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: fork is used only where it is cheap and well defined for this purpose
AVAILABLE = sys.platform.startswith("linux") and hasattr(os, "fork")

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """A copy whose parent dies (a killed worker) is killed too instead of finishing unobserved."""
    try:
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # pragma: no cover - not glibc: the copy finishes its short run and exits
        pass


def call_in_fork(fn: Callable[[], T]) -> T:
    """`fn()` evaluated in a forked copy of this process: its return value, or its exception re-raised here.
    Nothing `fn` changes is seen by this process."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the copy: never returns into the caller's code
        code = 0
        try:
            os.close(r)
            gc.disable()  # a short run: no collection walking (and copying) the parent's objects
            _die_with_parent()
            try:
                payload: tuple[bool, object] = (True, fn())
            except BaseException as err:  # noqa: BLE001 - handed to the parent, which re-raises it
                payload = (False, err)
            try:
                data = pickle.dumps(payload)
            except Exception as err:  # noqa: BLE001 - an unpicklable result or exception: say what it was
                data = pickle.dumps((False, RuntimeError(f"forked run: unpicklable outcome ({err})")))
            with os.fdopen(w, "wb") as f:
                f.write(data)
        except BaseException:  # noqa: BLE001 - the parent sees an empty pipe and a non-zero status
            code = 1
        finally:
            os._exit(code)
    os.close(w)
    try:
        with os.fdopen(r, "rb") as f:
            data = f.read()
    finally:  # also when interrupted: no zombie is left behind (the copy's run is short)
        _, status = os.waitpid(pid, 0)
    if not data:
        raise RuntimeError(f"the forked run ended without a result (wait status {status})")
    ok, value = pickle.loads(data)
    if not ok:
        raise value
    return value


def cpu_seconds() -> float:
    """CPU seconds of this process plus those of its finished (waited-for) children, e.g. forked runs."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime
