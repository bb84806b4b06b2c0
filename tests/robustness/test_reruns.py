"""Reruns are bit-identical: the same attack command and seed writes byte-identical meshes and the same
attack.json apart from its wall-clock timings; the same trial gives the same result in every engine (each
compared between this process and a fresh interpreter)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from .harness import invoke

#: attack.json fields that measure wall-clock time, the only ones a rerun may change.
TIMING_KEYS = {"seconds", "evaluations_per_second", "mvc_seconds", "anneal_seconds"}
CHEAP_ATTACK = ["--cycles", "1", "--alpha", "0.7", "--no-progress"]


def _without_timings(d):
    if isinstance(d, dict):
        return {k: _without_timings(v) for k, v in d.items() if k not in TIMING_KEYS}
    if isinstance(d, list):
        return [_without_timings(v) for v in d]
    return d


def _attack(tmp, name: str, seed: int):
    out = tmp / name
    args = ["attack", "--object", "builtin:box", "--out", str(out), "--seed", str(seed), *CHEAP_ATTACK]
    o = invoke(args, tmp)
    assert o.code == 0, o.stderr
    return out


def _attack_in_a_new_process(tmp, name: str, seed: int):
    out = tmp / name
    r = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "attack", "--object", "builtin:box", "--out",
                        str(out), "--seed", str(seed), *CHEAP_ATTACK], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert r.returncode == 0, r.stderr
    return out


def test_the_same_attack_seed_gives_byte_identical_outputs(tmp_path):
    # one run in this process, one in a fresh interpreter (another hash seed), one with another seed
    a, b, c = _attack(tmp_path, "a", 5), _attack_in_a_new_process(tmp_path, "b", 5), _attack(tmp_path, "c", 6)
    for name in ("adversarial.obj", "adversarial.stl"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ja, jb = (json.loads((x / "attack.json").read_text()) for x in (a, b))
    assert _without_timings(ja) == _without_timings(jb)
    assert ja["evaluations"] > 0
    # the seed matters: another seed moves the vertices differently
    assert (a / "adversarial.obj").read_bytes() != (c / "adversarial.obj").read_bytes()


@pytest.mark.engine
def test_the_same_trial_gives_the_same_result(engine, tmp_path):
    args = ["trial", "--object", "builtin:box", "--engine", engine, "--metric", "mingf", "--fingertip", "point",
            "--json"]
    o = invoke(args, tmp_path)  # in this process ...
    assert o.code == 0, o.stderr
    p = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", *args], capture_output=True, text=True,
                       timeout=300, env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert p.returncode == 0, p.stderr  # ... and in a fresh interpreter
    runs = [{k: v for k, v in json.loads(text).items() if k != "wall_seconds"} for text in (o.stdout, p.stdout)]
    assert runs[0] == runs[1]
    assert runs[0]["status"] == "ok" and runs[0]["trials"] > 0
