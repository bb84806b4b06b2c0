"""Benchmark: a long `bench run` under faults, then a resume. Needs root (it mounts a tmpfs and a read-only bind).

A `bench run` with two workers on the shipped suite (scanned objects from $ADVGRASP_OBJECTS) runs with its
store on a small tmpfs and its decomposition cache ($ADVGRASP_CACHE) in a folder of its own, while:

- a random worker is SIGKILLed every `--kill-every` seconds (the whole run long);
- a second `bench run` on the same store is started once (it must be refused in one line naming the writer);
- at a third of the run the mesh cache becomes unwritable (a read-only bind mount over it);
- after `--minutes` (or once `--fill-fraction` of the jobs are committed, whichever is first) the store's
  file system is filled to the last byte.

Checked and printed (JSON with `--json`): the committed job count never goes down (sampled every second); the
run ends with exit 2 and exactly one `error:` line; the store passes SQLite's integrity check; `bench status`
shows the runs, the failures' reasons and no writer; after space is freed and the cache is writable again, the
same command resumes, exits 0, every job is finished, and every record committed before the fill is unchanged.
Run from the repository root, as root:

    ADVGRASP_OBJECTS=../shared/objects python benchmarks/bench_faults.py --minutes 20 --json
    ADVGRASP_OBJECTS=../shared/objects python benchmarks/bench_faults.py --minutes 4 \\
        --objects mustard_bottle,banana,tomato_soup_can,potted_meat_can --ranks 1,2 --json   # a short version
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SELECTION = ["--engines", "mujoco", "--metrics", "hold,maxlm", "--fingertip", "point", "--methods", "origin",
                     "--families", "dexnet,graspnet"]


#: decomposes the suite objects' meshes into $ADVGRASP_CACHE (argv: suite, objects dir, comma names or "")
WARM = """
import sys
from advgrasp_xsim.backends.decomposition import convex_pieces
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.suite.model import load_suite
suite = load_suite(sys.argv[1])
names = [n for n in sys.argv[3].split(",") if n] or [o.name for o in suite.objects]
for n in names:
    convex_pieces(load_object(suite.object(n).source, sys.argv[2]))
