"""The driver of `bench run`: plan the jobs, skip the finished ones, feed the executor, commit every result.

Flow: load and verify the suite -> copy the origin meshes into the store -> plan every job (runner.jobs) ->
insert the new ones, reset interrupted ones -> loop: give each idle worker a ready job (one of its last
scene first, attacks next: they unlock measurements), commit each output in one transaction as it arrives.
A measurement waits on its attack; when the attack failed, the measurement is recorded failed with the
attack's reason (nothing asked for is silently dropped). An `origin:F` hold also waits on its original's
MinGF (`JobSpec.reference`) and is given F x that force; without a usable MinGF it is recorded with the reason
and is no result (runner.jobs.hold_grip).
"""

from __future__ import annotations

import importlib.util
import os
import time
from collections import Counter, deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from advgrasp_xsim import __version__ as PACKAGE_VERSION
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner.jobs import JobSpec, Selection, Settings, hold_grip, plan, settings_hash, sha256_text
from advgrasp_xsim.runner.store import FINISHED, RECORD_TYPES, Store, StoreWriteError, mesh_path, write_mesh
from advgrasp_xsim.suite.model import Suite, load_suite, verify_meshes

QUICK_OBJECTS: tuple[str, ...] = ("mustard_bottle", "tomato_soup_can", "banana", "potted_meat_can")
QUICK_RANKS: tuple[int, ...] = (1,)


@dataclass
class RunConfig:
    """A bench run's arguments besides the selection and the job settings."""

    suite_file: Path
    store: Path
    objects_dir: Path
    executor: str = "local"
    workers: int | None = None
    timeout_s: float | None = 3600.0
    ray_address: str | None = None
    progress: str = "auto"  # auto | rich | plain | off
    plain_interval_s: float = 30.0


def check_classifier(name: str | None) -> None:
    """Fail before the run starts when the classifier cannot be loaded (a missing torch is one line)."""
    if name is None:
        return
    if ":" in name:
        module = name.partition(":")[0]
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            raise UserError(f"--classifier {name}: module {module!r} not found")
        return
    if importlib.util.find_spec("torch") is None:
        raise UserError(f"--classifier {name} needs PyTorch: pip install torch")
    try:
        found = importlib.util.find_spec("advgrasp_xsim.dnn.api") is not None
    except ImportError:
        found = False
    if not found:
        raise UserError(f"--classifier {name} needs advgrasp_xsim.dnn (the DNN classifiers), not in this install")


def store_origin_meshes(store: Path, suite: Suite, objects_dir: Path, names: list[str]) -> dict[str, str]:
    """Copy each origin mesh into the store's mesh directory; object name -> sha256 of the stored file."""
    import trimesh

    out: dict[str, str] = {}
    for name in names:
        o = suite.object(name)
        src = objects_dir / o.mesh_file
        if src.suffix.lower() == ".obj":
            out[name] = write_mesh(store, src.read_bytes())  # the same bytes: sha == the suite's pin
        else:
            mesh = trimesh.load(src, force="mesh", process=False)
            out[name] = write_mesh(store, trimesh.exchange.obj.export_obj(mesh, include_normals=False).encode())
    return out


def build_record(job: JobSpec, out: dict[str, Any], mesh_sha: str | None) -> dict[str, Any]:
    """The result record (runner.records) of a finished job, as JSON data, validated by its model."""
    s = job.spec
    g = s["grasp"]
    rec: dict[str, Any] = {
        "key": job.key, "grasp": {"object": s["object"]["name"], "family": g["family"], "rank": g["rank"],
                                  "gripper": g["grasp"]["gripper"]},
        "settings_hash": settings_hash(s), "seed": s["seed"], "status": out["status"], "reason": out.get("reason"),
        **out.get("record", {})}
    if job.kind == "attack":
        rec.update(method=s["method"], mesh_sha256=mesh_sha)
        rec.setdefault("seconds", rec.get("job_seconds"))
    elif job.kind == "measure":
        rec.update(variant=s["variant"], attack_key=s["attack_key"], engine=s["engine"], metric=s["metric"],
                   mode=s["mode"], fingertip=s["fingertip"], contact_model=s["contact_model"], mesh_sha256=mesh_sha,
                   gripper_model=s.get("gripper_model", "parametric"), profile=s.get("profile"))
        if "pose_sample" in s:
            rec["pose_sample"] = s["pose_sample"]["index"]
        if s["metric"] == "hold":
            o = s["options"]
            rec["hold_force"] = o.get("hold_force") or f"{o['grip_force_n']:g}"
        rec.setdefault("engine_version", s.get("engine_version"))
        rec.setdefault("wall_seconds", rec.get("job_seconds"))
    else:
        rec.update(variant=s["variant"], attack_key=s["attack_key"], classifier=s["classifier"],
                   threshold=s["threshold"], weights_sha256=s.get("weights_sha256"))
    record_type: type[BaseModel] = RECORD_TYPES[job.kind]
    return record_type.model_validate(rec).model_dump(mode="json")


