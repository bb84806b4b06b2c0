"""Running independent tasks in spawned worker processes, or one after another here: the toolkit's one pool.

`run_tasks(fn, tasks, workers)` calls `fn(*task)` for every task and returns the results in task order. With
`workers` > 1 and more than one task the calls run in that many spawned processes (engines are not fork-safe,
and the parent imports none); otherwise in this process. `on_done(i, result)` is called as each task
finishes; with `on_message`, each call also gets a last argument, a sink whose `put(item)` reaches
`on_message(item)` in this process (progress from inside a worker).

Used by the protocol jobs of `xsim`, the demo and the attack's simulation in the loop (protocols.jobs) and by
the suite build. The benchmark runner's executors (runner/executors.py) add what a long run needs on top:
long-lived workers that keep their engine scenes, crash detection, per-job time limits and Ray.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import ExitStack
from typing import Any

from advgrasp_xsim.errors import UserError


class _Sink:
    """Calls `on_message(item)` for each `put(item)` (the in-process stand-in for a worker's queue)."""

    def __init__(self, on_message: Callable[[Any], None]):
        self.on_message = on_message

    def put(self, item: Any) -> None:
        self.on_message(item)


def _drain(updates: Any, sink: _Sink, timeout: float | None) -> None:
    """Pass queued messages on: wait up to `timeout` seconds for the first, or none when it is None."""
    try:
        sink.put(updates.get(timeout=timeout) if timeout is not None else updates.get_nowait())
    except queue.Empty:
        return
    while True:
        try:
            sink.put(updates.get_nowait())
        except queue.Empty:
            return


def run_tasks(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], workers: int,
              on_done: Callable[[int, Any], None] | None = None,
              on_message: Callable[[Any], None] | None = None) -> list[Any]:
    """`fn(*task)` (plus a message sink when `on_message` is given) for every task; results in task order."""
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
    ctx = mp.get_context("spawn")
    with ExitStack() as stack:
        updates = None if on_message is None else stack.enter_context(ctx.Manager()).Queue()
        pool = stack.enter_context(ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx))
        extra: tuple[Any, ...] = () if updates is None else (updates,)
        futures: dict[Future, int] = {pool.submit(fn, *t, *extra): i for i, t in enumerate(tasks)}
        pending = set(futures)
        sink = None if on_message is None else _Sink(on_message)
        while pending:
            if updates is not None and sink is not None:
                _drain(updates, sink, 0.2)
            else:
                wait_one(pending, 0.2)
            for f in [f for f in pending if f.done()]:
                i = futures[f]
                pending.discard(f)
                results[i] = f.result()
                if on_done is not None:
                    on_done(i, results[i])
        if updates is not None and sink is not None:
            _drain(updates, sink, None)  # progress messages still queued
    return results


def wait_one(pending: set[Future], timeout: float) -> None:
    """Block until one of `pending` finishes, or `timeout` seconds."""
    from concurrent.futures import FIRST_COMPLETED, wait

    wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
