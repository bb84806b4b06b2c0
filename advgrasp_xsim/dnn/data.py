"""Training data: grasps on objects disjoint from AdvGrasp-20, labelled analytically, seen by the depth camera.

Objects (`training_objects`): the thousand `pybullet_data:random/K` meshes and `PER_FAMILY` procedural
`builtin:` solids per family (boxes, cylinders, spheres, capsules, superquadrics, sizes and exponents drawn
from a fixed generator; no `builtin:banana`, which stands in for a benchmark category). AdvGrasp-20 is
scanned YCB / KIT / GRAB objects, none of which is among these. The split into train, validation and test
is by object (`split_objects`): a permutation drawn from the seed, `SPLIT_FRACTIONS` of the objects each, so
validation and test scores are on shapes the network never saw.

Grasps: the suite's two-finger samplers (`advgrasp_xsim.suite.samplers`: half `sample_dexnet`, half
`sample_graspnet`, with the gripper collision check), widened so that both classes occur: Dex-Net's antipodal
cone at mu 1.2 instead of 0.6 and force closure required only at mu 2.0 (the top of PointNetGPD's friction
list) instead of 0.6. The stand-in `sampling.sample_antipodal` stays available (`sampler="antipodal"`).

Per object: `pool` candidates, each labelled by `labels.label_contacts`; up to `per_class` good and as many
bad ones are kept (class balance), each rendered `views` times by the depth camera with a jittered pose
(tilt 15..45 degrees, azimuth -45..45 degrees, distance 0.4..0.6 m around the scoring rule's 30 / 0 / 0.5)
and a jittered depth noise (0.5..1.5 mm), cropped to the closing region and resampled to 750 points. A view
whose closing region holds no camera point is dropped and counted (a grasp keeps its other views; a grasp
with none is dropped). Training adds point dropout on top (`train.augment`).

Cache: rendering is most of the data's cost, so each object's examples are one file in a cache folder,
keyed by the data settings and the object's own seed (drawn from the seed and the object's name, not its
place in the list). Adding objects or resuming an interrupted build computes only the missing files.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.dnn.camera import grasp_camera, region_corners, render
from advgrasp_xsim.dnn.frame import N_POINTS, crop_closing_region, gripper_frame, resample
from advgrasp_xsim.dnn.labels import label_contacts
from advgrasp_xsim.dnn.sampling import Candidate, sample_antipodal
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.executor import run_tasks
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.outputs import atomic_file

DATA_VERSION = 2
POOL = 100
PER_CLASS = 20
VIEWS = 2
N_RANDOM = 1000
PER_FAMILY = 40
SPLITS = ("train", "validation", "test")
SPLIT_FRACTIONS = (0.70, 0.15, 0.15)
TILT_RANGE_DEG = (15.0, 45.0)
AZIMUTH_RANGE_DEG = (-45.0, 45.0)
DISTANCE_RANGE_M = (0.4, 0.6)
NOISE_RANGE_M = (0.0005, 0.0015)
#: The procedural objects' parameters come from this fixed generator seed (the same list for every data seed).
PROCEDURAL_SEED = 2019
EDGE_M = 0.015

#: A sampler: (object, rng, n) -> candidates with .grasp, .score, .width_m.
Sampler = Callable[[RigidObject, np.random.Generator, int], list]
Progress = Callable[[int, int, str], None]


def suite_sampler(obj: RigidObject, rng: np.random.Generator, n: int) -> list:
    """Half Dex-Net, half GraspNet candidates from the suite's samplers, widened to sample bad grasps too."""
    from advgrasp_xsim.models import ContactModel
    from advgrasp_xsim.suite.samplers import sample_dexnet, sample_graspnet
    from advgrasp_xsim.suite.settings import DexnetSettings, GraspnetSettings

    wide = ContactModel(mu=2.0)
    dex = sample_dexnet(obj, rng, n // 2, contact_model=wide, settings=DexnetSettings(
        sampling_mu=1.2, surface_points=60, robust_samples=3, robust_top=30, approach_angles=4))
    net = sample_graspnet(obj, rng, n - n // 2, contact_model=wide,
                          settings=GraspnetSettings(surface_points=40, max_candidates=800))
    return dex + net


