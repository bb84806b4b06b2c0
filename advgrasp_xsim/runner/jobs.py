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
  trial configuration, and for `hold` its thresholds and its grip-force rule (`--hold-force`: an absolute
  force, or `origin:F` with the key of the original's MinGF job it scales, so a re-measured original
  re-runs the holds that used it). The physics is deterministic, so a measurement's
  `seed` is that of the attack that made its mesh (0 on the origin): changing --seed re-runs the attacks and
  the measurements of their meshes, not the origin's;
- a pose sample (`--pose-samples`): the perturbed grasp, its index, sigmas and seed;
- classifier: variant, attack key, classifier name, seed, threshold, and for the shipped PointNetGPD the sha256
  of its weights (retrained weights re-run the classifier jobs instead of mixing two networks' verdicts).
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
from advgrasp_xsim.backends.collision import DEFAULT_COLLISION
from advgrasp_xsim.backends.registry import ENGINES
from advgrasp_xsim.models import ContactModel
from advgrasp_xsim.protocols.measure import MetricOptions
from advgrasp_xsim.suite.model import Suite, SuiteGrasp, SuiteObject

KEY_VERSION = 1
#: the `hold` verdict: one trial with 1 kg at the grip of the force rule; bad beyond 0.03 m or 10 degrees in the
#: hand. The default rule grips every variant with 1.25 x its original's MinGF (in the same engine and settings),
#: the grip that lifts the original, as the method's physical experiment does; an absolute force stays available.
HOLD_FORCE_DEFAULT = "origin:1.25"
HOLD_GRIP_N = 50.0  # the old fixed grip, `--hold-force 50`
HOLD_MAX_FACTOR = 10.0
HOLD_MAX_N = 1000.0
#: `--pose-samples K`: each protocol measurement (MinGF, MaxLM, MaxED) is repeated under K perturbed grasp
#: poses, a rigid motion of the grasp about its contacts' centroid with a translation of sigma 3 mm per axis
#: and a rotation vector of sigma 3 degrees per axis (the order of the pose noise of Dex-Net's robust grasp
#: metrics: a few mm and a few degrees); the same K poses for every variant and engine of a grasp, so the
#: comparison stays paired. The report uses the per-grasp median over the nominal and the perturbed poses.
POSE_SIGMA_M = 0.003
POSE_SIGMA_DEG = 3.0
MAX_POSE_SAMPLES = 100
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


@dataclass(frozen=True)
class HoldForce:
    """A hold grip-force rule: `origin:F` (F x the original's MinGF) or an absolute force in N."""

    factor: float | None = None  # origin:F
    newton: float | None = None  # absolute

    @property
    def text(self) -> str:
        return f"origin:{self.factor:g}" if self.factor is not None else f"{self.newton:g}"


def parse_hold_force(text: str) -> HoldForce:
    """`origin:1.25` or `50` -> the rule; anything else is a ValueError with a one-line message."""
    t = str(text).strip()
    head, colon, tail = t.partition(":")
    try:
        number = float(tail if colon else t)
    except ValueError:
        raise ValueError(f"--hold-force must be origin:FACTOR or a force in N, got {text!r}") from None
    if colon and head != "origin":
        raise ValueError(f"--hold-force must be origin:FACTOR or a force in N, got {text!r}")
    limit = HOLD_MAX_FACTOR if colon else HOLD_MAX_N
    if not 0.0 < number <= limit:
        what = "factor" if colon else "force"
        raise ValueError(f"--hold-force {what} must be in (0, {limit:g}], got {text!r}")
    return HoldForce(factor=number) if colon else HoldForce(newton=number)


def hold_grip(rule_factor: float, reference: dict[str, Any] | None) -> tuple[float | None, str, str | None]:
    """The grip of an `origin:F` hold from its original's MinGF record: (force N, status, reason).

    A MinGF value (or the `<=` floor bound, which lifted the original) gives F x it and status "done"; no
    force that lifts the original (MinGF > start), an invalid or unreachable original gives no force and the
    hold takes the original's status ("invalid" / "unreachable") with the reason; a failed or missing one "failed".
    """
    if reference is None:
        return None, "failed", "its original's MinGF has no result"
    status = reference.get("status")
    why = reference.get("reason") or "no reason recorded"
    if status == "done" and reference.get("bound") in ("=", "<=") and reference.get("bound_value"):
        return rule_factor * float(reference["bound_value"]), "done", None
    if status == "done":
        bound = f"{reference.get('bound')} {reference.get('bound_value'):g} N" if reference.get(
            "bound_value") is not None else "unknown"
        return None, "invalid", f"its original's MinGF is {bound}: no grip lifted the original"
    if status in ("invalid", "unreachable"):
        return None, status, f"its original's MinGF is {status}: {why}"
    return None, "failed", f"its original's MinGF failed: {why}"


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
    hold_force: str = HOLD_FORCE_DEFAULT
    pose_samples: int = 0
    profile: dict[str, str] | None = None  # name and hash; in a measurement's key only when not `exact`-based
    collision: str = DEFAULT_COLLISION  # adversarial variants' collision geometry (backends/collision.py)

    def contact_model(self) -> ContactModel:
        return ContactModel(mu=self.mu, gamma=self.gamma)

    def metric_options(self) -> MetricOptions:
        return MetricOptions(n_directions=self.n_directions)

    def attack_params(self, method: str) -> AttackParams:
        return AttackParams(**{**self.attack, "method": method, "seed": self.seed})


@dataclass(frozen=True)
class JobSpec:
    """One job: its key, kind, the key it waits on (None: none), its spec (the hashed inputs) and the job whose
    result it reads (`reference`: an `origin:F` hold reads its original's MinGF)."""

    key: str
    kind: str
    spec: dict[str, Any]
    depends_on: str | None = None
    reference: str | None = None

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
                               s.get("gripper_model", "parametric"), s.get("collision")])


