"""The benchmark's results store: one SQLite file (WAL) plus a content-addressed mesh directory beside it.

Only the driver of a run writes. Every finished job is committed in one transaction that sets its state and
inserts its full result record (the `runner.records` model as JSON, with package version, engine and
version, settings hash and seed in columns), so a kill -9 at any moment loses at most the jobs that were
still running, and SQLite's journal keeps the file consistent. A job found `running` when a run starts was
interrupted and is run again. Meshes are written (atomically, by rename) before the row that names them.

Tables (schema version `SCHEMA_VERSION`, docs/BENCHMARK.md):
- `schema_version(version)`: one row;
- `meta(name, value)`: JSON values: suite_file, suite_sha256, package_version, run_settings, origin_meshes;
- `jobs(key, kind, status, depends_on, object, family, rank, variant, engine, metric, label, spec, attempts,
  started_at, finished_at, reason)`: every job any run of this store planned, with its hashed inputs `spec`;
- `results(key, kind, status, record, package_version, engine, engine_version, settings_hash, seed,
  mesh_sha256, finished_at)`: one row per finished job (done, invalid or failed);
- `runs(id, started_at, finished_at, package_version, settings)`: one row per `bench run`.

Meshes: `mesh_path(store, sha)` = `<store>.meshes/<sha256>.obj`, the sha256 of the file's bytes: every
adversarial mesh, and a copy of each origin mesh (so a report can draw both without the objects directory).

Faults: one writer at a time (an exclusive lock on `<store>.lock`, which names the holder's process, so a
second run is refused naming it). A store that cannot be written any more (its file system full, an I/O
error, the mesh directory read-only) raises `StoreWriteError`, one line: the run stops there, every job
committed before stays, and the same command resumes once the cause is fixed. Why a run stopped is kept in
`meta` (`stop:<run id>`) when the store still takes that one small write; `bench status` shows each run's end.
"""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

from advgrasp_xsim.errors import UserError
from advgrasp_xsim.runner.jobs import JobSpec, canonical_json
from advgrasp_xsim.runner.records import AttackRecord, BenchmarkData, ClassifierRecord, MeasurementRecord

SCHEMA_VERSION = 1
FINISHED = ("done", "invalid", "unreachable")  # a resumed run skips these; failed and interrupted jobs run again

_SCHEMA = """
CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
    key TEXT PRIMARY KEY, kind TEXT NOT NULL, status TEXT NOT NULL, depends_on TEXT,
    object TEXT, family TEXT, rank INTEGER, variant TEXT, engine TEXT, metric TEXT, label TEXT,
    spec TEXT NOT NULL, attempts INTEGER NOT NULL DEFAULT 0, started_at REAL, finished_at REAL, reason TEXT);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status);
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY REFERENCES jobs (key), kind TEXT NOT NULL, status TEXT NOT NULL, record TEXT NOT NULL,
    package_version TEXT, engine TEXT, engine_version TEXT, settings_hash TEXT, seed INTEGER,
    mesh_sha256 TEXT, finished_at REAL);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT, started_at REAL, finished_at REAL, package_version TEXT, settings TEXT);
"""

RECORD_TYPES: dict[str, type[AttackRecord] | type[MeasurementRecord] | type[ClassifierRecord]] = {
    "attack": AttackRecord, "measure": MeasurementRecord, "classify": ClassifierRecord}


def mesh_dir(store_path: str | Path) -> Path:
    """The store's mesh directory: `<store>.meshes` beside the store file."""
    p = Path(store_path)
    return p.with_name(p.name + ".meshes")


def mesh_path(store_path: str | Path, sha256: str) -> Path:
    """Where the mesh with this sha256 (of the OBJ file's bytes) is kept: `<store>.meshes/<sha256>.obj`."""
    return mesh_dir(store_path) / f"{sha256}.obj"


class StoreWriteError(UserError):
    """The store (database or mesh directory) cannot be written: a run cannot go on, but keeps what it has."""


RESUME_HINT = "every finished job is kept; fix that and run the same command to resume"


