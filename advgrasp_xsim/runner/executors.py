"""Executors: where jobs run. `local`: spawned worker processes on this machine; `ray`: Ray tasks on a cluster.

Both take a payload (job kind, spec, label, mesh shas, scene) and hand back `runner.work.execute`'s output;
neither touches the store (the driver writes it). A worker that dies mid-job (a segfault, the OOM killer)
or overruns the per-job time limit yields a `failed` output with the reason, and a fresh worker takes its
place, so the run goes on.

Local workers are long-lived (engine scenes are reused between consecutive jobs of the same scene: the
driver gives an idle worker a job of its last scene when there is one) and die with the driver (Linux
parent-death signal), so a killed run leaves no orphans computing.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import signal
import tempfile
import time
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner.store import mesh_path

#: (slot id, that slot's last scene or None)
Idle = tuple[int, str | None]


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux: orphans finish their job and exit
        pass


def _worker_main(conn: Connection, store: str) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    from advgrasp_xsim.backends.versions import quiet_in_this_process
    from advgrasp_xsim.runner.work import execute

    quiet_in_this_process()  # the driver said it once for the run

    def meshes(sha: str) -> Path:
        return mesh_path(store, sha)

    try:
        conn.send("ready")  # imports done: the per-job clock starts only now
    except OSError:
        return
    while True:
        try:
            payload = conn.recv()
        except (EOFError, OSError):
            return
        if payload is None:
            return
        try:
            conn.send(execute(payload, meshes))
        except (BrokenPipeError, OSError):
            return


def death_reason(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = {"SIGSEGV": " (segmentation fault)",
                "SIGKILL": " (killed: out of memory, or by another process?)"}.get(name, "")
        return f"worker process died from {name}{hint}"
    return f"worker process exited with code {exitcode}"


def _failed(reason: str, started: float) -> dict[str, Any]:
    return {"status": "failed", "reason": reason, "record": {"job_seconds": time.monotonic() - started}}


class _Worker:
    def __init__(self, ctx: Any, store: str):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, store), daemon=True)
        self.proc.start()
        child.close()
        self.key: str | None = None
        self.started = 0.0
        self.scene: str | None = None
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


class LocalExecutor:
    """A pool of `workers` spawned processes with crash detection and a per-job time limit (seconds)."""

    def __init__(self, workers: int, store: str | Path, timeout_s: float | None):
        if workers < 1:
            raise UserError("--workers must be at least 1")
        self.ctx = mp.get_context("spawn")
        self.store = str(store)
        self.timeout_s = timeout_s
        self.workers = [_Worker(self.ctx, self.store) for _ in range(workers)]
        self._unstarted: list[tuple[str, dict[str, Any]]] = []  # jobs whose worker died as they were handed over

    @property
    def slots(self) -> int:
        return len(self.workers)

    def idle(self) -> list[Idle]:
        return [(i, w.scene) for i, w in enumerate(self.workers) if w.key is None and w.ready]

    def busy(self) -> int:
        return sum(w.key is not None for w in self.workers)

    def _check_starting(self, ready: list[Any]) -> None:
        """Workers still importing: mark the ones that said so ready, replace the ones that died."""
        for slot, w in enumerate(self.workers):
            if w.ready:
                continue
            if w.conn in ready:
                try:
                    w.ready = w.conn.recv() == "ready"
                except (EOFError, OSError):
                    self._replace(slot)
            elif w.proc.sentinel in ready or not w.proc.is_alive():
                self._replace(slot)

    def start(self, slot: int, key: str, payload: dict[str, Any]) -> None:
        w = self.workers[slot]
        try:
            w.conn.send(payload)
        except OSError:  # the idle worker died: the job fails (a resume runs it again), a new worker starts
            exitcode = w.proc.exitcode
            self._replace(slot)
            self._unstarted.append((key, _failed(f"{death_reason(exitcode)} before the job started",
                                                 time.monotonic())))
            return
        w.key, w.started, w.scene = key, time.monotonic(), payload.get("scene")

    def _replace(self, slot: int) -> None:
        self.workers[slot].stop(kill=True)
        self.workers[slot] = _Worker(self.ctx, self.store)

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        """Outputs of the jobs that finished (or died, or timed out) within `timeout` seconds."""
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
            key = w.key
            if w.conn in ready:
                try:
                    out = w.conn.recv()
                except (EOFError, OSError):
                    w.proc.join(timeout=5.0)
                    out = _failed(death_reason(w.proc.exitcode), w.started)
                    self._replace(slot)
                else:
                    w.key = None
                done.append((key, out))
            elif w.proc.sentinel in ready or not w.proc.is_alive():
                w.proc.join(timeout=5.0)
                done.append((key, _failed(death_reason(w.proc.exitcode), w.started)))
                self._replace(slot)
            elif self.timeout_s is not None and time.monotonic() - w.started > self.timeout_s:
                done.append((key, _failed(f"timed out after {self.timeout_s:g} s (--timeout)", w.started)))
                self._replace(slot)
        return done

    def close(self) -> None:
        for w in self.workers:
            w.stop(kill=w.key is not None)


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