def settings_hash(spec: dict[str, Any]) -> str:
    """Hash of a job's settings without its identity (object, grasp, variant, attack key), so rows measured
    with the same settings can be grouped."""
    rest = {k: v for k, v in spec.items() if k not in ("object", "grasp", "variant", "attack_key")}
    return sha256_text(canonical_json(rest))[:16]


def make_job(kind: str, spec: dict[str, Any], depends_on: str | None = None,
             reference: str | None = None) -> JobSpec:
    full = {"key_version": KEY_VERSION, "kind": kind, **spec}
    return JobSpec(key=sha256_text(canonical_json(full)), kind=kind, spec=full, depends_on=depends_on,
                   reference=reference)


def _object_spec(o: SuiteObject) -> dict[str, Any]:
    return {"name": o.name, "source": o.source, "mesh_sha256": o.mesh_sha256, "mass_kg": o.mass_kg}


def _grasp_spec(g: SuiteGrasp) -> dict[str, Any]:
    return {"family": g.family, "rank": g.rank, "grasp": g.grasp.model_dump(mode="json")}


def perturbed_grasp(grasp: dict[str, Any], seed_text: str, sigma_m: float = POSE_SIGMA_M,
                    sigma_deg: float = POSE_SIGMA_DEG) -> dict[str, Any]:
    """The grasp (JSON) moved rigidly about its contacts' centroid by a random rotation (rotation vector
    N(0, sigma_deg^2) per axis) and translation (N(0, sigma_m^2) per axis), seeded by `seed_text`."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(int(sha256_text(seed_text)[:16], 16))
    rot = Rotation.from_rotvec(np.radians(sigma_deg) * rng.standard_normal(3))
    shift = sigma_m * rng.standard_normal(3)
    c = np.asarray(grasp["contacts"], dtype=float)
    centre = c.mean(axis=0)
    out = dict(grasp)
    out["contacts"] = (rot.apply(c - centre) + centre + shift).tolist()
    for name in ("closing", "approach"):
        if grasp.get(name) is not None:
            v = rot.apply(np.asarray(grasp[name], dtype=float))
            out[name] = (v / np.linalg.norm(v, axis=-1, keepdims=True)).tolist()
    return out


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


def _weights_sha(classifier: str) -> str | None:
    """sha256 of the shipped PointNetGPD weights for the built-in classifier; None for a user's classifier."""
    if classifier not in TWO_FINGER_CLASSIFIERS:
        return None
    from advgrasp_xsim.dnn.api import shipped_weights_sha256

    return shipped_weights_sha256()


