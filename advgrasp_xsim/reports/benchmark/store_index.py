"""Lookups over one BenchmarkData: the records by grasp, variant, engine and metric, and what is missing.

The report never recomputes a number the store holds; this module only files the records so every section
reads the same ones. With pose samples (`bench run --pose-samples`) a slot's record is the nominal one with
its value replaced by the median over the nominal and the perturbed poses that gave a value (`pose_spread`
keeps the nominal value, the quartiles and the count), so every section uses the per-grasp median. When the
store holds two finished records for one slot (a rerun with other settings in
the same store) the first finished one is used and the duplicates are counted, so the report can say so.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import TypeVar

from advgrasp_xsim.runner.records import (ATTACK_METHODS, VARIANTS, AttackRecord, BenchmarkData, ClassifierRecord,
                                          MeasurementRecord)

GraspKey = tuple[str, str, int]  # object, family, rank
_Key = TypeVar("_Key")
_Rec = TypeVar("_Rec")
PROTOCOL_METRICS: tuple[str, ...] = ("mingf", "maxlm", "maxed")
ENGINE_ORDER: tuple[str, ...] = ("pybullet", "mujoco", "sapien")
GRIPPERS: tuple[str, ...] = ("two_finger", "three_finger")


def grasp_key(rec: AttackRecord | MeasurementRecord | ClassifierRecord) -> GraspKey:
    return (rec.grasp.object, rec.grasp.family, rec.grasp.rank)


def grasp_label(key: GraspKey) -> str:
    return f"{key[0]} {key[1]} #{key[2]}"


def _ordered(names: set[str], order: tuple[str, ...]) -> list[str]:
    return [n for n in order if n in names] + sorted(names - set(order))


@dataclass
class BenchmarkIndex:
    """The store's records filed for the report."""

    data: BenchmarkData
    measurements: dict[tuple[GraspKey, str, str, str], MeasurementRecord] = field(default_factory=dict)
    attacks: dict[tuple[GraspKey, str], AttackRecord] = field(default_factory=dict)
    classifications: dict[tuple[GraspKey, str, str], ClassifierRecord] = field(default_factory=dict)
    grippers: dict[GraspKey, str] = field(default_factory=dict)
    duplicates: int = 0
    #: the hand the report is about, and how many measurements with another hand the store holds (left out)
    gripper_model: str = "parametric"
    other_hands: dict[str, int] = field(default_factory=dict)
    #: slot -> (nominal value, lower quartile, median, upper quartile, poses with a value) under pose samples
    pose_spread: dict[tuple[GraspKey, str, str, str], tuple[float | None, float, float, float, int]] = field(
        default_factory=dict)

    @classmethod
    def build(cls, data: BenchmarkData, gripper_model: str = "parametric") -> BenchmarkIndex:
        """File the store's records; measurements made with another hand (`gripper_model`) are left out and
        counted, so one report never mixes the parametric fingertips with the articulated hand."""
        others = Counter(m.gripper_model for m in data.measurements if m.gripper_model != gripper_model)
        if others:
            data = data.model_copy(update={"measurements": [m for m in data.measurements
                                                            if m.gripper_model == gripper_model]})
        idx = cls(data, gripper_model=gripper_model, other_hands=dict(others))
        for a in data.attacks:
            idx._file(idx.attacks, (grasp_key(a), a.method), a, a.status == "done")
            idx.grippers.setdefault(grasp_key(a), a.grasp.gripper)
        poses: dict[tuple[GraspKey, str, str, str], list[MeasurementRecord]] = {}
        for m in data.measurements:
            slot: tuple[GraspKey, str, str, str] = (grasp_key(m), m.variant, m.engine, m.metric)
            if m.pose_sample is not None:
                poses.setdefault(slot, []).append(m)
                continue
            idx._file(idx.measurements, slot, m, m.status != "failed")
            idx.grippers.setdefault(grasp_key(m), m.grasp.gripper)
        for slot, samples in poses.items():
            idx._pose_median(slot, samples)
        for c in data.classifications:
            idx._file(idx.classifications, (grasp_key(c), c.variant, c.classifier), c, c.status == "done")
            idx.grippers.setdefault(grasp_key(c), c.grasp.gripper)
        return idx

    def _pose_median(self, slot: tuple[GraspKey, str, str, str], samples: list[MeasurementRecord]) -> None:
        """Replace the nominal record's value with the median over its poses (bounds enter at their bound)."""
        import numpy as np

        nominal = self.measurements.get(slot)
        if nominal is None:
            return
        recs = [nominal, *samples]
        given = [r.value if r.value is not None else r.bound_value for r in recs if r.status == "done"]
        vals = [v for v in given if v is not None]
        if not vals:
            return
        q1, med, q3 = (float(x) for x in np.percentile(vals, [25, 50, 75]))
        nominal_value = nominal.value if nominal.value is not None else nominal.bound_value
        self.pose_spread[slot] = (nominal_value if nominal.status == "done" else None, q1, med, q3, len(vals))
        self.measurements[slot] = nominal.model_copy(update={"status": "done", "value": med, "bound": "=",
                                                             "bound_value": med, "reason": None})

    def _file(self, table: dict[_Key, _Rec], key: _Key, rec: _Rec, good: bool) -> None:
        old = table.get(key)
        if old is None:
            table[key] = rec
        elif good and getattr(old, "status", "") in ("failed", "pending", "running"):
            table[key] = rec
        else:
            self.duplicates += 1

    # --- what is in the store -------------------------------------------------------------------------------
    @property
    def engines(self) -> list[str]:
        found = {m.engine for m in self.data.measurements}
        return _ordered(found | set(self.expected("engines", ())), ENGINE_ORDER)

    @property
    def measured_engines(self) -> list[str]:
        return _ordered({m.engine for m in self.data.measurements if m.status == "done"}, ENGINE_ORDER)

    @property
    def metrics(self) -> list[str]:
        found = {m.metric for m in self.data.measurements if m.metric in PROTOCOL_METRICS}
        return [m for m in PROTOCOL_METRICS if m in found | set(self.expected("metrics", ()))]

    @property
    def methods(self) -> list[str]:
        found = {a.method for a in self.data.attacks} | {m.variant for m in self.data.measurements}
        found |= set(self.expected("methods", ()))
        return [v for v in ATTACK_METHODS if v in found]

    @property
    def objects(self) -> list[str]:
        return sorted({k[0] for k in self.grippers})

    def grasps(self, obj: str | None = None, gripper: str | None = None) -> list[GraspKey]:
        return sorted(k for k, g in self.grippers.items()
                      if (obj is None or k[0] == obj) and (gripper is None or g == gripper))

    def expected(self, name: str, default: tuple[str, ...]) -> tuple[str, ...]:
        """A list the run asked for (run_settings[name] or run_settings['selection'][name]: a list or a
        comma-separated string)."""
        rs = self.data.run_settings
        v = rs.get(name)
        if v is None and isinstance(rs.get("selection"), dict):
            v = rs["selection"].get(name)
        if isinstance(v, str):
            return tuple(x.strip() for x in v.split(",") if x.strip())
        if isinstance(v, (list, tuple)):
            return tuple(str(x) for x in v)
        return default

    def missing(self) -> list[str]:
        """Plain sentences for what the report cannot show: unfinished jobs, absent engines and methods."""
        out: list[str] = []
        jobs = {k: v for k, v in self.data.jobs_by_status.items() if v}
        unfinished = {k: v for k, v in jobs.items() if k in ("pending", "running")}
        if unfinished:
            out.append("unfinished jobs: " + ", ".join(f"{v} {k}" for k, v in sorted(unfinished.items())))
        statuses = Counter(m.status for m in self.data.measurements)
        a_statuses = Counter(a.status for a in self.data.attacks)
        for what, counts in (("measurements", statuses), ("attacks", a_statuses)):
            bad = {k: counts[k] for k in ("failed", "invalid", "unreachable") if counts.get(k)}
            if bad:
                out.append(f"{what} not usable: " + ", ".join(f"{v} {k}" for k, v in bad.items()))
        asked = set(self.expected("engines", ()))
        for e in sorted(asked - set(self.measured_engines)):
            out.append(f"engine {e} was asked for but has no finished measurement")
        for name, have in (("methods", {a.method for a in self.data.attacks if a.status == "done"}),):
            for m in self.expected(name, ATTACK_METHODS):
                if m != "origin" and m not in have:
                    out.append(f"method {m} has no finished attack")
        for m in self.expected("metrics", ()):
            if m in PROTOCOL_METRICS and not any(r.metric == m and r.status == "done" for r in self.data.measurements):
                out.append(f"metric {m} has no finished measurement")
        if self.duplicates:
            out.append(f"{self.duplicates} duplicate records for one slot (first finished one used)")
        for hand, n in sorted(self.other_hands.items()):
            out.append(f"{n} measurements with the {hand} hand are in the store and not in this report "
                       f"(report --gripper-model {hand} shows them)")
        return out

    def failure_reasons(self, limit: int = 12) -> list[str]:
        """The most frequent reasons of failed, invalid and unreachable records: 'kind status (engine): reason xN'."""
        counts: Counter[str] = Counter()
        for a in self.data.attacks:
            if a.status in ("failed", "invalid"):
                counts[f"attack {a.method} {a.status}: {a.reason or 'no reason recorded'}"] += 1
        for m in self.data.measurements:
            if m.status in ("failed", "invalid", "unreachable"):
                counts[f"{m.metric} {m.status} ({m.engine}): {m.reason or 'no reason recorded'}"] += 1
        for c in self.data.classifications:
            if c.status in ("failed", "invalid"):
                counts[f"classifier {c.status}: {c.reason or 'no reason recorded'}"] += 1
        items = [f"{k} (x{n})" for k, n in counts.most_common(limit)]
        if len(counts) > limit:
            items.append(f"... and {len(counts) - limit} other reasons")
        return items

    # --- lookups ---------------------------------------------------------------------------------------------
    def measurement(self, key: GraspKey, variant: str, engine: str, metric: str) -> MeasurementRecord | None:
        return self.measurements.get((key, variant, engine, metric))

    def attack(self, key: GraspKey, method: str) -> AttackRecord | None:
        return self.attacks.get((key, method))

    def done_attacks(self) -> list[AttackRecord]:
        return [self.attacks[k] for k in sorted(self.attacks, key=lambda k: (k[0], VARIANTS.index(k[1])
                                                                              if k[1] in VARIANTS else 99))
                if self.attacks[k].status == "done"]
