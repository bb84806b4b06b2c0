"""Simulation in the loop: the re-ranking keeps the candidate the measurement says is strongest; CLI errors."""

from __future__ import annotations

import numpy as np
import pytest
import subprocess
import sys
from pathlib import Path

from advgrasp_xsim.attack.run import AttackParams, run_attack
from advgrasp_xsim.attack.simloop import Reranker, strength_from_result
from advgrasp_xsim.grasps import default_grasp
from advgrasp_xsim.objects import load_object


def test_choose_takes_the_highest_score_ties_to_lower_objective_and_skips_invalid():
    shapes = [np.full((3, 4), float(i)) for i in range(4)]
    scores = {0: 9.0, 1: None, 2: 12.0, 3: 12.0}
    r = Reranker(lambda xt: scores[int(xt[0, 0])])
    idx, got = r.choose([(shapes[0], 1.0), (shapes[1], 0.5), (shapes[2], 0.9), (shapes[3], 0.8)])
    assert got == [9.0, None, 12.0, 12.0]
    assert idx == 3  # 12 N twice: the lower objective wins
    idx, _ = r.choose([(shapes[1], 0.1), (shapes[0], 0.2)])
    assert idx == 1  # an invalid measurement is never preferred
    assert r.measured == 4  # memoised: shapes measured once
    none = Reranker(lambda xt: None)
    assert none.choose([(shapes[0], 1.0), (shapes[2], 0.5)])[0] == 0  # nothing valid: the annealer's best


def test_strength_from_result_turns_bounds_into_numbers():
    assert strength_from_result({"status": "ok", "value": 12.4}) == 12.4
    assert strength_from_result({"status": "not_held_at_start", "start": 50.0, "resolution": 0.2}) == 50.2
    assert strength_from_result({"status": "capped", "bound_value": 0.2}) == 0.2
    assert strength_from_result({"status": "invalid"}) is None


def test_attack_returns_the_candidate_the_measurement_rates_strongest():
    obj = load_object("builtin:box")
    grasp = default_grasp(obj)
    seen: list[float] = []

    def fake(xt: np.ndarray) -> float:  # "strength": any deterministic function of the shape
        v = float(xt[0].sum())
        seen.append(v)
        return v

    params = AttackParams(method="alc", seed=4, cycles=2, alpha=0.9, sim_candidates=3)
    res, adv = run_attack(obj, grasp, params, scorer=fake)
    assert all(len(c.sim_scores) >= 2 for c in res.cycles)  # the cycle's best(s) and its start were compared
    assert any(c.sim_choice == len(c.sim_scores) - 1 for c in res.cycles)  # the start kept when it is stronger
    assert any(c.sim_choice < len(c.sim_scores) - 1 for c in res.cycles)  # a new shape taken when it is stronger
    for c in res.cycles:
        assert c.sim_choice is not None
        assert c.sim_scores[c.sim_choice] == max(c.sim_scores)
    assert res.cycles[1].sim_scores[res.cycles[1].sim_choice] >= res.cycles[0].sim_scores[res.cycles[0].sim_choice]
    assert float(np.ascontiguousarray(np.asarray(adv.vertices).T)[0].sum()) == pytest.approx(
        res.cycles[-1].sim_scores[res.cycles[-1].sim_choice], rel=1e-12)
    assert res.hausdorff <= 0.02 + 1e-9  # every candidate is within the budget
    plain, _ = run_attack(obj, grasp, params)  # no scorer, no engine: the annealer's own best
    assert all(c.sim_choice is None for c in plain.cycles)


REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("args, message", [
    (["--fingertip", "finger"], "--fingertip must be one of point, pad"),
    (["--fingertip", "pad", "--robust", "median"], "--robust must be one of mean, worst"),
    (["--robust-samples", "3"], "apply to --fingertip pad only"),
    (["--sim-candidates", "2"], "need --sim-engine"),
    (["--sim-engine", "bullet"], "unknown engine 'bullet'"),
    (["--fingertip", "pad", "--robust-samples", "-1"], "--robust-samples must be >= 0"),
])
def test_cli_bad_input_is_one_line_error(tmp_path, args, message):
    r = subprocess.run([sys.executable, "-m", "advgrasp_xsim.cli", "attack", "--object", "builtin:box", "--out",
                        str(tmp_path / "o"), *args], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    out = r.stderr.strip()
    assert out.startswith("error:") and "\n" not in out and message in out, out
    assert not (tmp_path / "o").exists()
