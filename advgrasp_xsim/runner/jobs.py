"""The benchmark's jobs: what each one computes, its inputs, and its key (the hash of those inputs).

A job is a JSON-able `spec` (every input that can change its result) plus a key = sha256 of the spec's
canonical JSON (sorted keys, no whitespace). Same inputs -> same key -> a resumed run skips the job; any
changed setting -> a new key -> a new job (the old row stays in the store, unused by the new run).

What the key covers (see docs/BENCHMARK.md):
- every job: `KEY_VERSION` (bumped when a job's meaning changes), the object (name, source, mesh sha256,
  mass) and the grasp (family, rank, the grasp itself);
- attack: method, seed, the full `AttackParams`, contact model, gravity;
- measurement: variant and the key of the attack that made its mesh (so all the attack's inputs), engine
  and the engine package's installed version, metric, mode, fingertip, contact model, `MetricOptions`, the
  trial configuration, and for `hold` its thresholds. The physics is deterministic, so a measurement's
  `seed` is that of the attack that made its mesh (0 on the origin): changing --seed re-runs the attacks and
  the measurements of their meshes, not the origin's;
- classifier: variant, attack key, classifier name, seed, threshold.
The package version is NOT in the key (a patch release must not rerun a six-hour benchmark); it is recorded
with every row instead. Changing what a job computes bumps `KEY_VERSION`.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
from dataclasses import asdict, dataclass, field
from typing import Any

from advgrasp_xsim.attack.run import AttackParams
from advgrasp_xsim.backends.base import TrialConfig
from advgrasp_xsim.backends.registry import ENGINES
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.protocols.measure import MetricOptions
from advgrasp_xsim.suite.model import Suite, SuiteGrasp, SuiteObject

KEY_VERSION = 1
#: the `hold` verdict: one trial at 50 N with 1 kg; bad beyond 0.03 m or 10 degrees in the hand
HOLD_GRIP_N = 50.0
HOLD_MASS_KG = 1.0
HOLD_DISTANCE_M = 0.03
HOLD_ROTATION_DEG = 10.0
CLASSIFIER_THRESHOLD = 0.5
KINDS: tuple[str, ...] = ("attack", "measure", "classify")
METRIC_KINDS: tuple[str, ...] = ("mingf", "maxlm", "maxed", "hold")


def canonical_json(data: Any) -> str:
    """The one serialisation keys are hashed from: sorted keys, compact, strict (no NaN)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def engine_package_version(engine: str) -> str | None:
    """The installed version of an engine's pip package (None when not installed), without importing it."""
    try:
        return importlib.metadata.version(ENGINES[engine].package)
    except importlib.metadata.PackageNotFoundError:
        return None


@dataclass(frozen=True)
class Settings:
    """Everything a bench run holds fixed across its jobs (SI units)."""

    mu: float = 0.6
    gamma: float = 0.3
    seed: int = 0
    mode: str = "fast"
    fingertip: str = "pad"
    gripper_model: str = "parametric"  # in a measurement's key only when not parametric (old keys keep their meaning)
    attack: dict[str, Any] = field(default_factory=dict)  # AttackParams overrides (cycles, alpha, ...)
    n_directions: int = MetricOptions.n_directions
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    classifier: str | None = None
    profile: dict[str, str] | None = None  # name and hash; in a measurement's key only when not `exact`-based

    def contact_model(self) -> ContactModel:
        return ContactModel(mu=self.mu, gamma=self.gamma)

    def metric_options(self) -> MetricOptions:
        return MetricOptions(n_directions=self.n_directions)

    def attack_params(self, method: str) -> AttackParams:
        return AttackParams(**{**self.attack, "method": method, "seed": self.seed})


@dataclass(frozen=True)
class JobSpec:
    """One job: its key, kind, the key it waits on (None: none) and its spec (the hashed inputs)."""

    key: str
    kind: str
    spec: dict[str, Any]
    depends_on: str | None = None

    @property
    def engine(self) -> str | None:
        return self.spec.get("engine")

    @property
    def label(self) -> str:
        s = self.spec
        g = s["grasp"]
        what = {"attack": s.get("method"), "measure": f"{s.get('variant')} {s.get('engine')} {s.get('metric')}",
                "classify": f"{s.get('variant')} {s.get('classifier')}"}[self.kind]
        return f"{self.kind} {s['object']['name']} {g['family']}#{g['rank']} {what}"

    @property
    def mesh_id(self) -> str:
        """Which mesh the job works on (its attack's key, or the origin object's name)."""
        return self.depends_on or self.spec["object"]["name"]

    @property
    def scene(self) -> str | None:
        """Measurements sharing this key can reuse one set-up engine scene (same mesh, grasp, engine, tips)."""
        if self.kind != "measure":
            return None
        s = self.spec
        return canonical_json([s["object"]["name"], s["grasp"], s["variant"], s["attack_key"], s["engine"],
                               s["fingertip"], s["contact_model"], s["trial_config"],
                               s.get("gripper_model", "parametric")])