"""


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True)


def children(pid: int) -> list[int]:
    """The driver's worker processes (its children, without multiprocessing's resource tracker)."""
    kids: list[int] = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            kids += [int(x) for x in (task / "children").read_text().split()]
        return [k for k in kids if b"resource_tracker" not in Path(f"/proc/{k}/cmdline").read_bytes()]
    except (FileNotFoundError, ProcessLookupError):
        return []


def results(store: Path) -> dict[str, str]:
    """key -> record JSON of every committed job (read-only; works while the run writes, and on a full disk)."""
    if not store.exists():
        return {}
    try:
        con = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=30)
        try:
            return dict(con.execute("SELECT key, record FROM results").fetchall())
        finally:
            con.close()
    except sqlite3.Error:
        return {}


def fill(mount: Path) -> int:
    """Write a filler file until the file system is full (unbuffered: no write is left for close to fail on);
    returns the bytes written."""
    n = 0
    with open(mount / "filler", "ab", buffering=0) as f:
        for size in (1 << 16, 4096, 512, 1):  # down to the last bytes
            try:
                while True:
                    n += f.write(b"\0" * size) or 0
            except OSError:
                pass
    return n


def status(store: Path, env: dict[str, str]) -> dict:
    r = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "bench", "status", "--store", str(store), "--json"],
                       capture_output=True, text=True, env=env, timeout=120)
    return json.loads(r.stdout) if r.returncode == 0 else {"error": r.stderr.strip()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20.0, help="time until the store's file system is filled")
    ap.add_argument("--fill-fraction", type=float, default=0.6, help="...or once this share of the jobs is committed")
    ap.add_argument("--kill-every", type=float, default=5.0, help="seconds between worker kills")
    ap.add_argument("--warm-cache", action="store_true",
                    help="decompose the selection's meshes into the cache first (a first job on a scanned mesh runs "
                         "CoACD for longer than a few seconds, so kills every few seconds would hit it every time)")
    ap.add_argument("--objects", default=None, help="comma-separated suite objects (default: all 20)")
    ap.add_argument("--ranks", default="1,2,3")
    ap.add_argument("--store-mb", type=int, default=64, help="size of the store's tmpfs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if os.geteuid() != 0:
        sys.exit("bench_faults needs root (it mounts a tmpfs and a read-only bind mount)")
    objects_dir = os.environ.get("ADVGRASP_OBJECTS") or str(REPO.parent / "shared" / "objects")
    work = Path(tempfile.mkdtemp(prefix="bench_faults_"))
    mount, cache = work / "store", work / "cache"
    mount.mkdir()
    cache.mkdir()
    sh("mount", "-t", "tmpfs", "-o", f"size={a.store_mb}m", "tmpfs", str(mount))
    ro_cache = False
    try:
        store = mount / "run.sqlite"
        env = {**os.environ, "PYTHONPATH": str(REPO), "ADVGRASP_CACHE": str(cache)}
        suite = str(REPO / "suites" / "advgrasp20.json")
        cmd = [sys.executable, "-m", "advgrasp_xsim.cli", "bench", "run", "--suite", suite,
               "--store", str(store), "--objects-dir", objects_dir, *DEFAULT_SELECTION, "--ranks", a.ranks,
               "--workers", "2", "--progress", "plain", "--timeout", "600",
               *(["--objects", a.objects] if a.objects else [])]
        if a.warm_cache:
            warm = [sys.executable, "-c", WARM, suite, objects_dir, a.objects or ""]
            subprocess.run(warm, check=True, env=env)
        rng = random.Random(a.seed)
        load_start = os.getloadavg()
        t0 = time.monotonic()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        kills, seen, lost, second, filled_at, cache_ro_at, filler = 0, 0, 0, None, None, None, 0
        total = None
        last_kill = time.monotonic()
        while p.poll() is None:
            time.sleep(1.0)
            now = time.monotonic() - t0
            done = results(store)
            lost += max(0, seen - len(done))
            seen = max(seen, len(done))
            if total is None and store.exists():
                try:
                    con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
                    total = con.execute("SELECT count(*) FROM jobs").fetchone()[0] or None
                    con.close()
                except sqlite3.Error:
                    pass
            if time.monotonic() - last_kill >= a.kill_every and filled_at is None:
                workers = children(p.pid)
                if workers:
                    try:
                        os.kill(rng.choice(workers), signal.SIGKILL)
                        kills += 1
                    except ProcessLookupError:
                        pass
                last_kill = time.monotonic()
            if second is None and now > 20:
                r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
                second = {"exit": r.returncode, "stderr": r.stderr.strip().splitlines()}
            if cache_ro_at is None and now >= a.minutes * 60 / 3:
                sh("mount", "--bind", str(cache), str(cache))
                sh("mount", "-o", "remount,bind,ro", str(cache))
                ro_cache, cache_ro_at = True, now
            finished = sum(1 for r in done.values() if json.loads(r)["status"] != "failed")
            if filled_at is None and (now >= a.minutes * 60 or (total and finished >= a.fill_fraction * total)):
                filled_at, before_fill = now, dict(done)
                filler = fill(mount)
        _, err = p.communicate()
        run_s = time.monotonic() - t0
        err_lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
        other = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(("error:", "bench: "))]
        kept = results(store)
        con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
        integrity = con.execute("PRAGMA integrity_check").fetchone()[0]
        con.close()
        after_stop = status(store, env)
        # free the space, make the cache writable again, resume with no faults
        (mount / "filler").unlink(missing_ok=True)
        if ro_cache:
            sh("umount", str(cache))
            ro_cache = False
        t1 = time.monotonic()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=6 * 3600)
        resume_s = time.monotonic() - t1
        final = results(store)
        final_status = status(store, env)
        finished_before = {k: v for k, v in (before_fill if filled_at is not None else {}).items()
                           if json.loads(v)["status"] != "failed"}  # failed jobs are run again, by design
        unchanged = all(final.get(k) == v for k, v in finished_before.items())
        out = {
            "command": " ".join(cmd[1:]).replace(str(REPO) + "/", ""),
            "load_average_start_end": [load_start, os.getloadavg()],
            "run_seconds": round(run_s, 1), "jobs": total, "kills": kills,
            "cache_read_only_at_s": None if cache_ro_at is None else round(cache_ro_at, 1),
            "filled_at_s": None if filled_at is None else round(filled_at, 1), "filler_bytes": filler,
            "committed_max_seen": seen, "committed_lost_while_running": lost, "committed_at_stop": len(kept),
            "exit": p.returncode, "error_lines": err_lines, "other_stderr_lines": other[:5],
            "integrity": integrity, "second_run": second,
            "status_after_stop": {k: after_stop.get(k) for k in ("groups", "runs", "writer", "failures")},
            "resume": {"exit": r.returncode, "seconds": round(resume_s, 1),
                       "stderr_tail": r.stderr.strip().splitlines()[-2:],
                       "committed": len(final), "finished_before_fill": len(finished_before),
                       "their_records_unchanged": unchanged,
                       "groups": final_status.get("groups"), "runs": final_status.get("runs")},
        }
        if a.json:
            print(json.dumps(out, indent=1))
        else:
            for k, v in out.items():
                print(f"{k}: {v}")
    finally:
        if ro_cache:
            subprocess.run(["umount", str(cache)], capture_output=True)
        if subprocess.run(["umount", str(mount)], capture_output=True).returncode == 0:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