SAMPLERS: dict[str, Sampler] = {"suite": suite_sampler, "antipodal": sample_antipodal}
SAMPLER_NOTES = {
    "suite": "advgrasp_xsim.suite.samplers: sample_dexnet (sampling_mu 1.2, surface_points 60, robust_samples 3, "
             "robust_top 30, approach_angles 4) + sample_graspnet (surface_points 40, max_candidates 800), both "
             "with force closure required at mu 2.0 and the coal collision check; half the pool each",
    "antipodal": "advgrasp_xsim.dnn.sampling.sample_antipodal (max tilt 45 deg, width 2..80 mm, no collision check)",
}


def procedural_objects(per_family: int = PER_FAMILY) -> list[str]:
    """`per_family` boxes, cylinders, spheres, capsules and superquadrics, sized to fit the 85 mm stroke somewhere.

    Family k draws from its own generator (seed `PROCEDURAL_SEED` + k), so a smaller `per_family` gives a
    prefix of each family of a larger one (and their cached examples).
    """
    e = f"edge={EDGE_M}"

    def box(rng: np.random.Generator) -> str:
        s = rng.uniform(0.015, 0.12, size=3)
        s[rng.integers(3)] = rng.uniform(0.015, 0.07)  # at least one side the hand can close on
        return f"builtin:box?size={s[0]:.4f},{s[1]:.4f},{s[2]:.4f}&{e}"

    def cylinder(rng: np.random.Generator) -> str:
        return f"builtin:cylinder?radius={rng.uniform(0.008, 0.038):.4f}&height={rng.uniform(0.02, 0.18):.4f}&{e}"

    def sphere(rng: np.random.Generator) -> str:
        return f"builtin:sphere?radius={rng.uniform(0.01, 0.04):.4f}&{e}"

    def capsule(rng: np.random.Generator) -> str:
        return f"builtin:capsule?radius={rng.uniform(0.008, 0.035):.4f}&height={rng.uniform(0.01, 0.12):.4f}&{e}"

    def superquadric(rng: np.random.Generator) -> str:
        a = rng.uniform(0.012, 0.06, size=3)
        a[rng.integers(3)] = rng.uniform(0.01, 0.035)
        return (f"builtin:superquadric?size={a[0]:.4f},{a[1]:.4f},{a[2]:.4f}"
                f"&e1={rng.uniform(0.2, 1.5):.3f}&e2={rng.uniform(0.2, 1.5):.3f}&{e}")

    out: list[str] = []
    for k, family in enumerate((box, cylinder, sphere, capsule, superquadric)):
        rng = np.random.default_rng(PROCEDURAL_SEED + k)
        drawn: list[str] = []
        while len(drawn) < per_family:
            s = family(rng)
            if s not in drawn:  # the parameters are rounded: a repeat is drawn again
                drawn.append(s)
        out += drawn
    return out


def training_objects(n_random: int = N_RANDOM, per_family: int = PER_FAMILY) -> list[str]:
    """The training object sources, in order (pybullet_data random meshes, then the procedural solids)."""
    return [f"pybullet_data:random/{k}" for k in range(n_random)] + procedural_objects(per_family)


def split_objects(sources: list[str], seed: int) -> dict[str, str]:
    """Each source's split ('train', 'validation' or 'test'): a seeded permutation cut at `SPLIT_FRACTIONS`."""
    order = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5EED]).permutation(len(sources))
    n_val = round(SPLIT_FRACTIONS[1] * len(sources))
    n_test = round(SPLIT_FRACTIONS[2] * len(sources))
    split = {}
    for rank, i in enumerate(order):
        split[sources[i]] = "validation" if rank < n_val else "test" if rank < n_val + n_test else "train"
    return split


