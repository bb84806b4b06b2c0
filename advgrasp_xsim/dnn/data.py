"""Training data: grasps on objects disjoint from AdvGrasp-20, labelled analytically, seen by the depth camera.

Objects (`training_objects`): the first 48 `pybullet_data:random/K` meshes and 14 procedural `builtin:` solids
(boxes, cylinders, spheres, capsules, superquadrics; no `builtin:banana`, which stands in for a benchmark
category). AdvGrasp-20 is scanned YCB / KIT / GRAB objects, none of which is among these. Every fifth object
is held out (object-disjoint split): the held-out accuracy is on shapes the network never saw.

Grasps: the suite's two-finger samplers (`advgrasp_xsim.suite.samplers`: half `sample_dexnet`, half
`sample_graspnet`, with the gripper collision check), widened so that both classes occur: Dex-Net's antipodal
cone at mu 1.2 instead of 0.6 and force closure required only at mu 2.0 (the top of PointNetGPD's friction
list) instead of 0.6, fewer surface points and robust-quality samples (the ranking is not used here). The
stand-in `sampling.sample_antipodal` stays available (`sampler="antipodal"`).

Per object: `POOL` candidates from the two-finger samplers, each labelled by `labels.label_contacts`; up to
`PER_CLASS` good and `PER_CLASS` bad ones are kept (class balance), each rendered once by the depth camera
with a jittered pose (tilt 15..45 degrees, azimuth -45..45 degrees, distance 0.4..0.6 m around the shipped
rule's 30 / 0 / 0.5), cropped to the closing region and resampled to 750 points. An example whose closing
region holds no camera point is dropped and counted. Everything is drawn from one seed.
"""

from __future__ import annotations

import json
import zipfile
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
from advgrasp_xsim.objects import RigidObject, load_object
from advgrasp_xsim.outputs import atomic_file

POOL = 100
PER_CLASS = 20
HOLDOUT_EVERY = 5
TILT_RANGE_DEG = (15.0, 45.0)
AZIMUTH_RANGE_DEG = (-45.0, 45.0)
DISTANCE_RANGE_M = (0.4, 0.6)

_E = "edge=0.015"
BUILTIN_TRAINING = (
    f"builtin:box?size=0.04,0.06,0.08&{_E}", f"builtin:box?size=0.03,0.05,0.1&{_E}",
    f"builtin:box?size=0.05,0.05,0.05&{_E}", f"builtin:box?size=0.02,0.07,0.12&{_E}",
    f"builtin:cylinder?radius=0.02&height=0.1&{_E}", f"builtin:cylinder?radius=0.03&height=0.08&{_E}",
    f"builtin:cylinder?radius=0.035&height=0.15&{_E}", f"builtin:sphere?radius=0.025&{_E}",
    f"builtin:sphere?radius=0.04&{_E}", f"builtin:capsule?radius=0.02&height=0.06&{_E}",
    f"builtin:capsule?radius=0.03&height=0.05&{_E}", f"builtin:superquadric?size=0.03,0.04,0.035&e1=0.3&e2=0.7&{_E}",
    f"builtin:superquadric?size=0.025,0.05,0.03&e1=0.8&e2=0.4&{_E}",
    f"builtin:superquadric?size=0.035,0.035,0.02&e1=1.2&e2=1.0&{_E}",
)
N_RANDOM = 48

#: A sampler: (object, rng, n) -> candidates with .grasp, .score, .width_m.
Sampler = Callable[[RigidObject, np.random.Generator, int], list]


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
Progress = Callable[[int, int, str], None]


def training_objects(n_random: int = N_RANDOM) -> list[str]:
    """The training object sources, in order (pybullet_data random meshes, then the built-in solids)."""
    return [f"pybullet_data:random/{k}" for k in range(n_random)] + list(BUILTIN_TRAINING)


@dataclass
class ObjectRecord:
    """What one object contributed: sampled candidates, their labels, the examples kept and dropped."""

    source: str
    split: str
    candidates: int = 0
    good: int = 0
    bad: int = 0
    kept_good: int = 0
    kept_bad: int = 0
    empty_crops: int = 0
    error: str | None = None


@dataclass
class Dataset:
    """Clouds (n, 750, 3) float32 in the gripper frame, labels (n,) int64 (1 good), split (n,) bool (True held out)."""

    clouds: np.ndarray
    labels: np.ndarray
    held_out: np.ndarray
    objects: list[ObjectRecord] = field(default_factory=list)


