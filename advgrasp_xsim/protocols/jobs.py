"""Running protocol jobs (one metric in one engine on one object) in parallel processes, with progress.

Shared by the `xsim` command, the demo and the attack's simulation in the loop: each job builds its own backend,
runs `protocols.measure` and returns its result as JSON data, or a one-line error (an engine that fails must not
stop the others). Jobs run in spawned processes when more than one worker is asked for (engines are not fork-safe
in general, and the parent imports none), else one after another in this process.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from advgrasp_xsim.backends.decomposition import convex_pieces
from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols.measure import MetricOptions, measure

#: (job index, trials so far, what is being tested)
JobProgress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class Job:
    """One metric in one engine: what `run_job` needs (picklable, sent to a worker process)."""

    engine: str
    metric: str
    mode: str
    obj: RigidObject
    grasp: Grasp
    cm: ContactModel
    fingertip: str
    opts: MetricOptions
    analytic: float | None
    gripper_model: str = "parametric"


def run_job(engine: str, metric: str, mode: str, obj: RigidObject, grasp: Grasp, cm: ContactModel,
            fingertip: str, opts: MetricOptions, analytic: float | None, job: int,
            updates: Any | None = None, gripper_model: str = "parametric") -> dict[str, Any]:
    """One metric in one engine, in whatever process it is called: the result as JSON data, or an error.

    `analytic` steers the fast search's first probe for MinGF and MaxLM (never MaxED's); `updates` receives
    (job, trials, label) tuples (anything with a `put`)."""
    def progress(n: int, label: str) -> None:
        if updates is not None:
            updates.put((job, n, label))

    try:
        backend = get_backend(engine, gripper_model=gripper_model)
        with backend:
            backend.setup(obj, grasp, cm, fingertip)
            res = measure(backend, metric, mode, opts, analytic, progress)  # type: ignore[arg-type]
            return {"result": res.model_dump(mode="json")}
    except UserError as err:
        return {"error": str(err)}
    except Exception as err:  # noqa: BLE001 - one engine failing must not stop the others; reported, not hidden
        return {"error": f"{engine} failed: {type(err).__name__}: {err}"}


class _Sink:
    """Turns queued (job, trials, label) tuples into progress callbacks."""

    def __init__(self, on_progress: JobProgress | None):
        self.on_progress = on_progress

    def put(self, item: tuple[int, int, str]) -> None:
        if self.on_progress is not None:
            self.on_progress(*item)


def prepare(objects: list[RigidObject]) -> None:
    """Decompose each object once here, so parallel jobs read the cache instead of racing to build it."""
    for obj in objects:
        convex_pieces(obj)


def run_jobs(jobs: list[Job], workers: int, on_progress: JobProgress | None = None,
             on_done: Callable[[int, dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every job (in `workers` processes when > 1); results in job order, each {"result": ...} or {"error": ...}."""
    if workers < 1:
        raise UserError("--workers must be at least 1")
    prepare(list({id(j.obj): j.obj for j in jobs}.values()))
    sink = _Sink(on_progress)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for i, j in enumerate(jobs):
            results[i] = run_job(j.engine, j.metric, j.mode, j.obj, j.grasp, j.cm, j.fingertip, j.opts,
                                 j.analytic, i, sink, j.gripper_model)
            if on_done is not None:
                on_done(i, results[i])  # type: ignore[arg-type]
        return results  # type: ignore[return-value]
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        updates = manager.Queue()
        futures: dict[Future, int] = {
            pool.submit(run_job, j.engine, j.metric, j.mode, j.obj, j.grasp, j.cm, j.fingertip, j.opts, j.analytic,
                        i, updates, j.gripper_model): i
            for i, j in enumerate(jobs)
        }
        pending = set(futures)
        while pending:
            try:
                sink.put(updates.get(timeout=0.2))
            except queue.Empty:
                pass
            for f in [f for f in pending if f.done()]:
                i = futures[f]
                pending.discard(f)
                results[i] = f.result()
                if on_done is not None:
                    on_done(i, results[i])  # type: ignore[arg-type]
        while True:  # progress messages still queued
            try:
                sink.put(updates.get_nowait())
            except queue.Empty:
                break
    return results  # type: ignore[return-value]