def _write_error(what: Path, err: BaseException) -> StoreWriteError:
    why = getattr(err, "strerror", None) or " ".join(str(err).split()) or type(err).__name__
    return StoreWriteError(f"cannot write the store {what}: {why}; {RESUME_HINT}")


def write_mesh(store_path: str | Path, data: bytes) -> str:
    """Store mesh bytes content-addressed (atomic, fsynced); returns their sha256. StoreWriteError if the
    mesh directory cannot take it (full, read-only)."""
    import hashlib

    sha = hashlib.sha256(data).hexdigest()
    target = mesh_path(store_path, sha)
    if target.is_file():
        return sha
    tmp = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except OSError as err:
        raise _write_error(target.parent, err) from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return sha


def _check_sqlite(path: Path) -> None:
    """A non-empty file that does not start with SQLite's header is not a store (checked before opening)."""
    if path.exists() and not path.is_file():
        raise UserError(f"{path} is not a file")
    if path.is_file() and path.stat().st_size > 0:
        with open(path, "rb") as f:
            head = f.read(16)
        if head != b"SQLite format 3\x00":
            raise UserError(f"{path} is not a benchmark store (not an SQLite database)")


def _check_schema(con: sqlite3.Connection, path: Path, writable: bool) -> None:
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.DatabaseError as err:
        raise UserError(f"{path} is not a benchmark store ({err})") from None
    if "schema_version" not in tables:
        if tables - {"sqlite_sequence"}:
            raise UserError(f"{path} is an SQLite database but not a benchmark store (no schema_version table)")
        if not writable:
            raise UserError(f"{path} is an empty store: run `bench run` first")
        return
    row = con.execute("SELECT max(version) FROM schema_version").fetchone()
    version = row[0] if row else None
    if version is None:
        raise UserError(f"{path}: benchmark store without a schema version")
    if version > SCHEMA_VERSION:
        raise UserError(f"{path}: store schema version {version} is newer than this toolkit's ({SCHEMA_VERSION}); "
                        "upgrade advgrasp-xsim to read it")
    if version < SCHEMA_VERSION:  # pragma: no cover - no older schema exists yet
        raise UserError(f"{path}: store schema version {version} is older than {SCHEMA_VERSION}; no migration")


