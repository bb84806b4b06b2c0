"""Building a suite: per object, the three families' candidates, the diverse best-first lift filter, verdicts.

Per object and family: the sampler's candidates (already antipodal / labelled, force closure at mu 0.6 and
reachable by the coal hand proxy) are walked best first; a candidate too close to an already kept one is
skipped (diversity); the rest are lifted in the filter engine (PyBullet: 50 N per finger, 1 kg, pad
fingertips, the slip criterion), at most `max_trials_per_family` times, until `grasps_per_family` held.
The kept grasps are then tried in the record engines (MuJoCo, SAPIEN) and the verdicts stored, not used.

Objects are independent: each gets its own RNG derived from (seed, object name, family), so the result
does not depend on the order or the number of worker processes (engines are not fork-safe: spawn).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from advgrasp_xsim import __version__, catalog, jsonout
from advgrasp_xsim.backends.registry import get_backend, is_installed
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.executor import run_tasks
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.models import ContactModel, Grasp, ObjectSpec
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.suite.candidate import Candidate, diverse_accepted
from advgrasp_xsim.suite.collision import CollisionChecker
from advgrasp_xsim.suite.model import (FAMILIES, SUITE_VERSION, HoldVerdict, Shortfall, Suite, SuiteGrasp,
                                       SuiteObject, file_sha256, source_sha256)
from advgrasp_xsim.suite.samplers import SAMPLERS
from advgrasp_xsim.suite.settings import SuiteSettings

#: Candidates asked from each sampler (the lift filter walks them best first).
CANDIDATES_PER_FAMILY = 120


@dataclass(frozen=True)
class ObjectRef:
    """What to build: the object's suite name, its source string, mesh file (relative) and sha256."""

    name: str
    source: str
    mesh_file: str
    mesh_sha256: str


def resolve_objects(names: list[str] | None, objects_dir: Path | None) -> list[ObjectRef]:
    """The objects to build: plain names from the objects directory's manifest, or `builtin:` sources.

    No names: every manifest entry, in manifest order. A name the manifest lacks is a UserError.
    """
    entries: dict[str, dict] = {}
    if objects_dir is not None or names is None or any(":" not in n for n in names):
        if objects_dir is None:
            raise UserError("suite build needs --objects-dir for scanned objects")
        if not objects_dir.is_dir():
            raise UserError(f"objects directory not found: {objects_dir}")
        entries = {e["name"]: e for e in catalog.scanned_manifest(objects_dir)}
    wanted = list(entries) if names is None else names
    if len(set(wanted)) != len(wanted):
        raise UserError("an object is named twice in --objects")
    refs = []
    for n in wanted:
        if n.startswith("builtin:"):
            refs.append(ObjectRef(n, n, n, source_sha256(n)))
            continue
        if ":" in n:
            raise UserError(f"suite objects are manifest names or builtin: sources, got {n!r}")
        assert objects_dir is not None  # the manifest was read from it
        if n not in entries:
            raise UserError(f"object {n!r} is not in {objects_dir / 'MANIFEST.json'}; it has {', '.join(entries)}")
        mesh = objects_dir / entries[n]["mesh"]
        if not mesh.is_file():
            raise UserError(f"object {n}: mesh {mesh} not found")
        refs.append(ObjectRef(n, f"objects:{n}", entries[n]["mesh"], file_sha256(mesh)))
    if not refs:
        raise UserError("no objects to build")
    return refs


def family_rng(seed: int, name: str, family: str) -> np.random.Generator:
    """The RNG of one (object, family): derived from the seed and the names only."""
    key = [int(hashlib.sha256(x.encode()).hexdigest()[:8], 16) for x in (name, family)]
    return np.random.default_rng(np.random.SeedSequence([seed, *key]))


