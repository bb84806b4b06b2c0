"""Reruns are bit-identical: the same attack command and seed writes byte-identical meshes and the same
attack.json apart from its wall-clock timings; the same trial gives the same result in every engine."""

from __future__ import annotations

import json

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


def test_the_same_attack_seed_gives_byte_identical_outputs(tmp_path):
    a, b, c = _attack(tmp_path, "a", 5), _attack(tmp_path, "b", 5), _attack(tmp_path, "c", 6)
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
    runs = []
    for _ in range(2):
        o = invoke(args, tmp_path)
        assert o.code == 0, o.stderr
        r = json.loads(o.stdout)
        runs.append({k: v for k, v in r.items() if k != "wall_seconds"})
    assert runs[0] == runs[1]
    assert runs[0]["status"] == "ok" and runs[0]["trials"] > 0
