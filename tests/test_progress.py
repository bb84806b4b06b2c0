"""Plain progress lines for logs: throttled to one per period, never drawn twice, nothing for quick runs."""

from __future__ import annotations

import io
import time

from rich.console import Console

from advgrasp_xsim.progress import PlainProgress, make_progress


def test_a_console_that_is_not_a_terminal_gets_plain_lines():
    buf = io.StringIO()
    bar = make_progress(console=Console(file=buf, force_terminal=False))
    assert isinstance(bar, PlainProgress)


def test_lines_are_throttled_and_a_quiet_step_is_repeated():
    buf = io.StringIO()
    with PlainProgress(buf, period_s=0.2) as bar:
        t = bar.add_task("attack", total=100, best="-")
        for i in range(100):  # 100 updates within one period: at most one line
            bar.update(t, advance=1, best=f"{i}")
        time.sleep(0.05)
        assert buf.getvalue() == ""
        time.sleep(0.5)  # nothing updates: the ticker repeats the state
    lines = buf.getvalue().splitlines()
    assert 1 <= len(lines) <= 4
    assert all("attack 100/100 best 99" in ln for ln in lines)
    n = len(buf.getvalue())
    time.sleep(0.3)
    assert len(buf.getvalue()) == n  # stopped with the block


def test_a_quick_run_prints_nothing_and_disable_silences():
    buf = io.StringIO()
    with PlainProgress(buf, period_s=5.0) as bar:
        bar.update(bar.add_task("x", total=1), completed=1)
    with PlainProgress(buf, period_s=0.01, disable=True) as bar:
        t = bar.add_task("y")
        time.sleep(0.05)
        bar.update(t, completed=3)
    assert buf.getvalue() == ""
