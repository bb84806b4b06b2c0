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


def test_an_eager_rendered_progress_prints_its_own_line_at_the_start_throttled_and_at_the_end():
    buf = io.StringIO()
    count = {"n": 0}
    with PlainProgress(buf, period_s=0.3, render=lambda s: f"job: {count['n']} done; elapsed {s:.0f} s",
                       eager=True) as bar:
        t = bar.add_task("all", total=10)
        for _ in range(10):  # ten updates inside one period: only the first is printed
            count["n"] += 1
            bar.update(t, advance=1)
        assert buf.getvalue() == "job: 1 done; elapsed 0 s\n"
    assert buf.getvalue().splitlines() == ["job: 1 done; elapsed 0 s", "job: 10 done; elapsed 0 s"]


def test_the_mode_chooses_regardless_of_the_console_and_off_is_silent():
    from rich.progress import Progress

    buf = io.StringIO()
    plain_console = Console(file=buf, force_terminal=False)
    assert isinstance(make_progress(console=plain_console, mode="rich"), Progress)
    assert isinstance(make_progress(console=Console(file=buf, force_terminal=True), mode="plain"), PlainProgress)
    with make_progress(console=plain_console, mode="off", period_s=0.01, render=lambda s: "x", eager=True) as bar:
        bar.update(bar.add_task("y"), completed=1)
        time.sleep(0.05)
    assert buf.getvalue() == ""