def _verdict(backend, obj: RigidObject, grasp: Grasp, s: SuiteSettings) -> HoldVerdict:
    from advgrasp_xsim.protocols.trial import run_trial

    name = backend.version.split()[0]
    try:
        cm = ContactModel(mu=s.analytic_mu if s.lift.mu is None else s.lift.mu,
                          gamma=s.analytic_gamma_m if s.lift.gamma_m is None else s.lift.gamma_m)
        backend.setup(obj, grasp, cm, s.lift.fingertip)
        r = run_trial(backend, s.lift.grip_force_n, s.lift.mass_kg)
    except UserError as err:
        return HoldVerdict(engine=name, engine_version=backend.version, status="invalid", reason=str(err))
    except Exception as err:  # noqa: BLE001 - an engine failure is recorded, never a result
        return HoldVerdict(engine=name, engine_version=backend.version, status="error",
                           reason=f"{type(err).__name__}: {err}")
    return HoldVerdict(engine=name, engine_version=backend.version, status=r.outcome,
                       displacement_m=r.displacement_m, rotation_deg=r.rotation_deg,
                       reason="; ".join(r.invalid_reasons) or None)


class _Engines:
    """Open engine backends for one object build (created lazily, closed at the end)."""

    def __init__(self, gripper_model: str = "parametric"):
        self._open: dict[str, object] = {}
        self._gripper_model = gripper_model

    def get(self, name: str):
        if name not in self._open:
            self._open[name] = get_backend(name, gripper_model=self._gripper_model)
        return self._open[name]

    def close(self) -> None:
        for b in self._open.values():
            b.close()  # type: ignore[attr-defined]
        self._open.clear()


def _suite_grasp(obj: RigidObject, family: str, rank: int, c: Candidate, holds: dict[str, HoldVerdict],
                 s: SuiteSettings) -> SuiteGrasp:
    m = evaluate_grasp(obj, c.grasp, ContactModel(mu=s.analytic_mu, gamma=s.analytic_gamma_m))
    analytic = {"lc": m.lc, "gs": m.gs, "force_closure": m.force_closure, "min_grip_force_n": m.min_grip_force_n,
                "mu": s.analytic_mu, "gamma_m": s.analytic_gamma_m}
    if c.score_name != "epsilon":
        analytic["gs_tie_break"] = c.tie_break
    return SuiteGrasp(family=family, rank=rank, score=float(c.score), score_name=c.score_name,
                      width_m=float(c.width_m), grasp=c.grasp, analytic=analytic, holds=holds)


def build_object(ref: ObjectRef, objects_dir: Path | None, seed: int, settings: SuiteSettings) -> SuiteObject:
    """One object of the suite (runs in a worker process; all engines it opens are closed before it returns)."""
    s = settings
    obj = load_object(ObjectSpec(source=ref.source, mass=s.lift.mass_kg), objects_dir)
    checker = CollisionChecker(obj, s.collision)
    engines = _Engines(s.lift.gripper_model)
    grasps: list[SuiteGrasp] = []
    shortfalls: list[Shortfall] = []
    counts: dict[str, dict[str, int]] = {}
    try:
        for family in FAMILIES:
            rng = family_rng(seed, ref.name, family)
            stages: dict[str, int] = {}
            cands = SAMPLERS[family](obj, rng, CANDIDATES_PER_FAMILY, settings=getattr(s, family),
                                     contact_model=ContactModel(mu=s.analytic_mu, gamma=s.analytic_gamma_m),
                                     checker=checker, stats=stages)
            verdicts: dict[int, HoldVerdict] = {}

            def lift(c: Candidate) -> bool:
                v = _verdict(engines.get(s.lift.filter_engine), obj, c.grasp, s)
                verdicts[id(c)] = v  # noqa: B023 - called at once, in this iteration
                return v.status == "held"

            attempts = list(diverse_accepted(cands, lift, s.grasps_per_family, s.diversity,
                                             s.lift.max_trials_per_family))
            kept = [c for c, ok in attempts if ok]
            stat = {**{f"sampler_{k}": v for k, v in stages.items()}, "candidates": len(cands),
                    "trials": len(attempts), "held": len(kept),
                    "slipped": sum(verdicts[id(c)].status == "slipped" for c, _ in attempts),
                    "invalid": sum(verdicts[id(c)].status in ("invalid", "error") for c, _ in attempts)}
            counts[family] = stat
            for rank, c in enumerate(kept, start=1):
                holds = {s.lift.filter_engine: verdicts[id(c)]}
                for eng in s.lift.record_engines:
                    if not is_installed(eng):
                        holds[eng] = HoldVerdict(engine=eng, status="not_installed", reason=f"pip install {eng}")
                    else:
                        holds[eng] = _verdict(engines.get(eng), obj, c.grasp, s)
                grasps.append(_suite_grasp(obj, family, rank, c, holds, s))
            if len(kept) < s.grasps_per_family:
                shortfalls.append(Shortfall(family=family, kept=len(kept), wanted=s.grasps_per_family,
                                            reason=f"{stat['candidates']} candidates passed the analytic and "
                                                   f"collision filters; {stat['trials']} diverse ones lifted "
                                                   f"in {s.lift.filter_engine}: {stat['held']} held, "
                                                   f"{stat['slipped']} slipped, {stat['invalid']} invalid"))
    finally:
        engines.close()
    return SuiteObject(name=ref.name, source=ref.source, mesh_file=ref.mesh_file, mesh_sha256=ref.mesh_sha256,
                       mass_kg=obj.mass, com_m=tuple(float(x) for x in obj.com),
                       inertia_kg_m2=np.asarray(obj.inertia).tolist(),
                       extents_m=tuple(float(x) for x in obj.mesh.extents),
                       grasps=grasps, shortfalls=shortfalls, candidates=counts)


