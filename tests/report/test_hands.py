"""The parametric-vs-Robotiq comparison from a store: cells, pairing, hold agreement and kappa by hand."""

from __future__ import annotations

import pytest

from advgrasp_xsim.reports.hands import cohen_kappa, compare_hands, markdown

from .fixture_store import fixture_data


def test_kappa_by_hand():
    # 4 pairs: agree 3/4; rater a held 2/4, b held 3/4: chance 0.5*0.75 + 0.5*0.25 = 0.5; kappa (0.75-0.5)/0.5
    assert cohen_kappa([(True, True), (True, True), (False, True), (False, False)]) == pytest.approx(0.5)
    assert cohen_kappa([]) is None
    assert cohen_kappa([(True, True), (True, True)]) is None  # chance agreement 1: undefined


def test_side_by_side_rows_and_hold_agreement():
    data, _ = fixture_data()
    base = [m for m in data.measurements if m.metric in ("mingf", "maxlm", "hold")]
    robotiq = []
    for i, m in enumerate(base):
        upd = {"gripper_model": "robotiq", "key": m.key + "-r"}
        if m.metric == "mingf" and m.value is not None:
            upd["value"] = m.value + 1.0
        if m.metric == "hold" and i % 2 == 0:
            upd["held"] = not m.held
        robotiq.append(m.model_copy(update=upd))
    unreachable = base[0].model_copy(update={"gripper_model": "robotiq", "key": "u", "status": "unreachable",
                                             "value": None, "reason": "the Robotiq 3-Finger closes fingers 1 and 2 "
                                             "...; so no placement of the real hand executes it"})
    res = compare_hands(data.model_copy(update={"measurements": base + robotiq[1:] + [unreachable]}))
    rows = {(r["object"], r["family"], r["rank"], r["variant"], r["engine"]): r for r in res["rows"]}
    first = base[0]
    k0 = (first.grasp.object, first.grasp.family, first.grasp.rank, first.variant, first.engine)
    assert rows[k0][first.metric]["robotiq"]["text"] == "unreachable"
    for m, _r in zip(base[1:], robotiq[1:]):
        if m.metric == "mingf" and m.status == "done" and m.bound in (None, "="):
            row = rows[(m.grasp.object, m.grasp.family, m.grasp.rank, m.variant, m.engine)]
            assert row["mingf"]["robotiq"]["value"] == pytest.approx(m.value + 1.0)
            assert row["mingf"]["parametric"]["value"] == pytest.approx(m.value)
    holds = [(m, r) for m, r in zip(base, robotiq) if m.metric == "hold" and m.status == "done" and m is not first]
    for engine, a in res["hold_agreement"].items():
        mine = [(m.held, r.held) for m, r in holds if m.engine == engine]
        assert a["pairs"] == len(mine) and a["agree"] == sum(x == y for x, y in mine)
    assert sum(a["pairs"] for a in res["hold_agreement"].values()) == len(holds) >= 5
    assert any(a["agree"] < a["pairs"] for a in res["hold_agreement"].values())  # the flipped verdicts count
    text = markdown(res)
    assert "MinGF (N, 1 kg)" in text and "Cohen's kappa" in text and "unreachable" in text
