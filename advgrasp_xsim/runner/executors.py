"""Executors: where jobs run. `local`: spawned worker processes on this machine; `ray`: Ray tasks on a cluster.

Both take a payload (job kind, spec, label, mesh shas, scene) and hand back `runner.work.execute`'s output;
neither touches the store (the driver writes it). A worker that dies mid-job (a segfault, the OOM killer)
or overruns the per-job time limit yields a `failed` output with the reason, and a fresh worker takes its
place, so the run goes on.

Local workers are the toolkit's `executor.WorkerPool`: long-lived (engine scenes are reused between consecutive
jobs of the same scene: the driver gives an idle worker a job of its last scene when there is one), and they die
with the driver, so a killed run leaves no orphans computing.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.executor import Outcome, WorkerPool
from advgrasp_xsim.runner.store import mesh_path

#: (slot id, that slot's last scene or None)
Idle = tuple[int, str | None]


def _worker_init() -> None:
    from advgrasp_xsim.backends.versions import quiet_in_this_process
    from advgrasp_xsim.runner import work  # noqa: F401 - imported before the worker says it is ready

    quiet_in_this_process()  # the driver said it once for the run


def _execute_local(store: str, payload: dict[str, Any]) -> dict[str, Any]:
    """A local job: its meshes are read from the store's mesh directory."""
    from advgrasp_xsim.runner.work import execute

    return execute(payload, lambda sha: mesh_path(store, sha))


def _failed(reason: str, started: float) -> dict[str, Any]:
    return {"status": "failed", "reason": reason, "record": {"job_seconds": time.monotonic() - started}}


def _output(out: Outcome) -> dict[str, Any]:
    """A job's output from the pool's outcome: a lost or raising job is a failed one, with its reason."""
    if out.status == "done":
        return out.value
    if out.status == "raised":
        return _failed(f"{type(out.value).__name__}: {out.value}".splitlines()[0][:500], out.started)
    return _failed(out.value + " (--timeout)" if out.status == "timed_out" else out.value, out.started)


class LocalExecutor:
    """A `WorkerPool` of `workers` processes running `runner.work.execute`, with a per-job time limit (seconds)."""

    def __init__(self, workers: int, store: str | Path, timeout_s: float | None):
        self.store = str(store)
        self.pool = WorkerPool(workers, initializer=_worker_init, timeout_s=timeout_s)

    @property
    def slots(self) -> int:
        return self.pool.slots

    def idle(self) -> list[Idle]:
        return [(i, self.pool.tag(i)) for i in self.pool.idle()]

    def busy(self) -> int:
        return self.pool.busy()

    def start(self, slot: int, key: str, payload: dict[str, Any]) -> None:
        self.pool.start(slot, key, _execute_local, (self.store, payload), tag=payload.get("scene"))

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        """Outputs of the jobs that finished (or died, or timed out) within `timeout` seconds."""
        return [(out.key, _output(out)) for out in self.pool.wait(timeout)]

    def close(self) -> None:
        self.pool.close()


# ---- Ray -----------------------------------------------------------------------------------------------------
_MESH_TMP: Path | None = None


def _ray_execute(payload: dict[str, Any], *mesh_texts: bytes) -> dict[str, Any]:
    """A Ray task: the meshes arrive as bytes (a cluster node need not see the driver's disk)."""
    global _MESH_TMP
    from advgrasp_xsim.runner.work import execute

    if _MESH_TMP is None:
        _MESH_TMP = Path(tempfile.mkdtemp(prefix="advgrasp_bench_"))
    for sha, data in zip(payload["mesh_order"], mesh_texts):
        p = _MESH_TMP / f"{sha}.obj"
        if not p.is_file():
            tmp = p.with_suffix(".tmp")
            tmp.write_bytes(data)
            tmp.replace(p)
    return execute(payload, lambda sha: _MESH_TMP / f"{sha}.obj")


class RayExecutor:
    """Jobs as Ray tasks, at most `slots` in flight; the store stays with the driver."""

    def __init__(self, workers: int | None, store: str | Path, timeout_s: float | None, address: str | None):
        try:
            import ray
        except ImportError:
            raise UserError('--executor ray needs Ray: pip install -e ".[cluster]"') from None
        self.ray = ray
        if not ray.is_initialized():
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False,
                         runtime_env={"env_vars": {"PYTHONPATH": _pythonpath()}} if _pythonpath() else None)
            except (ConnectionError, ValueError, RuntimeError) as err:
                raise UserError(f"cannot start or reach Ray{f' at {address}' if address else ''}: {err}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        n = workers if workers is not None else cpus
        if n < 1:
            raise UserError("--workers must be at least 1")
        self.n = n
        self.store = str(store)
        self.timeout_s = timeout_s
        self.remote = ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
        self.refs: dict[Any, tuple[int, str, float]] = {}
        self.mesh_refs: dict[str, Any] = {}
        self.free = list(range(n))

    @property
    def slots(self) -> int:
        return self.n

    def idle(self) -> list[Idle]:
        return [(i, None) for i in self.free]

    def busy(self) -> int:
        return len(self.refs)

    def _mesh(self, sha: str) -> Any:
        if sha not in self.mesh_refs:
            self.mesh_refs[sha] = self.ray.put(mesh_path(self.store, sha).read_bytes())
        return self.mesh_refs[sha]

    def start(self, slot: int, key: str, payload: dict[str, Any]) -> None:
        shas = sorted(set(payload["meshes"].values()))
        ref = self.remote.remote({**payload, "mesh_order": shas}, *[self._mesh(s) for s in shas])
        self.free.remove(slot)
        self.refs[ref] = (slot, key, time.monotonic())

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        if not self.refs:
            time.sleep(min(timeout, 0.05))
            return []
        ready, _ = self.ray.wait(list(self.refs), num_returns=len(self.refs), timeout=timeout)
        done: list[tuple[str, dict[str, Any]]] = []
        for ref in ready:
            slot, key, _ = self.refs.pop(ref)
            self.free.append(slot)
            try:
                out = self.ray.get(ref)
            except Exception as err:  # noqa: BLE001 - a crashed or cancelled task is a failed job, with its reason
                out = {"status": "failed", "reason": f"ray task failed: {type(err).__name__}: "
                                                     f"{str(err).splitlines()[0] if str(err) else ''}"[:500],
                       "record": {}}
            done.append((key, out))
        if self.timeout_s is not None:
            now = time.monotonic()
            for ref, (slot, key, t0) in list(self.refs.items()):
                if now - t0 > self.timeout_s:
                    self.ray.cancel(ref, force=True)
                    self.refs.pop(ref)
                    self.free.append(slot)
                    done.append((key, {"status": "failed", "reason": f"timed out after {self.timeout_s:g} s "
                                                                      "(--timeout)", "record": {}}))
        return done

    def close(self) -> None:
        for ref in list(self.refs):
            self.ray.cancel(ref, force=True)
        self.refs.clear()


def _pythonpath() -> str | None:
    import os

    return os.environ.get("PYTHONPATH") or None