def plan(suite: Suite, sel: Selection, st: Settings) -> list[JobSpec]:
    """Every job of a run, attacks before the measurements that wait on them. An `origin:F` hold needs its
    original's MinGF in the same engine: that job is planned too when the selection leaves it out."""
    cm = st.contact_model().model_dump(mode="json")
    opts = asdict(st.metric_options())
    trial_cfg = TrialConfig().model_dump(mode="json")
    versions = {e: engine_package_version(e) for e in sel.engines}
    rule = parse_hold_force(st.hold_force)
    weights_sha = None if st.classifier is None else _weights_sha(st.classifier)
    jobs: dict[str, JobSpec] = {}

    def measure_job(base: dict[str, Any], gripper: str, engine: str, metric: str,
                    reference: JobSpec | None = None, pose: dict[str, Any] | None = None) -> JobSpec:
        variant = base["variant"]
        options: dict[str, Any] = opts
        if metric == "hold":
            options = {"mass_kg": HOLD_MASS_KG, "distance_m": HOLD_DISTANCE_M, "rotation_deg": HOLD_ROTATION_DEG}
            if reference is None:
                options["grip_force_n"] = rule.newton
            else:
                options.update(hold_force=rule.text, factor=rule.factor, reference_key=reference.key)
        spec = {**base, "engine": engine, "engine_version": versions[engine], "metric": metric,
                "mode": st.mode if metric != "hold" else "single", "fingertip": st.fingertip,
                "contact_model": cm, "trial_config": trial_cfg, "seed": st.seed if variant != "origin" else 0,
                "options": options}
        if variant != "origin":  # the origin's pieces are its decomposition under either method
            spec["collision"] = st.collision
        if pose is not None:  # a perturbed pose (--pose-samples); the nominal grasp's keys are unchanged
            spec["pose_sample"] = pose
        if st.profile is not None:
            spec["profile"] = st.profile
        if st.gripper_model != "parametric":
            spec["gripper_model"] = st.gripper_model
            # the shipped pad-force calibration is an input: a re-measured curve reruns
            spec["hand_calibration_sha256"] = _calibration_sha(engine, gripper)
        return make_job("measure", spec, base["attack_key"], None if reference is None else reference.key)

    def add(j: JobSpec) -> JobSpec:
        return jobs.setdefault(j.key, j)

    for name in sel.objects:
        o = suite.object(name)
        ospec = _object_spec(o)
        for fam in sel.families:
            for g in o.family_grasps(fam):
                if sel.ranks is not None and g.rank not in sel.ranks:
                    continue
                gspec = _grasp_spec(g)
                gripper = g.grasp.gripper
                origin_base = {"object": ospec, "grasp": gspec, "variant": "origin", "attack_key": None}
                for variant in sel.methods:
                    attack_key = None
                    if variant != "origin":
                        params = st.attack_params(variant).model_dump(mode="json")
                        attack_key = add(make_job("attack", {"object": ospec, "grasp": gspec, "method": variant,
                                                             "seed": st.seed, "params": params, "contact_model": cm,
                                                             "gravity": list(st.gravity)})).key
                    base = {"object": ospec, "grasp": gspec, "variant": variant, "attack_key": attack_key}
                    for engine in sel.engines:
                        for metric in sel.metrics:
                            ref = None
                            if metric == "hold" and rule.factor is not None:
                                ref = add(measure_job(origin_base, gripper, engine, "mingf"))
                            add(measure_job(base, gripper, engine, metric, ref))
                            if metric == "hold":
                                continue
                            for i in range(st.pose_samples):
                                seed_text = canonical_json([name, fam, g.rank, i, st.seed])
                                moved = {**gspec, "grasp": perturbed_grasp(gspec["grasp"], seed_text)}
                                add(measure_job({**base, "grasp": moved}, gripper, engine, metric,
                                                pose={"index": i + 1, "sigma_m": POSE_SIGMA_M,
                                                      "sigma_deg": POSE_SIGMA_DEG, "seed": st.seed}))
                    if st.classifier is not None and (st.classifier not in TWO_FINGER_CLASSIFIERS
                                                      or gripper == "two_finger"):
                        spec = {**base, "classifier": st.classifier, "seed": st.seed,
                                "threshold": CLASSIFIER_THRESHOLD}
                        if weights_sha is not None:
                            spec["weights_sha256"] = weights_sha
                        add(make_job("classify", spec, attack_key))
    return list(jobs.values())