def _build_in_worker(ref: ObjectRef, objects_dir: Path | None, seed: int,
                     settings_json: str) -> tuple[str, float, float]:
    """Worker entry: the object as JSON text, its wall and CPU seconds (plain types cross processes cheaply)."""
    t0, c0 = time.perf_counter(), time.process_time()
    o = build_object(ref, objects_dir, seed, SuiteSettings.model_validate_json(settings_json))
    return o.model_dump_json(), time.perf_counter() - t0, time.process_time() - c0


@dataclass
class BuildStats:
    """Timing of one build: wall seconds, and CPU seconds summed over the object builds (worker processes)."""

    wall_s: float
    cpu_s: float
    per_object: dict[str, tuple[float, float]]


def build_suite(refs: list[ObjectRef], objects_dir: Path | None, seed: int, settings: SuiteSettings, command: str,
                workers: int = 1, on_done: Callable[[str, SuiteObject, float], None] | None = None,
                ) -> tuple[Suite, BuildStats]:
    """Build every object (in `workers` spawned processes when > 1); fails if an object has no valid grasp."""
    t0 = time.perf_counter()
    sj = settings.model_dump_json()
    done: dict[str, SuiteObject] = {}
    per: dict[str, tuple[float, float]] = {}

    def finish(name: str, text: str, wall: float, cpu: float) -> None:
        o = SuiteObject.model_validate_json(text)
        done[name], per[name] = o, (wall, cpu)
        if on_done is not None:
            on_done(name, o, wall)

    run_tasks(_build_in_worker, [(r, objects_dir, seed, sj) for r in refs], workers,
              on_done=lambda i, out: finish(refs[i].name, *out))
    objects = [done[r.name] for r in refs]
    empty = [o for o in objects if not o.grasps]
    if empty:
        o = empty[0]
        detail = ", ".join(f"{f}: {c.get('candidates', 0)} candidates, {c.get('held', 0)} held"
                           for f, c in o.candidates.items())
        raise UserError(f"object {o.name} has no valid grasp in any family ({detail})")
    suite = Suite(version=SUITE_VERSION, seed=seed, package_version=__version__, command=command,
                  settings={**settings.model_dump(mode="json"), "candidates_per_family": CANDIDATES_PER_FAMILY,
                            "engine_versions": _engine_versions(settings)},
                  objects=objects)
    return suite, BuildStats(wall_s=time.perf_counter() - t0, cpu_s=sum(c for _, c in per.values()), per_object=per)


def _engine_versions(settings: SuiteSettings) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for eng in (settings.lift.filter_engine, *settings.lift.record_engines):
        try:
            out[eng] = importlib.metadata.version(eng)
        except importlib.metadata.PackageNotFoundError:
            out[eng] = None
    return out


def write_suite(suite: Suite, path: Path) -> None:
    """Strict JSON (no NaN / Infinity), indented, one trailing newline."""
    data = json.loads(suite.model_dump_json())
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(jsonout.dumps(data, indent=1) + "\n")


def command_line() -> str:
    """The command line as typed (program name normalised to advgrasp-xsim)."""
    return " ".join(["advgrasp-xsim", *sys.argv[1:]])