def settings_hash(spec: dict[str, Any]) -> str:
    """Hash of a job's settings without its identity (object, grasp, variant, attack key), so rows measured
    with the same settings can be grouped."""
    rest = {k: v for k, v in spec.items() if k not in ("object", "grasp", "variant", "attack_key")}
    return sha256_text(canonical_json(rest))[:16]


def make_job(kind: str, spec: dict[str, Any], depends_on: str | None = None) -> JobSpec:
    full = {"key_version": KEY_VERSION, "kind": kind, **spec}
    return JobSpec(key=sha256_text(canonical_json(full)), kind=kind, spec=full, depends_on=depends_on)


def _object_spec(o: SuiteObject) -> dict[str, Any]:
    return {"name": o.name, "source": o.source, "mesh_sha256": o.mesh_sha256, "mass_kg": o.mass_kg}


def _grasp_spec(g: SuiteGrasp) -> dict[str, Any]:
    return {"family": g.family, "rank": g.rank, "grasp": g.grasp.model_dump(mode="json")}


@dataclass(frozen=True)
class Selection:
    """Which part of the suite a run covers."""

    objects: list[str]
    families: list[str]
    ranks: list[int] | None  # None: every rank
    methods: list[str]  # variants: origin and/or attack methods
    engines: list[str]
    metrics: list[str]


#: Built-in classifiers that judge two-finger grasps only (PointNetGPD crops the parallel jaw's closing region):
#: they get no job for a three-finger grasp. A user's `module:function` classifier is asked about every grasp.
TWO_FINGER_CLASSIFIERS = ("pointnetgpd",)


def _calibration_sha(engine: str, gripper: str) -> str | None:
    """sha256 of the shipped Robotiq calibration for this engine and grasp kind (None when none is shipped)."""
    from advgrasp_xsim.backends.robotiq.calibration import curve_path

    path = curve_path(engine, "robotiq_2f85" if gripper == "two_finger" else "robotiq_3f")
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def plan(suite: Suite, sel: Selection, st: Settings) -> list[JobSpec]:
    """Every job of a run, attacks before the measurements that wait on them."""
    cm = st.contact_model().model_dump(mode="json")
    opts = asdict(st.metric_options())
    trial_cfg = TrialConfig().model_dump(mode="json")
    versions = {e: engine_package_version(e) for e in sel.engines}
    jobs: list[JobSpec] = []
    for name in sel.objects:
        o = suite.object(name)
        ospec = _object_spec(o)
        for fam in sel.families:
            for g in o.family_grasps(fam):
                if sel.ranks is not None and g.rank not in sel.ranks:
                    continue
                gspec = _grasp_spec(g)
                for variant in sel.methods:
                    attack_key = None
                    if variant != "origin":
                        params = st.attack_params(variant).model_dump(mode="json")
                        a = make_job("attack", {"object": ospec, "grasp": gspec, "method": variant, "seed": st.seed,
                                                "params": params, "contact_model": cm,
                                                "gravity": list(st.gravity)})
                        jobs.append(a)
                        attack_key = a.key
                    base = {"object": ospec, "grasp": gspec, "variant": variant, "attack_key": attack_key}
                    for engine in sel.engines:
                        for metric in sel.metrics:
                            spec = {**base, "engine": engine, "engine_version": versions[engine], "metric": metric,
                                    "mode": st.mode if metric != "hold" else "single", "fingertip": st.fingertip,
                                    "contact_model": cm, "trial_config": trial_cfg,
                                    "seed": st.seed if variant != "origin" else 0,
                                    "options": opts if metric != "hold" else
                                    {"grip_force_n": HOLD_GRIP_N, "mass_kg": HOLD_MASS_KG,
                                     "distance_m": HOLD_DISTANCE_M, "rotation_deg": HOLD_ROTATION_DEG}}
                            if st.profile is not None:
                                spec["profile"] = st.profile
                            if st.gripper_model != "parametric":
                                spec["gripper_model"] = st.gripper_model
                                # the shipped pad-force calibration is an input: a re-measured curve reruns
                                spec["hand_calibration_sha256"] = _calibration_sha(engine, g.grasp.gripper)
                            jobs.append(make_job("measure", spec, attack_key))
                    if st.classifier is not None and (st.classifier not in TWO_FINGER_CLASSIFIERS
                                                      or g.grasp.gripper == "two_finger"):
                        jobs.append(make_job("classify", {**base, "classifier": st.classifier, "seed": st.seed,
                                                          "threshold": CLASSIFIER_THRESHOLD}, attack_key))
    return jobs
