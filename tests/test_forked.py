"""backends.forked: a function run in a forked copy of the process hands back its result or its exception,
changes nothing here, and its CPU time is counted by `cpu_seconds`."""

from __future__ import annotations

import os
import time

import pytest

from advgrasp_xsim.backends import forked

pytestmark = pytest.mark.skipif(not forked.AVAILABLE, reason="needs fork (Linux)")


def test_result_comes_back_and_the_parent_is_untouched():
    seen = [1]

    def run():
        seen.append(2)
        return {"pid": os.getpid(), "seen": list(seen)}

    out = forked.call_in_fork(run)
    assert out["seen"] == [1, 2] and out["pid"] != os.getpid()
    assert seen == [1]


def test_exception_is_re_raised_and_a_dead_copy_is_an_error():
    def fail():
        raise KeyError("no such direction")

    with pytest.raises(KeyError, match="no such direction"):
        forked.call_in_fork(fail)
    with pytest.raises(RuntimeError, match="without a result"):
        forked.call_in_fork(lambda: os._exit(3))


def test_cpu_seconds_counts_the_copys_cpu_time():
    def busy() -> float:
        t = time.process_time()
        x = 0
        while time.process_time() - t < 0.2:
            x += 1
        return time.process_time() - t

    before = forked.cpu_seconds()
    spent = forked.call_in_fork(busy)
    assert spent >= 0.2 and forked.cpu_seconds() - before >= spent - 0.01
