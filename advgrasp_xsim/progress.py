"""Progress for long commands, on stderr: a rich bar on a terminal, else a plain line every few seconds.

`make_progress(columns..., console=..., disable=...)` returns a rich `Progress` when the console is a terminal
and a `PlainProgress` otherwise (a log file, a CI job, a pipe): the same `add_task` / `update` / `advance` /
context-manager interface, but it writes at most one line per `PERIOD_S` seconds ("[  12 s] cycle 2/5: 340/912
best 0.0123"), never redraws, and nothing at all when the run ends sooner. So progress is never drawn twice
(no live bar in a file) and a quick error stays a single `error:` line. A command with a line of its own passes
`render` (the line for the elapsed seconds); `eager` also prints on the first update and once more on stop,
for a log that must show where a long run started and ended (`bench run`).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

from rich.console import Console
from rich.progress import Progress, TaskID

PERIOD_S = 5.0
#: Where progress, tables and notes go: stderr, so stdout stays the command's result (e.g. its JSON).
console = Console(stderr=True)


@dataclass
class _Task:
    description: str
    total: float | None
    completed: float = 0.0
    fields: dict[str, Any] = field(default_factory=dict)


class PlainProgress:
    """A rich-Progress look-alike that prints plain, throttled lines (see module docstring)."""

    def __init__(self, stream: IO[str] | None = None, period_s: float = PERIOD_S, disable: bool = False,
                 render: Callable[[float], str] | None = None, eager: bool = False):
        self._stream = stream
        self.period_s = period_s
        self.disable = disable
        self.render = render
        self.eager = eager
        self._printed = False
        self.tasks: dict[TaskID, _Task] = {}
        self._t0 = time.monotonic()
        self._last = self._t0
        self._current: TaskID | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None

    @property
    def task_ids(self) -> list[TaskID]:
        return list(self.tasks)

    def add_task(self, description: str, total: float | None = None, **fields: Any) -> TaskID:
        tid = TaskID(len(self.tasks))
        self.tasks[tid] = _Task(description, total, 0.0, dict(fields))
        return tid

    def update(self, task_id: TaskID, *, total: float | None = None, completed: float | None = None,
               advance: float | None = None, description: str | None = None, **fields: Any) -> None:
        t = self.tasks[task_id]
        if total is not None:
            t.total = total
        if completed is not None:
            t.completed = completed
        if advance is not None:
            t.completed += advance
        if description is not None:
            t.description = description
        t.fields.update({k: v for k, v in fields.items() if k not in ("refresh", "visible")})
        self._current = task_id
        self._maybe_print(task_id)

    def advance(self, task_id: TaskID, advance: float = 1) -> None:
        self.update(task_id, advance=advance)

    def _maybe_print(self, task_id: TaskID) -> None:
        with self._lock:
            now = time.monotonic()
            if self.disable or (now - self._last < self.period_s and (self._printed or not self.eager)):
                return
            self._last = now
            self._print(task_id, now)

    def _print(self, task_id: TaskID | None, now: float) -> None:
        self._printed = True
        stream = self._stream or sys.stderr
        if self.render is not None:
            stream.write(self.render(now - self._t0) + "\n")
            stream.flush()
            return
        if task_id is None:
            return
        t = self.tasks[task_id]
        count = f"{t.completed:g}/{t.total:g}" if t.total else (f"{t.completed:g}" if t.completed else "")
        extra = " ".join((f"{v} trials" if k == "trials" else str(v) if k == "info" else f"{k} {v}")
                         for k, v in t.fields.items() if v not in (None, ""))
        done = sum(1 for x in self.tasks.values() if x.total and x.completed >= x.total)
        jobs = f" ({done}/{len(self.tasks)} tasks done)" if len(self.tasks) > 1 else ""
        line = " ".join(x for x in (f"[{now - self._t0:6.0f} s] {t.description}", count, extra) if x)
        stream.write(line + jobs + "\n")
        stream.flush()

    def _tick(self) -> None:
        """While a long step reports nothing, repeat the latest state every period (so a log shows life)."""
        while not self._stop.wait(self.period_s / 2):
            if self._current is not None:
                self._maybe_print(self._current)

    def start(self) -> None:
        self._t0 = self._last = time.monotonic()
        if not self.disable and self._ticker is None:
            self._stop.clear()
            self._ticker = threading.Thread(target=self._tick, name="plain-progress", daemon=True)
            self._ticker.start()

    def stop(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout=1.0)
            self._ticker = None
        if self.eager and not self.disable:
            with self._lock:
                self._print(self._current, time.monotonic())

    def __enter__(self) -> PlainProgress:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def make_progress(*columns: Any, console: Console, disable: bool = False, transient: bool = False,
                  period_s: float = PERIOD_S, mode: str = "auto", render: Callable[[float], str] | None = None,
                  eager: bool = False) -> Progress | PlainProgress:
    """A rich bar on a terminal console, else throttled plain lines; `disable` silences both. `mode` rich or plain
    chooses regardless of the console, off is silent; `render` and `eager` are the plain lines' (see above)."""
    if mode == "rich" or (mode == "auto" and console.is_terminal):
        return Progress(*columns, console=console, transient=transient, disable=disable)
    return PlainProgress(console.file, period_s=period_s, disable=disable or mode == "off", render=render,
                         eager=eager)
