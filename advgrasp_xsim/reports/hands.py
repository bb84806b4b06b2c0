"""The parametric fingertips against the articulated Robotiq hand, from one benchmark store.

Per engine and suite grasp (and attack variant): MinGF and MaxLM measured with each hand side by side, and
the one-trial hold verdicts' agreement between the hands (the fraction of grasps both judge the same, and
Cohen's kappa, which discounts the agreement two raters reach by chance). A measurement that went bad is shown
with its reason and left out of the agreement; a grasp the real hand cannot reach (placement refused) is
shown as such: that is a verdict about the hand, not a missing value.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from advgrasp_xsim.runner.records import BenchmarkData, MeasurementRecord
from advgrasp_xsim.reports.benchmark import kappa

HANDS = ("parametric", "robotiq")
METRICS = ("mingf", "maxlm")


def cell(m: MeasurementRecord | None) -> dict[str, Any]:
    """One measurement as a table cell: text, the number (None when only a bound or nothing is known), status."""
    if m is None:
        return {"text": "—", "value": None, "status": "absent"}
    if m.status != "done":
        return {"text": m.status, "value": None, "status": m.status, "reason": m.reason}
    if m.metric == "hold":
        return {"text": "held" if m.held else "slipped", "value": m.held, "status": "done"}
    if m.value is not None and m.bound in (None, "="):
        return {"text": f"{m.value:.1f}" if m.metric == "mingf" else f"{m.value:.2f}", "value": m.value,
                "status": "done"}
    bv = m.bound_value
    return {"text": f"{m.bound}{bv:g}" if bv is not None else str(m.protocol_status), "value": None, "status": "done",
            "bound": m.bound, "bound_value": bv}


def cohen_kappa(pairs: list[tuple[bool, bool]]) -> float | None:
    """Cohen's kappa of two binary raters (None when undefined: no pairs, or chance agreement 1)."""
    return kappa.cohen_kappa([a for a, _ in pairs], [b for _, b in pairs])


def compare_hands(data: BenchmarkData) -> dict[str, Any]:
    """Rows (grasp, variant, engine: MinGF and MaxLM per hand) and the hold agreement per engine."""
    slots: dict[tuple, dict[str, MeasurementRecord]] = defaultdict(dict)
    for m in data.measurements:
        if m.gripper_model not in HANDS:
            continue
        k = (m.grasp.object, m.grasp.family, m.grasp.rank, m.grasp.gripper, m.variant, m.engine, m.metric)
        old = slots[k].get(m.gripper_model)
        if old is None or (old.status != "done" and m.status == "done"):
            slots[k][m.gripper_model] = m
    rows: dict[tuple, dict[str, Any]] = {}
    holds: dict[str, list[tuple[bool, bool]]] = defaultdict(list)
    hold_skipped: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for (obj, fam, rank, gripper, variant, engine, metric), by_hand in sorted(slots.items()):
        if not all(h in by_hand for h in HANDS):
            continue
        if metric == "hold":
            p, r = cell(by_hand["parametric"]), cell(by_hand["robotiq"])
            if p["status"] == "done" and r["status"] == "done":
                holds[engine].append((bool(p["value"]), bool(r["value"])))
            else:
                hold_skipped[engine][r["status"] if r["status"] != "done" else p["status"]] += 1
        if metric in METRICS or metric == "hold":
            row = rows.setdefault((obj, fam, rank, variant, engine),
                                  {"object": obj, "family": fam, "rank": rank, "gripper": gripper,
                                   "variant": variant, "engine": engine})
            row[metric] = {h: cell(by_hand[h]) for h in HANDS}
    agreement = {}
    for engine in sorted(set(holds) | set(hold_skipped)):
        pairs = holds.get(engine, [])
        agreement[engine] = {
            "pairs": len(pairs), "agree": sum(a == b for a, b in pairs),
            "fraction": (sum(a == b for a, b in pairs) / len(pairs)) if pairs else None,
            "kappa": cohen_kappa(pairs),
            "parametric_held": sum(a for a, _ in pairs), "robotiq_held": sum(b for _, b in pairs),
            "left_out": dict(hold_skipped.get(engine, {}))}
    return {"rows": list(rows.values()), "hold_agreement": agreement}


def markdown(result: dict[str, Any], variants: tuple[str, ...] | None = None) -> str:
    """The comparison as Markdown tables: one row per grasp and variant, engines side by side."""
    rows = [r for r in result["rows"] if variants is None or r["variant"] in variants]
    engines = sorted({r["engine"] for r in rows})
    order = {"pybullet": 0, "mujoco": 1, "sapien": 2}
    engines.sort(key=lambda e: order.get(e, 9))
    by_key: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in rows:
        by_key[(r["object"], r["family"], r["rank"], r["variant"])][r["engine"]] = r
    out = []
    for metric, title in (("mingf", "MinGF (N, 1 kg)"), ("maxlm", "MaxLM (kg, 50 N per finger)")):
        head = ["object", "grasp", "variant"] + [f"{e} {h}" for e in engines for h in ("param.", "Robotiq")]
        out.append(f"**{title}**, parametric pads against the articulated Robotiq hand\n")
        out.append("| " + " | ".join(head) + " |")
        out.append("|" + "---|" * len(head))
        for (obj, fam, rank, variant), per in sorted(by_key.items()):
            cells = []
            for e in engines:
                c = per.get(e, {}).get(metric)
                cells += [c["parametric"]["text"], c["robotiq"]["text"]] if c else ["—", "—"]
            out.append(f"| {obj} | {fam}#{rank} | {variant} | " + " | ".join(cells) + " |")
        out.append("")
    out.append("**Hold verdicts** (one trial, 50 N per finger, 1 kg): agreement between the hands\n")
    out.append("| engine | pairs | agree | fraction | Cohen's kappa | held (param.) | held (Robotiq) | left out |")
    out.append("|---|---|---|---|---|---|---|---|")
    for e, a in sorted(result["hold_agreement"].items(), key=lambda x: order.get(x[0], 9)):
        frac = "—" if a["fraction"] is None else f"{a['fraction']:.2f}"
        kap = "—" if a["kappa"] is None else f"{a['kappa']:.2f}"
        left = ", ".join(f"{v} {k}" for k, v in sorted(a["left_out"].items())) or "0"
        out.append(f"| {e} | {a['pairs']} | {a['agree']} | {frac} | {kap} | {a['parametric_held']} | "
                   f"{a['robotiq_held']} | {left} |")
    return "\n".join(out) + "\n"