class _Reporter:
    """A run's progress (progress.make_progress): a bar per group on a terminal, else the `line()` every
    `interval_s` seconds, and once at the start and at the end."""

    def __init__(self, mode: str, totals: Counter, done: Counter, failed: Counter, interval_s: float):
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        from advgrasp_xsim.progress import console, make_progress

        self.totals, self.done, self.failed = totals, done, failed
        self.start_done: int | None = None  # jobs finished when this run's first update came (earlier runs')
        self.bar = make_progress(TextColumn("{task.description:>10}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                                 TextColumn("ETA"), TimeRemainingColumn(), console=console, mode=mode,
                                 period_s=interval_s, render=self.line, eager=True)
        self.tasks = {g: self.bar.add_task(g, total=n, completed=done[g], failed=failed[g])
                      for g, n in [("all", sum(totals.values())), *sorted(totals.items())]}
        self.bar.start()

    def _eta(self, elapsed_s: float) -> str:
        total, now_done = sum(self.totals.values()), sum(self.done.values())
        ran = now_done - (self.start_done or 0)
        if ran <= 0:
            return "?"
        left = elapsed_s / ran * (total - now_done)
        return f"{left / 60:.0f} min" if left >= 60 else f"{left:.0f} s"

    def line(self, elapsed_s: float) -> str:
        parts = ", ".join(f"{g} {self.done[g]}/{n}" for g, n in sorted(self.totals.items()))
        return (f"bench: {sum(self.done.values())}/{sum(self.totals.values())} jobs done ({parts}); "
                f"{sum(self.failed.values())} failed; elapsed {elapsed_s:.0f} s; ETA {self._eta(elapsed_s)}")

    def update(self) -> None:
        if self.start_done is None:
            self.start_done = sum(self.done.values())
        for g, t in self.tasks.items():
            if g == "all":
                self.bar.update(t, completed=sum(self.done.values()), failed=sum(self.failed.values()))
            else:
                self.bar.update(t, completed=self.done[g], failed=self.failed[g])

    def close(self) -> None:
        self.bar.stop()


def _group(job: JobSpec) -> str:
    return job.spec["engine"] if job.kind == "measure" else {"attack": "attacks", "classify": "classifier"}[job.kind]


def run_bench(cfg: RunConfig, sel: Selection, st: Settings) -> dict[str, Any]:
    """Run (or resume) a benchmark; returns a summary: jobs by status, this run's wall time."""
    suite = load_suite(cfg.suite_file)
    for name in sel.objects:
        suite.object(name)
    verify_meshes(suite, cfg.objects_dir, sel.objects)
    check_classifier(st.classifier)
    jobs = plan(suite, sel, st)
    if not jobs:
        raise UserError("the selection holds no grasp: check --objects, --families and --ranks against the suite")
    store = Store(cfg.store)
    try:
        return _run(cfg, sel, st, suite, jobs, store)
    finally:
        store.close()


@dataclass
class _Queues:
    """The jobs of one run by state: ready attacks, ready jobs per engine scene, jobs waiting on their attack or
    reference, the running ones, the adversarial mesh of every finished attack and the grip of every released
    `origin:F` hold."""

    attacks: deque[JobSpec] = field(default_factory=deque)
    scenes: dict[str, deque[JobSpec]] = field(default_factory=dict)
    waiting: dict[str, list[JobSpec]] = field(default_factory=dict)  # attack or reference key -> jobs waiting on it
    blockers: dict[str, set[str]] = field(default_factory=dict)  # job key -> the keys it still waits on
    running: dict[str, JobSpec] = field(default_factory=dict)
    mesh_of: dict[str, str] = field(default_factory=dict)
    grip: dict[str, float] = field(default_factory=dict)  # origin:F hold key -> its grip force, N

    def release(self, j: JobSpec) -> None:
        if j.kind == "attack":
            self.attacks.append(j)
        else:
            self.scenes.setdefault(j.scene or f"classify:{j.key}", deque()).append(j)

    def ready(self) -> bool:
        return bool(self.attacks or any(self.scenes.values()))


class _Tally:
    """Finished jobs per group (this run and before), and the failed ones; commits records to the store."""

    def __init__(self, store: Store, jobs: list[JobSpec]):
        self.store = store
        self.totals: Counter = Counter(_group(j) for j in jobs)
        self.done: Counter = Counter()
        self.failed: Counter = Counter()
        self.settled: set[str] = set()  # keys committed in this run

    def commit(self, j: JobSpec, out: dict[str, Any], mesh_sha: str | None) -> None:
        self.settled.add(j.key)
        rec = build_record(j, out, mesh_sha)
        self.store.finish(j.key, j.kind, rec)
        self.done[_group(j)] += 1
        if rec["status"] == "failed":
            self.failed[_group(j)] += 1


def _run(cfg: RunConfig, sel: Selection, st: Settings, suite: Suite, jobs: list[JobSpec],
         store: Store) -> dict[str, Any]:
    t_start = time.monotonic()
    origin = {**store.meta("origin_meshes", {}),
              **store_origin_meshes(cfg.store, suite, cfg.objects_dir, sel.objects)}
    run_settings = {"selection": asdict(sel), "settings": asdict(st), "executor": cfg.executor,
                    "workers": cfg.workers, "timeout_s": cfg.timeout_s}
    store.add_jobs(jobs)
    store.set_meta({"suite_file": str(cfg.suite_file), "suite_sha256": sha256_text(cfg.suite_file.read_text()),
                    "package_version": PACKAGE_VERSION, "run_settings": run_settings, "origin_meshes": origin})
    run_id = store.begin_run(PACKAGE_VERSION, run_settings)
    by_key = {j.key: j for j in jobs}
    tally = _Tally(store, jobs)
    q = _Queues()
    reporter = _Reporter(cfg.progress, tally.totals, tally.done, tally.failed, cfg.plain_interval_s)
    _resume(cfg, store, jobs, by_key, tally, q)
    executor = _executor(cfg) if q.ready() else None
    outcome = "finished"
    stopped: StoreWriteError | None = None
    try:
        while executor is not None and (q.ready() or q.running):
            _start_ready(executor, q, origin, store)
            reporter.update()
            for key, out in executor.wait(0.5):
                _finished(cfg, q, origin, tally, key, out)
            reporter.update()
    except KeyboardInterrupt:
        outcome = "interrupted"
    except StoreWriteError as err:  # the run cannot go on; what it committed stays, the same command resumes
        stopped = err
    finally:
        if executor is not None:
            executor.close()
        reporter.close()
    if outcome == "interrupted" or stopped is not None:
        store.note_stop(run_id, "interrupted" if stopped is None else str(stopped))
    if stopped is not None:
        raise stopped
    store.end_run(run_id)
    counts = Counter(s for k, s in store.statuses(by_key).items())
    return {"outcome": outcome, "store": str(cfg.store), "jobs": len(jobs), "by_status": dict(counts),
            "failed": sum(tally.failed.values()), "wall_seconds": time.monotonic() - t_start}


def _resume(cfg: RunConfig, store: Store, jobs: list[JobSpec], by_key: dict[str, JobSpec], tally: _Tally,
            q: _Queues) -> None:
    """Count what the store has finished, queue the rest (ready now, or waiting on an attack or reference of this
    run); a job whose attack or reference finished in an earlier run is resolved against that record now."""
    status = store.statuses(by_key)
    todo: list[JobSpec] = []
    for j in jobs:
        if status[j.key] in FINISHED and not (j.kind == "attack" and _attack_mesh(store, cfg.store, j.key) is None
                                              and status[j.key] == "done"):
            tally.done[_group(j)] += 1
        else:
            todo.append(j)
    todo_keys = {j.key for j in todo}
    for j in todo:
        deps = [d for d in (j.depends_on, j.reference) if d is not None]
        q.blockers[j.key] = set(deps)
        for d in deps:
            if d in todo_keys:
                q.waiting.setdefault(d, []).append(j)
        if not deps:
            q.release(j)
    for j in todo:
        for dep in (j.depends_on, j.reference):
            if dep is not None and dep not in todo_keys:
                _resolve(q, tally, j, dep, store.record(dep))


def _resolve(q: _Queues, tally: _Tally, j: JobSpec, dep: str, rec: dict[str, Any] | None) -> None:
    """`dep` (j's attack or reference) finished with `rec`: record j's failure, or release j when ready."""
    if j.key in tally.settled:
        return
    if dep == j.depends_on:
        if rec is None or rec["status"] != "done" or not rec.get("mesh_sha256"):
            why = (rec or {}).get("reason") or "no result"
            tally.commit(j, {"status": "failed", "reason": f"its attack failed: {why}"}, None)
            return
        q.mesh_of[dep] = rec["mesh_sha256"]
    else:
        force, status, reason = hold_grip(j.spec["options"]["factor"], rec)
        if force is None:
            tally.commit(j, {"status": status, "reason": reason}, None)
            return
        q.grip[j.key] = force
    q.blockers[j.key].discard(dep)
    if not q.blockers[j.key]:
        q.release(j)


def _start_ready(executor: Any, q: _Queues, origin: dict[str, str], store: Store) -> None:
    """Give every idle worker a ready job (of its last scene when there is one)."""
    for slot, last_scene in executor.idle():
        j = _pick(last_scene, q.attacks, q.scenes, list(q.running.values()), executor.slots)
        if j is None:
            break
        meshes = {"origin": origin[j.spec["object"]["name"]]}
        meshes["variant"] = meshes["origin"] if j.depends_on is None else q.mesh_of[j.depends_on]
        spec = j.spec if j.key not in q.grip else {**j.spec, "options": {**j.spec["options"],
                                                                         "grip_force_n": q.grip[j.key]}}
        payload = {"kind": j.kind, "spec": spec, "label": j.label, "meshes": meshes, "scene": j.scene}
        store.mark_running(j.key)
        executor.start(slot, j.key, payload)
        q.running[j.key] = j


def _finished(cfg: RunConfig, q: _Queues, origin: dict[str, str], tally: _Tally, key: str,
              out: dict[str, Any]) -> None:
    """Commit a finished job; the jobs waiting on it (on an attack's mesh, or a hold on its reference MinGF) are
    released or failed."""
    j = q.running.pop(key)
    mesh_sha = None
    if j.kind == "attack" and out["status"] == "done":
        mesh_sha = write_mesh(cfg.store, out.pop("mesh_obj").encode())
        q.mesh_of[j.key] = mesh_sha
    elif j.kind != "attack":
        mesh_sha = origin[j.spec["object"]["name"]] if j.depends_on is None else q.mesh_of.get(j.depends_on)
    out.pop("mesh_obj", None)
    tally.commit(j, out, mesh_sha)
    waiters = q.waiting.pop(j.key, [])
    if waiters:
        rec = tally.store.record(j.key)
        for w in waiters:
            _resolve(q, tally, w, j.key, rec)


def _attack_mesh(store: Store, path: Path, key: str) -> str | None:
    rec = store.record(key)
    sha = None if rec is None else rec.get("mesh_sha256")
    return sha if sha and mesh_path(path, sha).is_file() else None


def _pick(last_scene: str | None, attacks: deque[JobSpec], scenes: dict[str, deque[JobSpec]],
          busy: list[JobSpec], slots: int) -> JobSpec | None:
    """Next job for an idle worker: its last scene's; else an attack while at most half the workers are on
    attacks (attacks unlock measurements, measurements give early results); else a job on a mesh no other
    worker is on (a new mesh is decomposed once, not by two workers at the same time); else any."""
    if last_scene is not None and scenes.get(last_scene):
        return scenes[last_scene].popleft()
    if attacks and (2 * sum(j.kind == "attack" for j in busy) < slots or not any(scenes.values())):
        return attacks.popleft()
    busy_meshes = {j.mesh_id for j in busy}
    busy_scenes = {j.scene for j in busy}
    fallback = None
    if not any(scenes.values()):
        return attacks.popleft() if attacks else None
    for scene, q in scenes.items():
        if q:
            if q[0].mesh_id not in busy_meshes:
                return q.popleft()
            if scene not in busy_scenes:
                fallback = fallback or q
    if fallback is None:
        fallback = next((q for q in scenes.values() if q), None)
    return fallback.popleft() if fallback else None


def _executor(cfg: RunConfig):
    from advgrasp_xsim.runner.executors import LocalExecutor, RayExecutor

    if cfg.executor == "local":
        return LocalExecutor(cfg.workers if cfg.workers is not None else (os.cpu_count() or 1), cfg.store,
                             cfg.timeout_s)
    if cfg.executor == "ray":
        return RayExecutor(cfg.workers, cfg.store, cfg.timeout_s, cfg.ray_address)
    raise UserError(f"--executor must be local or ray, got {cfg.executor!r}")
