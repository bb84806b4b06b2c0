"""Worker processes: the one place in the toolkit that starts processes, and `run_tasks` on top of it.

`WorkerPool(n)` keeps n long-lived spawned workers (engines are not fork-safe, and the parent imports none).
Each runs `initializer()` once, says it is ready, then runs jobs `fn(*args)` one at a time and sends back the
result or the exception raised; a job started with `sink=True` gets a last argument whose `put(item)` reaches
the pool's `on_message(item)` ahead of the result, in order (progress from inside a worker). A worker that dies
mid-job (a segfault, the OOM killer) or overruns `timeout_s` is reported (`lost`, `timed_out`) with the reason,
and a fresh worker takes its slot, so the caller can go on. Workers ignore Ctrl-C (the parent's to handle:
closing the pool kills the busy ones) and die with the parent (Linux parent-death signal), so a killed parent
leaves no orphans computing. They are daemonic: a job cannot start processes of its own.

`run_tasks(fn, tasks, workers)` runs every task through a pool (or here, one after another, with one worker or
one task) and returns the results in task order: used by the protocol jobs of `xsim`, the demo and the attack
(protocols.jobs), the suite build and the DNN data build. The benchmark runner's local executor
(runner/executors.py) drives a pool itself: it keeps workers on their last engine scene and records a lost job
as failed instead of stopping.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import pickle
import signal
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any, Literal, NamedTuple

from advgrasp_xsim.errors import UserError

_READY = "ready"


class Outcome(NamedTuple):
    """A finished job: `done` (value: its result), `raised` (value: the exception), `lost` (value: why its
    worker died) or `timed_out` (value: the reason); `started` is the job's start on the `time.monotonic` clock."""

    key: Any
    status: Literal["done", "raised", "lost", "timed_out"]
    value: Any
    started: float


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker (set as its `__cause__`, so a bug shows where it was)."""

    def __str__(self) -> str:
        return str(self.args[0])


class WorkerDied(UserError):
    """A worker process of `run_tasks` died mid-task (a segfault, the OOM killer): the run cannot complete."""


class _Sink:
    """Calls `on_message(item)` for each `put(item)` (the in-process stand-in for a worker's pipe)."""

    def __init__(self, on_message: Callable[[Any], None]):
        self.on_message = on_message

    def put(self, item: Any) -> None:
        self.on_message(item)


class _PipeSink:
    """A worker's message sink: each `put(item)` goes up the pipe ahead of the job's result."""

    def __init__(self, conn: Connection):
        self.conn = conn

    def put(self, item: Any) -> None:
        self.conn.send(("message", item))


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux: orphans finish their job and exit
        pass


def _raised(err: Exception) -> tuple[str, Exception, str]:
    """The reply for an exception: itself when it pickles, else a RuntimeError with its text; and its traceback."""
    tb = "".join(traceback.format_exception(err))
    try:
        pickle.dumps(err)
    except Exception:  # noqa: BLE001 - anything unpicklable travels as text
        err = RuntimeError(f"{type(err).__name__}: {err}")
    return ("raised", err, tb)


def _worker_main(conn: Connection, initializer: Callable[[], None] | None) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer()
    try:
        conn.send(_READY)  # imports done: the per-job clock starts only now
    except OSError:
        return
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        fn, args, sink = job
        reply: tuple[Any, ...]
        try:
            reply = ("done", fn(*args, _PipeSink(conn)) if sink else fn(*args))
        except Exception as err:  # noqa: BLE001 - the caller decides what a job's exception means
            reply = _raised(err)
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return
        except Exception as err:  # noqa: BLE001 - a result that does not pickle is the job's error
            conn.send(_raised(err))


def death_reason(exitcode: int | None) -> str:
    """Why a worker process ended, in words: its signal (with a hint for the usual ones) or its exit code."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = {"SIGSEGV": " (segmentation fault)",
                "SIGKILL": " (killed: out of memory, or by another process?)"}.get(name, "")
        return f"worker process died from {name}{hint}"
    return f"worker process exited with code {exitcode}"


class Worker:
    """One spawned worker process and the job it runs (`key` None when idle)."""

    def __init__(self, ctx: Any, initializer: Callable[[], None] | None):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, initializer), daemon=True)
        self.proc.start()
        child.close()
        self.key: Any = None
        self.started = 0.0
        self.tag: Any = None
        self.ready = False

    def stop(self, kill: bool = False) -> None:
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                pass
        self.proc.join(timeout=5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class WorkerPool:
    """`workers` spawned processes running one job each at a time (see the module docstring)."""

    def __init__(self, workers: int, initializer: Callable[[], None] | None = None, timeout_s: float | None = None,
                 on_message: Callable[[Any], None] | None = None):
        if workers < 1:
            raise UserError("--workers must be at least 1")
        self.ctx = mp.get_context("spawn")
        self.initializer = initializer
        self.timeout_s = timeout_s
        self.on_message = on_message
        self.workers = [Worker(self.ctx, initializer) for _ in range(workers)]
        self._unstarted: list[Outcome] = []  # jobs whose worker had died when they were handed over
        self._start_failures = 0  # workers that died before they were ready, since one last became ready

    @property
    def slots(self) -> int:
        return len(self.workers)

    def idle(self) -> list[int]:
        """The slots whose worker is ready and has no job."""
        return [i for i, w in enumerate(self.workers) if w.key is None and w.ready]

    def tag(self, slot: int) -> Any:
        """The tag of the last job started in `slot` (None for a fresh worker)."""
        return self.workers[slot].tag

    def busy(self) -> int:
        return sum(w.key is not None for w in self.workers)

    def start(self, slot: int, key: Any, fn: Callable[..., Any], args: Sequence[Any] = (), tag: Any = None,
              sink: bool = False) -> None:
        """Run `fn(*args)` (plus a message sink when `sink`) in the idle worker of `slot`; `key` names the job."""
        w = self.workers[slot]
        try:
            w.conn.send((fn, tuple(args), sink))
        except OSError:  # the idle worker died: the job is lost, a new worker starts
            exitcode = w.proc.exitcode
            self._replace(slot)
            self._unstarted.append(Outcome(key, "lost", f"{death_reason(exitcode)} before the job started",
                                           time.monotonic()))
            return
        w.key, w.started, w.tag = key, time.monotonic(), tag

    def _replace(self, slot: int) -> None:
        self.workers[slot].stop(kill=True)
        self.workers[slot] = Worker(self.ctx, self.initializer)

    def _check_starting(self, ready: list[Any]) -> None:
        """Workers still importing: mark the ones that said so ready, replace the ones that died (and give up
        when workers keep dying before any is ready: they cannot start here)."""
        for slot, w in enumerate(self.workers):
            if w.ready:
                continue
            if w.conn in ready:
                try:
                    w.ready = w.conn.recv() == _READY
                except (EOFError, OSError):
                    pass
                if w.ready:
                    self._start_failures = 0
                    continue
            elif not (w.proc.sentinel in ready or not w.proc.is_alive()):
                continue
            w.proc.join(timeout=5.0)
            self._start_failures += 1
            if self._start_failures > 2 * len(self.workers):
                raise WorkerDied(f"worker processes cannot start: {death_reason(w.proc.exitcode)} "
                                 f"{self._start_failures} times in a row before they were ready")
            self._replace(slot)

    def _receive(self, slot: int) -> Outcome | None:
        """Read what a busy worker sent: pass its messages on; its outcome once the job ended, else None."""
        w = self.workers[slot]
        try:
            while w.conn.poll():
                reply = w.conn.recv()
                if reply[0] == "message":
                    if self.on_message is not None:
                        self.on_message(reply[1])
                    continue
                out = Outcome(w.key, reply[0], reply[1], w.started)
                if reply[0] == "raised":
                    reply[1].__cause__ = RemoteTraceback(reply[2])
                w.key = None
                return out
        except (EOFError, OSError):
            return self._lost(slot)
        return None

    def _lost(self, slot: int, timed_out: bool = False) -> Outcome:
        w = self.workers[slot]
        if timed_out:
            out = Outcome(w.key, "timed_out", f"timed out after {self.timeout_s:g} s", w.started)
        else:
            w.proc.join(timeout=5.0)
            out = Outcome(w.key, "lost", death_reason(w.proc.exitcode), w.started)
        self._replace(slot)
        return out

    def wait(self, timeout: float) -> list[Outcome]:
        """The jobs that ended (returned, raised, died or timed out) within `timeout` seconds."""
        watch = [w for w in self.workers if w.key is not None or not w.ready]
        done, self._unstarted = self._unstarted, []
        if not watch:
            time.sleep(min(timeout, 0.05))
            return done
        ready = wait([w.conn for w in watch] + [w.proc.sentinel for w in watch], timeout)
        self._check_starting(ready)
        for slot, w in enumerate(self.workers):
            if w.key is None:
                continue
            if w.conn in ready:
                out = self._receive(slot)
                if out is not None:
                    done.append(out)
                    continue
            if w.proc.sentinel in ready or not w.proc.is_alive():
                done.append(self._receive(slot) or self._lost(slot))  # a result sent before it died counts
            elif self.timeout_s is not None and time.monotonic() - w.started > self.timeout_s:
                done.append(self._lost(slot, timed_out=True))
        return done

    def close(self) -> None:
        """Stop every worker: idle ones are asked to exit, busy ones are killed."""
        for w in self.workers:
            w.stop(kill=w.key is not None)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_tasks(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], workers: int,
              on_done: Callable[[int, Any], None] | None = None,
              on_message: Callable[[Any], None] | None = None,
              on_lost: Callable[[int, str], Any] | None = None) -> list[Any]:
    """`fn(*task)` (plus a message sink when `on_message` is given) for every task; results in task order.

    `on_done(i, result)` is called as each task finishes. An exception a task raises is raised here (the other
    tasks are stopped). A task whose worker died gets `on_lost(i, reason)` as its result, or, without it,
    stops the run with `WorkerDied`."""
    if workers < 1:
        raise UserError("--workers must be at least 1")
    results: list[Any] = [None] * len(tasks)
    if workers <= 1 or len(tasks) <= 1:
        here: tuple[Any, ...] = () if on_message is None else (_Sink(on_message),)
        for i, t in enumerate(tasks):
            results[i] = fn(*t, *here)
            if on_done is not None:
                on_done(i, results[i])
        return results
    todo = deque(range(len(tasks)))
    left = len(tasks)
    with WorkerPool(min(workers, len(tasks)), on_message=on_message) as pool:
        while left:
            for slot in pool.idle():
                if not todo:
                    break
                i = todo.popleft()
                pool.start(slot, i, fn, tasks[i], sink=on_message is not None)
            for out in pool.wait(0.2):
                if out.status == "raised":
                    raise out.value
                if out.status != "done":
                    if on_lost is None:
                        raise WorkerDied(f"{out.value} while running task {out.key + 1} of {len(tasks)}")
                    results[out.key] = on_lost(out.key, out.value)
                else:
                    results[out.key] = out.value
                left -= 1
                if on_done is not None:
                    on_done(out.key, results[out.key])
    return results
