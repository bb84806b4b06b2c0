"""Every attack's outcome: for each (grasp, method) and metric, the verdict in each engine and the analytic one.

Built once from the index and read by the cards, the agreement section and the figures, so all of them show
the same verdicts. The analytic verdict applies the same rule to the records' `analytic` predictions (the
analytic value of the same metric on the original and on the adversarial object).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from advgrasp_xsim.reports.benchmark.store_index import BenchmarkIndex, GraspKey
from advgrasp_xsim.reports.benchmark.verdicts import JUDGED, Change, Verdict, band, classify, compare
from advgrasp_xsim.runner.records import AttackRecord, MeasurementRecord


@dataclass(frozen=True)
class AnalyticChange:
    origin: float | None
    adversarial: float | None
    change: float | None
    verdict: Verdict


@dataclass
class Outcome:
    """One attack, one metric: the engines' changes and the analytic prediction."""

    grasp: GraspKey
    gripper: str
    method: str
    metric: str
    attack: AttackRecord | None
    engines: dict[str, Change] = field(default_factory=dict)
    analytic: AnalyticChange | None = None

    def judged(self) -> dict[str, Verdict]:
        """engine -> verdict, for the engines that judged this attack (a missing measurement is no judgement)."""
        return {e: c.verdict for e, c in self.engines.items() if c.verdict in JUDGED}


def _analytic(
    metric: str, origin: list[MeasurementRecord | None], adv: list[MeasurementRecord | None]
) -> AnalyticChange:
    a = next((r.analytic for r in origin if r is not None and r.analytic is not None), None)
    b = next((r.analytic for r in adv if r is not None and r.analytic is not None), None)
    delta = None if a is None or b is None else b - a
    return AnalyticChange(a, b, delta, classify(metric, delta, band(metric, *origin, *adv)))


def outcomes(idx: BenchmarkIndex) -> list[Outcome]:
    """One Outcome per (attacked grasp, method, metric), in object / grasp / method / metric order."""
    pairs: set[tuple[GraspKey, str]] = {k for k in idx.attacks}
    pairs |= {(k[0], k[1]) for k in idx.measurements if k[1] != "origin"}
    out: list[Outcome] = []
    methods = idx.methods
    for key, method in sorted(pairs, key=lambda p: (p[0], methods.index(p[1]) if p[1] in methods else 99)):
        for metric in idx.metrics:
            o = Outcome(key, idx.grippers.get(key, ""), method, metric, idx.attack(key, method))
            origins, advs = [], []
            for e in idx.engines:
                r0 = idx.measurement(key, "origin", e, metric)
                r1 = idx.measurement(key, method, e, metric)
                origins.append(r0)
                advs.append(r1)
                if r0 is None and r1 is None:
                    continue
                o.engines[e] = compare(metric, e, r0, r1)
            o.analytic = _analytic(metric, origins, advs)
            out.append(o)
    return out