@dataclass
class ObjectRecord:
    """What one object contributed: sampled candidates, their labels, the grasps and views kept and dropped."""

    source: str
    split: str = ""
    candidates: int = 0
    good: int = 0
    bad: int = 0
    kept_good: int = 0
    kept_bad: int = 0
    empty_crops: int = 0
    cpu_seconds: float = 0.0
    error: str | None = None


@dataclass
class Dataset:
    """Clouds (n, views, 750, 3) float16 metres in the gripper frame (a view whose crop was empty is NaN),
    labels (n,) int64 (1 good), mu_min (n,) (NaN: no force closure at 2.0), split (n,) index into SPLITS,
    obj (n,) index into `objects`."""

    clouds: np.ndarray
    labels: np.ndarray
    mu_min: np.ndarray
    split: np.ndarray
    obj: np.ndarray
    objects: list[ObjectRecord] = field(default_factory=list)

    def part(self, name: str) -> np.ndarray:
        """Indices of the examples in split `name`."""
        return np.flatnonzero(self.split == SPLITS.index(name))


def settings_key(settings: dict) -> str:
    """The cache folder name of a data configuration (first 12 hex of the settings' sha256)."""
    return hashlib.sha256(json.dumps({**settings, "version": DATA_VERSION}, sort_keys=True).encode()).hexdigest()[:12]


def object_rng(seed: int, source: str) -> np.random.Generator:
    """The object's own generator: from the data seed and its name (not its place in the list)."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(source.encode())])


def jittered_camera_cloud(obj: RigidObject, candidate: Candidate, rng: np.random.Generator) -> np.ndarray:
    """The closing-region cloud (k, 3), gripper frame, of one candidate seen from a jittered camera pose."""
    frame = gripper_frame(obj, candidate.grasp)
    cam = grasp_camera(frame, distance_m=rng.uniform(*DISTANCE_RANGE_M), tilt_deg=rng.uniform(*TILT_RANGE_DEG),
                       azimuth_deg=rng.uniform(*AZIMUTH_RANGE_DEG))
    pts = render(obj.mesh, cam, rng, roi=region_corners(frame), noise_m=rng.uniform(*NOISE_RANGE_M))
    return crop_closing_region(pts, frame)


def object_examples(obj: RigidObject, rng: np.random.Generator, record: ObjectRecord, sampler: Sampler,
                    pool: int = POOL, per_class: int = PER_CLASS,
                    views: int = VIEWS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Balanced, labelled, rendered examples of one object: clouds (k, views, 750, 3), labels (k,), mu_min (k,)."""
    candidates = sampler(obj, rng, pool)
    record.candidates = len(candidates)
    by_class: dict[bool, list] = {True: [], False: []}
    for c in candidates:
        lab = label_contacts(resolve_contacts(obj.mesh, c.grasp), obj.com, c.grasp.approach_array())
        by_class[lab.good].append((c, lab))
    record.good, record.bad = len(by_class[True]), len(by_class[False])
    keep = min(per_class, len(by_class[True]), len(by_class[False]))  # balanced within the object
    clouds, labels, mus = [], [], []
    for good in (True, False):
        for c, lab in by_class[good][:keep]:
            vs = np.full((views, N_POINTS, 3), np.nan, dtype=np.float32)
            for v in range(views):
                crop = jittered_camera_cloud(obj, c, rng)
                if len(crop) == 0:
                    record.empty_crops += 1
                    continue
                vs[v] = resample(crop, rng, N_POINTS)
            if np.isnan(vs[:, 0, 0]).all():
                continue
            clouds.append(vs)
            labels.append(int(good))
            mus.append(np.nan if lab.mu_min is None else lab.mu_min)
    record.kept_good, record.kept_bad = sum(labels), len(labels) - sum(labels)
    return (np.asarray(clouds, dtype=np.float16).reshape(-1, views, N_POINTS, 3), np.asarray(labels, dtype=np.int64),
            np.asarray(mus, dtype=np.float64))


def _cache_file(cache_dir: Path, settings: dict, source: str) -> Path:
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in source)[:80]
    return Path(cache_dir) / settings_key(settings) / f"{safe}-{zlib.crc32(source.encode()):08x}.npz"