def jittered_camera_cloud(obj: RigidObject, candidate: Candidate, rng: np.random.Generator) -> np.ndarray:
    """The closing-region cloud (k, 3), gripper frame, of one candidate seen from a jittered camera pose."""
    frame = gripper_frame(obj, candidate.grasp)
    cam = grasp_camera(frame, distance_m=rng.uniform(*DISTANCE_RANGE_M), tilt_deg=rng.uniform(*TILT_RANGE_DEG),
                       azimuth_deg=rng.uniform(*AZIMUTH_RANGE_DEG))
    pts = render(obj.mesh, cam, rng, roi=region_corners(frame))
    return crop_closing_region(pts, frame)


def object_examples(obj: RigidObject, rng: np.random.Generator, record: ObjectRecord, sampler: Sampler,
                    pool: int = POOL, per_class: int = PER_CLASS) -> tuple[list[np.ndarray], list[int]]:
    """Balanced, labelled, rendered examples of one object; fills in `record`."""
    candidates = sampler(obj, rng, pool)
    record.candidates = len(candidates)
    by_class: dict[bool, list] = {True: [], False: []}
    for c in candidates:
        lab = label_contacts(resolve_contacts(obj.mesh, c.grasp), obj.com, c.grasp.approach_array())
        by_class[lab.good].append(c)
    record.good, record.bad = len(by_class[True]), len(by_class[False])
    clouds, labels = [], []
    for good in (True, False):
        for c in by_class[good][:per_class]:
            crop = jittered_camera_cloud(obj, c, rng)
            if len(crop) == 0:
                record.empty_crops += 1
                continue
            clouds.append(resample(crop, rng, N_POINTS))
            labels.append(int(good))
    record.kept_good, record.kept_bad = sum(labels), len(labels) - sum(labels)
    return clouds, labels


def build_dataset(seed: int, sources: list[str] | None = None, sampler: Sampler = suite_sampler,
                  pool: int = POOL, per_class: int = PER_CLASS, progress: Progress | None = None) -> Dataset:
    """The whole training set for `seed`; an object that cannot be loaded is recorded with its error and skipped."""
    sources = training_objects() if sources is None else sources
    seeds = np.random.SeedSequence(seed).spawn(len(sources))
    clouds: list[np.ndarray] = []
    labels: list[int] = []
    held: list[bool] = []
    records = []
    for i, (src, ss) in enumerate(zip(sources, seeds)):
        split = "held_out" if i % HOLDOUT_EVERY == HOLDOUT_EVERY - 1 else "train"
        rec = ObjectRecord(source=src, split=split)
        records.append(rec)
        if progress:
            progress(i, len(sources), src)
        try:
            obj = load_object(src)
            c, lab = object_examples(obj, np.random.default_rng(ss), rec, sampler, pool, per_class)
        except UserError as err:
            rec.error = str(err)
            continue
        clouds += c
        labels += lab
        held += [split == "held_out"] * len(lab)
    if progress:
        progress(len(sources), len(sources), "done")
    return Dataset(np.asarray(clouds, dtype=np.float32).reshape(-1, N_POINTS, 3), np.asarray(labels, dtype=np.int64),
                   np.asarray(held, dtype=bool), records)


def save_cache(path: Path, settings: dict, ds: Dataset) -> None:
    """Store a data set with the settings that made it (.npz)."""
    meta = json.dumps({"settings": settings, "objects": [asdict(r) for r in ds.objects]})
    # Through a file handle: numpy would append ".npz" to a bare path, and the cache would never be found again.
    with atomic_file(path, "--data-cache") as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, clouds=ds.clouds, labels=ds.labels, held_out=ds.held_out, meta=np.array(meta))


def load_cache(path: Path, settings: dict) -> Dataset | None:
    """The data set stored at `path` if it was made with `settings`, else None (it is then rebuilt and
    rewritten); a file there that is not such a cache is a UserError, never overwritten silently."""
    if not Path(path).is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta["settings"] != settings:
                return None
            ds = Dataset(z["clouds"], z["labels"], z["held_out"], [ObjectRecord(**r) for r in meta["objects"]])
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as err:
        raise UserError(f"--data-cache {path} is not a data cache written by `dnn train` "
                        f"({type(err).__name__})") from None
    if not (ds.clouds.ndim == 3 and ds.clouds.shape[1:] == (N_POINTS, 3) and len(ds.labels) == len(ds.clouds)
            == len(ds.held_out) and np.isfinite(ds.clouds).all()):
        raise UserError(f"--data-cache {path}: the stored examples are malformed")
    return ds
