"""Run the agreement properties over a user's grasps: what `advgrasp-xsim check` does, callable from Python.

A `Checked` pairs a record with the id of the case it ran on (`object/index`, stable across runs so that
baselines can compare records). Properties (PROPERTIES):

- lift: `checks.lift_agreement` per grasp and engine; a failure a documented deviation accounts for is
  "explained" (explain.py).
- order: `checks.order_agreement` on pairs of grasps of the same object whose analytic forces differ by more than
  25 % with disjoint tolerance bands (paired in order of analytic force, each grasp at most once).
- closure: `checks.closure_agreement` per grasp and engine.
- engines: `crossengine.engines_agreement` per grasp over all the engines (reusing the lift runs' MinGF).

No hypothesis here: cases are sampled (`select`) with numpy from the seed.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from collections.abc import Callable, Sequence

import numpy as np

from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.protocols.tolerances import analytic_min_force, lift_gravity, lift_tolerance_n
from advgrasp_xsim.testing import checks
from advgrasp_xsim.testing.cases import AnyCase
from advgrasp_xsim.testing.checks import ORDER_RATIO, VERDICTS, Record, _measurable
from advgrasp_xsim.testing.crossengine import engines_agreement
from advgrasp_xsim.testing.explain import explain_lift, explain_order

PROPERTIES = ("lift", "order", "closure", "engines")


@dataclass
class Checked:
    """One record and the id of its case (for an order record, the two ids joined by '+')."""

    case_id: str
    record: Record


def parse_properties(text: str | None) -> list[str]:
    """'lift,engines' -> the properties, each known (UserError otherwise); None: all four."""
    if text is None:
        return list(PROPERTIES)
    out = [p.strip() for p in text.split(",") if p.strip()]
    bad = [p for p in out if p not in PROPERTIES]
    if bad or not out:
        raise UserError(f"--properties takes a comma-separated list of {', '.join(PROPERTIES)}"
                        + (f"; unknown: {', '.join(bad)}" if bad else ""))
    return list(dict.fromkeys(out))


def select(cases: Sequence[tuple[str, AnyCase]], examples: int | None, seed: int) -> list[tuple[str, AnyCase]]:
    """All cases, or `examples` of them drawn without replacement from `seed` (kept in file order)."""
    if examples is not None and examples < 1:
        raise UserError("--examples must be at least 1")
    if examples is None or examples >= len(cases):
        return list(cases)
    idx = np.sort(np.random.default_rng(seed).choice(len(cases), size=examples, replace=False))
    return [cases[int(i)] for i in idx]


def _object_key(case: AnyCase) -> tuple:
    return (case.source, case.mass_kg, case.com_m, getattr(case, "objects_dir", None), case.mu, case.gamma_m)


def order_pairs(cases: list[tuple[str, AnyCase]]) -> list[tuple[tuple[str, AnyCase], tuple[str, AnyCase]]]:
    """Pairs of grasps on the same object and contact model to which order agreement applies (analytically: forces
    differ by more than ORDER_RATIO with disjoint lift-tolerance bands), in order of analytic force, each grasp in
    at most one pair."""
    g = lift_gravity(TrialConfig())
    groups: dict[tuple, list[tuple[float, str, AnyCase]]] = {}
    for cid, c in cases:
        obj = c.object()
        f = analytic_min_force(obj, c.grasp, c.contact_model, obj.mass, g)
        if _measurable(f):
            groups.setdefault(_object_key(c), []).append((f, cid, c))
    pairs = []
    for items in groups.values():
        items.sort(key=lambda t: (t[0], t[1]))
        used: set[str] = set()
        for i, (fa, ia, ca) in enumerate(items):
            if ia in used:
                continue
            for fb, ib, cb in items[i + 1:]:
                if ib in used:
                    continue
                if fb / fa > ORDER_RATIO and fb - fa > lift_tolerance_n(fa) + lift_tolerance_n(fb):
                    pairs.append(((ia, ca), (ib, cb)))
                    used |= {ia, ib}
                    break
    return pairs


def run_checks(cases: list[tuple[str, AnyCase]], engines: list[str], properties: list[str],
               log: Callable[[str], None] | None = None) -> list[Checked]:
    """Every requested property on every case (and pair) in every engine; nothing stops at a failure."""
    say = log or (lambda _msg: None)
    out: list[Checked] = []

    def add(cid: str, rec: Record) -> None:
        out.append(Checked(cid, rec))
        say(f"{rec.prop} {cid} {rec.engine}: {rec.verdict} ({rec.wall_s:.1f} s)")

    lift: dict[str, dict[str, Record]] = {}
    for cid, case in cases:
        if "lift" in properties:
            for e in engines:
                rec = guarded("lift", e, case, lambda: explain_lift(checks.lift_agreement(e, case), case))  # noqa: B023 - called at once, in this iteration
                lift.setdefault(cid, {})[e] = rec
                add(cid, rec)
        if "closure" in properties:
            for e in engines:
                add(cid, guarded("closure", e, case, lambda: checks.closure_agreement(e, case)))  # noqa: B023 - called at once, in this iteration
        if "engines" in properties:
            label = ",".join(engines)
            if len(engines) < 2:
                add(cid, Record("engines", label, case.describe(), None, {},
                                "the cross-engine property needs two engines"))
            else:
                add(cid, guarded("engines", label, case,
                                 lambda: engines_agreement(engines, case, lift.get(cid))))  # noqa: B023 - called at once, in this iteration
    if "order" in properties:
        for (ia, ca), (ib, cb) in order_pairs(cases):
            for e in engines:
                add(f"{ia}+{ib}", guarded("order", e, ca,
                                          lambda: explain_order(checks.order_agreement(e, ca, cb), ca, cb)))  # noqa: B023 - called at once, in this iteration
    return out


def guarded(prop: str, engine: str, case: AnyCase, run: Callable[[], Record]) -> Record:
    """The check's record; a grasp the toolkit refuses to execute (UserError, e.g. the gripper cannot reach it)
    becomes an n/a record that says why, so nothing asked for is dropped silently."""
    try:
        return run()
    except UserError as err:
        return Record(prop, engine, case.describe(), None, {}, f"cannot run this case: {err}")


def summary(results: list[Checked]) -> dict[str, dict[str, dict[str, int]]]:
    """property -> engine -> verdict -> count (every verdict present, zeros included)."""
    counts: Counter = Counter((r.record.prop, r.record.engine, r.record.verdict) for r in results)
    table: dict[str, dict[str, dict[str, int]]] = {}
    for prop, engine, _ in counts:
        table.setdefault(prop, {}).setdefault(engine, {v: counts[(prop, engine, v)] for v in VERDICTS})
    return table


def failures(results: list[Checked]) -> list[Checked]:
    return [r for r in results if r.record.failed]