class Store:
    """The writable store of one run (the driver's only)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        _check_sqlite(self.path)
        if not self.path.parent.is_dir():
            raise UserError(f"cannot create the store {self.path}: directory {self.path.parent} does not exist")
        lock_path = self.path.with_name(self.path.name + ".lock")
        try:
            self._lock = open(lock_path, "a+")
        except OSError as err:
            raise _write_error(lock_path, err) from None
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.seek(0)
            holder = " ".join(self._lock.read().split()) or "a process that did not say which"
            self._lock.close()
            raise UserError(f"{self.path} is being written by another bench run ({holder}); wait for it to "
                            "finish or stop it, then run again") from None
        try:
            self._lock.seek(0)
            self._lock.truncate()
            self._lock.write(f"pid {os.getpid()}: {_command_line()}\n")
            self._lock.flush()
        except OSError:
            pass  # a full disk: the lock holds all the same, only the refusal cannot name this process
        try:
            self.con = sqlite3.connect(self.path, isolation_level=None, timeout=60.0)
            _check_schema(self.con, self.path, writable=True)
            self.con.execute("PRAGMA journal_mode=WAL")
            self.con.execute("PRAGMA synchronous=FULL")
            for stmt in _SCHEMA.strip().split(";"):
                if stmt.strip():
                    self.con.execute(stmt)
            if self.con.execute("SELECT count(*) FROM schema_version").fetchone()[0] == 0:
                self.con.execute("INSERT INTO schema_version (version) VALUES (?)", (SCHEMA_VERSION,))
        except sqlite3.DatabaseError as err:
            self.close()
            raise UserError(f"{self.path} is not a benchmark store ({err})") from None

    def transaction(self):
        return _Transaction(self.con, self.path)

    def close(self) -> None:
        con = getattr(self, "con", None)
        if con is not None:
            con.close()
            self.con = None  # type: ignore[assignment]
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()

    # ---- run bookkeeping ---------------------------------------------------------------------------------
    def set_meta(self, values: dict[str, Any]) -> None:
        with self.transaction():
            for k, v in values.items():
                self.con.execute("INSERT OR REPLACE INTO meta (name, value) VALUES (?, ?)", (k, canonical_json(v)))

    def meta(self, name: str, default: Any = None) -> Any:
        row = self.con.execute("SELECT value FROM meta WHERE name = ?", (name,)).fetchone()
        return default if row is None else json.loads(row[0])

    def _write(self, sql: str, args: tuple) -> sqlite3.Cursor:
        try:
            return self.con.execute(sql, args)
        except sqlite3.OperationalError as err:
            raise _write_error(self.path, err) from None

    def begin_run(self, package_version: str, settings: dict[str, Any]) -> int:
        cur = self._write("INSERT INTO runs (started_at, package_version, settings) VALUES (?, ?, ?)",
                               (time.time(), package_version, canonical_json(settings)))
        return int(cur.lastrowid)  # type: ignore[arg-type]

    def end_run(self, run_id: int) -> None:
        self._write("UPDATE runs SET finished_at = ? WHERE id = ?", (time.time(), run_id))

    def note_stop(self, run_id: int, reason: str) -> bool:
        """Keep why run `run_id` stopped early, if the store still takes the write (False when it does not)."""
        try:
            self.set_meta({f"stop:{run_id}": {"at": time.time(), "reason": reason}})
        except StoreWriteError:
            return False
        return True

    def add_jobs(self, jobs: Iterable[JobSpec]) -> None:
        """Insert the planned jobs not yet known; jobs left `running` by a dead run go back to pending."""
        rows = []
        for j in jobs:
            s = j.spec
            rows.append((j.key, j.kind, j.depends_on, s["object"]["name"], s["grasp"]["family"], s["grasp"]["rank"],
                         s.get("variant", s.get("method")), s.get("engine"), s.get("metric"), j.label,
                         canonical_json(s)))
        with self.transaction():
            self.con.executemany(
                "INSERT OR IGNORE INTO jobs (key, kind, status, depends_on, object, family, rank, variant, engine, "
                "metric, label, spec) VALUES (?, ?, 'pending', ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)
            self.con.execute("UPDATE jobs SET status = 'pending' WHERE status = 'running'")

    def statuses(self, keys: Iterable[str] | None = None) -> dict[str, str]:
        rows = self.con.execute("SELECT key, status FROM jobs").fetchall()
        wanted = None if keys is None else set(keys)
        return {k: s for k, s in rows if wanted is None or k in wanted}

    def record(self, key: str) -> dict[str, Any] | None:
        row = self.con.execute("SELECT record FROM results WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    def mark_running(self, key: str) -> None:
        self._write("UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = ?, "
                         "finished_at = NULL, reason = NULL WHERE key = ?", (time.time(), key))

    def finish(self, key: str, kind: str, record: dict[str, Any]) -> None:
        """Commit one finished job: its state and its full record, in one transaction."""
        status, now = record["status"], time.time()
        with self.transaction():
            self.con.execute("UPDATE jobs SET status = ?, finished_at = ?, reason = ? WHERE key = ?",
                             (status, now, record.get("reason"), key))
            self.con.execute(
                "INSERT OR REPLACE INTO results (key, kind, status, record, package_version, engine, engine_version, "
                "settings_hash, seed, mesh_sha256, finished_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (key, kind, status, canonical_json(record), record.get("package_version"), record.get("engine"),
                 record.get("engine_version"), record.get("settings_hash"), record.get("seed"),
                 record.get("mesh_sha256"), now))


class _Transaction:
    """BEGIN IMMEDIATE ... COMMIT; a write the store cannot take becomes StoreWriteError (rolled back)."""

    def __init__(self, con: sqlite3.Connection, path: Path):
        self.con, self.path = con, path

    def __enter__(self) -> sqlite3.Connection:
        try:
            self.con.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as err:
            raise _write_error(self.path, err) from None
        return self.con

    def __exit__(self, exc_type, exc, _tb: object) -> Literal[False]:
        if exc_type is None:
            try:
                self.con.execute("COMMIT")
                return False
            except sqlite3.OperationalError as err:
                self._rollback()
                raise _write_error(self.path, err) from None
        self._rollback()
        if isinstance(exc, sqlite3.OperationalError):
            raise _write_error(self.path, exc) from None
        return False

    def _rollback(self) -> None:
        try:
            self.con.execute("ROLLBACK")
        except sqlite3.OperationalError:
            pass  # SQLite already rolled back (it does on a full disk)


def _command_line() -> str:
    import sys

    return " ".join(["advgrasp-xsim" if a.endswith(("cli.py", "advgrasp-xsim")) else a for a in sys.argv])[:300]


def open_readonly(store_path: str | Path, untouched: bool = False) -> sqlite3.Connection:
    """A read-only connection (works while a run writes: WAL readers never block the writer).

    `untouched`: when no run holds the store and it has no write-ahead log to replay (a killed run's), open it
    immutable, so that not even SQLite's -wal / -shm files appear beside it (a WAL reader creates them)."""
    path = Path(store_path)
    if not path.is_file():
        raise UserError(f"store {path} not found")
    _check_sqlite(path)
    wal = path.with_name(path.name + "-wal")
    quiet = untouched and store_writer(path) is None and not (wal.exists() and wal.stat().st_size > 0)
    flags = "mode=ro&immutable=1" if quiet else "mode=ro"
    try:
        con = sqlite3.connect(f"file:{path.resolve()}?{flags}", uri=True, timeout=60.0)
        _check_schema(con, path, writable=False)
    except sqlite3.DatabaseError as err:
        raise UserError(f"{path} is not a benchmark store ({err})") from None
    return con


def load_benchmark_data(store_path: Path) -> BenchmarkData:
    """Everything a report reads from a store (read-only; a partial store of a run still going is fine)."""
    con = open_readonly(store_path)
    try:
        meta = {k: json.loads(v) for k, v in con.execute("SELECT name, value FROM meta")}
        by_status = {s: n for s, n in con.execute("SELECT status, count(*) FROM jobs GROUP BY status")}
        lists: dict[str, list[Any]] = {"attack": [], "measure": [], "classify": []}
        for kind, rec in con.execute("SELECT kind, record FROM results ORDER BY rowid"):
            lists[kind].append(RECORD_TYPES[kind].model_validate_json(rec))
    finally:
        con.close()
    return BenchmarkData(store=str(store_path), suite_file=meta.get("suite_file"),
                         suite_sha256=meta.get("suite_sha256"), package_version=meta.get("package_version", ""),
                         run_settings=meta.get("run_settings", {}), jobs_by_status=by_status,
                         attacks=lists["attack"], measurements=lists["measure"], classifications=lists["classify"],
                         origin_meshes=meta.get("origin_meshes", {}), mesh_dir=str(mesh_dir(store_path)))


def store_writer(store_path: str | Path) -> str | None:
    """The process writing the store now (what its lock file says), or None when no run holds the lock."""
    lock_path = Path(store_path).with_name(Path(store_path).name + ".lock")
    try:
        with open(lock_path) as f:
            try:
                fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return " ".join(f.read().split()) or "another process"
            fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:
        return None
    return None


def run_history(con: sqlite3.Connection) -> list[dict[str, Any]]:
    """Each `bench run` of the store and how it ended: finished, stopped with its reason, or no end recorded."""
    stops = {name.removeprefix("stop:"): json.loads(v) for name, v in
             con.execute("SELECT name, value FROM meta WHERE name LIKE 'stop:%'")}
    out = []
    for rid, started, finished in con.execute("SELECT id, started_at, finished_at FROM runs ORDER BY id"):
        stop = stops.get(str(rid))
        if finished is not None:
            end = f"finished after {finished - started:.0f} s"
        elif stop is not None:
            end = f"stopped after {stop['at'] - started:.0f} s: {stop['reason']}"
        else:
            end = ("no end recorded (still running, killed, or its store could not take the note; jobs it left "
                   "running run again on resume)")
        out.append({"id": rid, "started_at": started, "finished_at": finished, "end": end})
    return out