def build_object(source: str, settings: dict, cache_dir: Path | None = None) -> tuple[ObjectRecord, tuple]:
    """One object's examples (from the cache when there, else computed and stored there)."""
    path = _cache_file(cache_dir, settings, source) if cache_dir is not None else None
    if path is not None and path.is_file():
        return read_object(path, source)
    c0 = time.process_time()
    rec = ObjectRecord(source=source)
    arrays: tuple = (np.zeros((0, settings["views"], N_POINTS, 3), np.float16), np.zeros(0, np.int64), np.zeros(0))
    try:
        obj = load_object(source)
        arrays = object_examples(obj, object_rng(settings["seed"], source), rec, SAMPLERS[settings["sampler"]],
                                 settings["pool"], settings["per_class"], settings["views"])
    except UserError as err:
        rec.error = str(err)
    rec.cpu_seconds = time.process_time() - c0
    if path is not None:
        with atomic_file(path, "--data-cache") as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, clouds=arrays[0], labels=arrays[1], mu_min=arrays[2],
                                meta=np.array(json.dumps({"record": asdict(rec), "settings": settings})))
    return rec, arrays


def read_object(path: Path, source: str) -> tuple[ObjectRecord, tuple]:
    """A cached object's record and arrays; a file that is not one is a UserError, never used silently."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            rec = ObjectRecord(**meta["record"])
            arrays = (z["clouds"], z["labels"], z["mu_min"])
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as err:
        raise UserError(f"--data-cache: {path} is not a data cache file written by `dnn train` "
                        f"({type(err).__name__})") from None
    if rec.source != source or not (arrays[0].ndim == 4 and arrays[0].shape[2:] == (N_POINTS, 3)
                                    and len(arrays[1]) == len(arrays[0]) == len(arrays[2])):
        raise UserError(f"--data-cache: {path} is malformed or belongs to another object")
    return rec, arrays


def build_dataset(seed: int, sources: list[str] | None = None, sampler: str = "suite", pool: int = POOL,
                  per_class: int = PER_CLASS, views: int = VIEWS, cache_dir: Path | None = None, workers: int = 1,
                  progress: Progress | None = None) -> Dataset:
    """The examples of `sources` for `seed`, split by object; cached per object when `cache_dir` is given.

    `workers` > 1 builds objects in that many spawned processes (each object's result depends only on its own
    seed).
    """
    if sampler not in SAMPLERS:
        raise UserError(f"unknown sampler {sampler!r}; choose from {', '.join(SAMPLERS)}")
    sources = training_objects() if sources is None else list(sources)
    settings = {"seed": int(seed), "sampler": sampler, "pool": pool, "per_class": per_class, "views": views}
    if cache_dir is not None:
        (Path(cache_dir) / settings_key(settings)).mkdir(parents=True, exist_ok=True)
    splits = split_objects(sources, seed)
    jobs = [(s, settings, cache_dir) for s in sources]
    finished = 0

    def done(i: int, _: object) -> None:
        nonlocal finished
        finished += 1
        if progress:
            progress(finished, len(sources), sources[i])

    results = run_tasks(build_object, jobs, workers, on_done=done)
    records, clouds, labels, mus, split, obj = [], [], [], [], [], []
    for k, (rec, (c, lab, mu)) in enumerate(results):
        rec.split = splits[rec.source]
        records.append(rec)
        clouds.append(c)
        labels.append(lab)
        mus.append(mu)
        split.append(np.full(len(lab), SPLITS.index(rec.split), dtype=np.int8))
        obj.append(np.full(len(lab), k, dtype=np.int32))
    return Dataset(np.concatenate(clouds).reshape(-1, views, N_POINTS, 3), np.concatenate(labels),
                   np.concatenate(mus), np.concatenate(split), np.concatenate(obj), records)


def default_workers() -> int:
    """Processes for the data build: the CPUs this process may use."""
    return max(1, len(os.sched_getaffinity(0)))
