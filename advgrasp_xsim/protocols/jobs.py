"""Running protocol jobs (one metric in one engine on one object) in parallel processes, with progress.

Shared by the `xsim` command, the demo and the attack's simulation in the loop: each job builds its own backend,
runs `protocols.measure` and returns its result as JSON data, or a one-line error (an engine that fails, or
whose worker process dies, must not stop the others). Jobs run in spawned processes when more than one worker
is asked for (`executor.run_tasks`: engines are not fork-safe in general, and the parent imports none), else one
after another in this process.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from advgrasp_xsim.backends.decomposition import convex_pieces
from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.executor import run_tasks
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
            pieces = backend.pieces
            geometry = None if pieces is None else {"method": pieces.method, "pieces": len(pieces.hulls)}
            return {"result": res.model_dump(mode="json"), "collision": geometry}
    except UserError as err:
        return {"error": str(err)}
    except Exception as err:  # noqa: BLE001 - one engine failing must not stop the others; reported, not hidden
        return {"error": f"{engine} failed: {type(err).__name__}: {err}"}


def prepare(objects: list[RigidObject]) -> None:
    """Decompose each object once here (a deformed one's origin), so parallel jobs read the cache instead of
    racing to build it."""
    for obj in objects:
        convex_pieces(obj.deformed_from or obj)


def _run(job: Job, index: int, updates: Any) -> dict[str, Any]:
    return run_job(job.engine, job.metric, job.mode, job.obj, job.grasp, job.cm, job.fingertip, job.opts,
                   job.analytic, index, updates, job.gripper_model)


def run_jobs(jobs: list[Job], workers: int, on_progress: JobProgress | None = None,
             on_done: Callable[[int, dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every job (in `workers` processes when > 1); results in job order, each {"result": ...} or {"error": ...}."""
    if workers < 1:
        raise UserError("--workers must be at least 1")
    prepare(list({id(j.obj): j.obj for j in jobs}.values()))

    def message(item: tuple[int, int, str]) -> None:
        if on_progress is not None:
            on_progress(*item)

    def lost(i: int, reason: str) -> dict[str, Any]:  # a crashed engine fails its job, not the others
        return {"error": f"{jobs[i].engine} failed: {reason}"}

    return run_tasks(_run, [(j, i) for i, j in enumerate(jobs)], workers, on_done=on_done, on_message=message,
                     on_lost=lost)
