"""Physics profiles: the model's friction rule and hash, the overrides, the store keys, the commands' errors."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from advgrasp_xsim.commands.report import one_profile, profile_hashes
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.profiles import PROFILES, get_profile, record_label, resolve, with_overrides
from advgrasp_xsim.runner.jobs import Selection, Settings, plan
from advgrasp_xsim.runner.records import BenchmarkData, GraspRef, MeasurementRecord
from advgrasp_xsim.suite.model import load_suite
from runner_suite import write_suite

CLI = [sys.executable, "-m", "advgrasp_xsim.cli"]
SEL = Selection(objects=["box"], families=["dexnet"], ranks=None, methods=["origin"], engines=["pybullet"],
                metrics=["mingf"])


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120)


def test_paper_multiplies_the_bodies_friction_and_exact_is_the_old_default():
    paper, exact = PROFILES["paper"], PROFILES["exact"]
    assert paper.contact_mu == pytest.approx(paper.gripper_mu * paper.object_mu) == pytest.approx(0.36)
    assert exact.contact_mu == 0.6 and exact.contact_model().gamma == 0.3
    st = Settings()  # the runner's defaults, from before profiles
    assert (exact.contact_mu, exact.gamma_m, exact.fingertip, exact.gripper_model) == (st.mu, st.gamma,
                                                                                       st.fingertip, st.gripper_model)


def test_an_override_changes_the_field_the_hash_and_is_recorded():
    p = resolve("paper", mu=0.5)
    assert p.contact_mu == 0.5 and p.overrides == {"mu": 0.5} and p.label == "paper+mu=0.5"
    assert p.sha != PROFILES["paper"].sha
    same = resolve("paper", mu=0.36, fingertip="point")  # the profile's own values: no override
    assert same == PROFILES["paper"] and same.label == "paper"
    hand = with_overrides(PROFILES["paper"], gripper_model="robotiq")
    assert hand.fingertip == "pad" and hand.contact_mu == pytest.approx(0.36)


def test_bad_profiles_are_one_line_errors():
    with pytest.raises(UserError, match="known profiles: paper, exact, analytic"):
        get_profile("nope")
    with pytest.raises(UserError, match="point fingertips exist only on the parametric hand"):
        resolve("exact", fingertip="point", gripper_model="robotiq")


def test_the_profile_enters_measurement_keys_but_exact_keeps_the_old_ones(tmp_path):
    suite = load_suite(write_suite(tmp_path))
    old = {j.key for j in plan(suite, SEL, Settings())}
    exact = PROFILES["exact"]
    st = Settings(mu=exact.contact_mu, gamma=exact.gamma_m, fingertip=exact.fingertip)
    assert {j.key for j in plan(suite, SEL, st)} == old
    paper = PROFILES["paper"]
    as_paper = replace(st, mu=paper.contact_mu, fingertip=paper.fingertip)
    with_name = replace(as_paper, profile=paper.key())
    keys = {j.key for j in plan(suite, SEL, with_name)}
    assert not keys & old and not keys & {j.key for j in plan(suite, SEL, as_paper)}
    assert all(j.spec["profile"] == {"name": "paper", "sha256_16": paper.sha} for j in plan(suite, SEL, with_name))


def _measurement(profile: dict | None, mu: float, fingertip: str = "pad") -> MeasurementRecord:
    return MeasurementRecord(key=f"{profile}{mu}{fingertip}", grasp=GraspRef(object="box", family="dexnet", rank=1,
                                                                             gripper="two_finger"),
                             variant="origin", engine="pybullet", metric="mingf", mode="fast", fingertip=fingertip,
                             contact_model={"mu": mu, "gamma": 0.3}, profile=profile, settings_hash="0" * 16, seed=0,
                             status="done", value=10.0)


def test_a_report_never_mixes_profiles_without_a_filter():
    paper = PROFILES["paper"]
    old = _measurement(None, 0.6)
    new = _measurement(paper.key(), 0.36, "point")
    assert record_label(old.profile, old.contact_model, old.fingertip, old.gripper_model) == "exact"
    assert record_label(None, {"mu": 0.36, "gamma": 0.3}, "pad", "parametric") == "exact+mu=0.36"
    data = BenchmarkData(store="x.sqlite", measurements=[old, new])
    with pytest.raises(UserError, match=r"several profiles \(exact, paper\)"):
        one_profile(data, None, "parametric")
    only, label = one_profile(data, "paper", "parametric")
    assert label == "paper" and only.measurements == [new]
    assert one_profile(BenchmarkData(store="x", measurements=[old]), None, "parametric")[1] == "exact"
    assert profile_hashes(data, "paper") == f"hash {paper.sha}"
    assert profile_hashes(BenchmarkData(store="x", measurements=[old]), "exact") == f"hash {PROFILES['exact'].sha}"
    with pytest.raises(UserError, match="holds no measurement of it"):
        one_profile(BenchmarkData(store="x", measurements=[old]), "analytic", "parametric")


def test_profiles_command_lists_and_shows():
    r = run("profiles")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == list(PROFILES)
    s = run("profiles", "show", "paper", "--json")
    assert s.returncode == 0 and '"contact_mu": 0.36' in s.stdout and PROFILES["paper"].sha in s.stdout
    bad = run("profiles", "show", "nope")
    assert bad.returncode != 0 and "known profiles: paper, exact, analytic" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args, fragment", [
    (["trial", "--object", "builtin:box", "--metric", "mingf", "--profile", "nope"], "one of paper, exact, analytic"),
    (["trial", "--object", "builtin:box", "--metric", "mingf", "--profile", "paper", "--gripper-model", "robotiq",
      "--fingertip", "point"], "point fingertips exist only on the parametric hand"),
    (["check", "--suite", str(Path(__file__).resolve().parents[1] / "suites" / "advgrasp20.json"), "--profile",
      "exact"], "check's properties use point fingertips"),
])
def test_commands_refuse_bad_profiles_in_one_line(args, fragment, tmp_path):
    r = run(*args)
    assert r.returncode != 0 and fragment in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_trial_records_the_profile(tmp_path: Path):
    r = run("trial", "--object", "builtin:box", "--metric", "maxlm", "--profile", "paper", "--json")
    assert r.returncode == 0, r.stderr
    import json

    d = json.loads(r.stdout)
    assert d["extra"]["profile"] == PROFILES["paper"].key()
    assert d["contact_model"]["mu"] == pytest.approx(0.36) and d["fingertip"] == "point"
