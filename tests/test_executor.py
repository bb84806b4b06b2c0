"""The worker pool every parallel command runs on: results in task order, progress messages from the workers,
a task's exception raised in the parent, a crashed worker named (or its task's stand-in result), a replaced
worker, and a time limit."""

from __future__ import annotations

import os
import signal
import time

import pytest

from advgrasp_xsim.executor import RemoteTraceback, WorkerDied, WorkerPool, run_tasks


def square(x: int, sink=None) -> int:
    time.sleep(0.05 * (x % 3))  # tasks finish out of order
    if sink is not None:
        sink.put(("start", x))
        sink.put(("end", x))
    return x * x


def raise_on_two(x: int) -> int:
    if x == 2:
        raise ValueError(f"bad task {x}")
    return x


def crash_on_one(x: int) -> int:
    if x == 1:
        os.kill(os.getpid(), signal.SIGSEGV)
    return x


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_in_task_order_and_every_message_arrives_before_its_result(workers):
    seen: list[tuple] = []
    done: list[int] = []

    def finished(i: int, result: int) -> None:
        assert ("end", i) in seen  # the task's messages were passed on before its result
        done.append(i)

    out = run_tasks(square, [(i,) for i in range(7)], workers, on_done=finished, on_message=seen.append)
    assert out == [i * i for i in range(7)]
    assert sorted(done) == list(range(7))
    assert sorted(seen) == sorted([("start", i) for i in range(7)] + [("end", i) for i in range(7)])


def test_an_exception_in_a_worker_is_raised_here_with_the_worker_traceback():
    with pytest.raises(ValueError, match="bad task 2") as info:
        run_tasks(raise_on_two, [(i,) for i in range(4)], 2)
    assert isinstance(info.value.__cause__, RemoteTraceback)
    assert "raise_on_two" in str(info.value.__cause__)


def test_a_crashed_worker_stops_the_run_with_its_reason_or_gives_the_stand_in_result():
    with pytest.raises(WorkerDied, match=r"SIGSEGV \(segmentation fault\) while running task 2 of 4"):
        run_tasks(crash_on_one, [(i,) for i in range(4)], 2)
    out = run_tasks(crash_on_one, [(i,) for i in range(4)], 2, on_lost=lambda i, why: f"lost {i}: {why}")
    assert out == [0, "lost 1: worker process died from SIGSEGV (segmentation fault)", 2, 3]


def _drain(pool: WorkerPool, want: int, limit_s: float = 60.0) -> list:
    outs: list = []
    deadline = time.monotonic() + limit_s
    while len(outs) < want and time.monotonic() < deadline:
        outs += pool.wait(0.2)
    return outs


def _ready(pool: WorkerPool, n: int) -> None:
    deadline = time.monotonic() + 60
    while len(pool.idle()) < n and time.monotonic() < deadline:
        pool.wait(0.1)
    assert len(pool.idle()) == n, "the workers never started"


def test_a_lost_worker_is_replaced_and_its_slot_keeps_the_last_tag_only_while_alive():
    with WorkerPool(1) as pool:
        _ready(pool, 1)
        pool.start(0, "a", square, (3,), tag="scene-1")
        assert pool.busy() == 1 and pool.idle() == []
        [out] = _drain(pool, 1)
        assert out.key == "a" and out.status == "done" and out.value == 9 and pool.tag(0) == "scene-1"
        pool.start(0, "b", crash_on_one, (1,), tag="scene-2")
        [out] = _drain(pool, 1)
        assert out.key == "b" and out.status == "lost" and "SIGSEGV" in out.value
        assert pool.busy() == 0 and pool.tag(0) is None  # a fresh worker, with no scene
        _ready(pool, 1)
        pool.start(0, "c", square, (2,))
        assert [(o.key, o.value) for o in _drain(pool, 1)] == [("c", 4)]


def test_a_job_over_the_time_limit_is_stopped_and_reported():
    with WorkerPool(1, timeout_s=0.5) as pool:
        _ready(pool, 1)
        pool.start(0, "slow", time.sleep, (30,))
        t0 = time.monotonic()
        [out] = _drain(pool, 1)
        assert out.status == "timed_out" and out.value == "timed out after 0.5 s"
        assert time.monotonic() - t0 < 10
        assert pool.busy() == 0
