"""The classifier API the benchmark calls: P(good) of each grasp, from the shipped PointNetGPD or a user's callable.

`score_grasps(obj, grasps, classifier, seed)`: for each two-finger grasp, the gripper frame from the resolved
contacts, the depth camera of the pose rule (`camera.grasp_camera`: 0.5 m, 30 degrees from the approach
toward finger 0), its points in the closing region, gripper frame (`frame.crop_closing_region`), then
- `classifier="pointnetgpd"`: that cloud resampled to 750 points and the shipped network's softmax P(good),
  temperature-scaled (the temperature fitted on the validation objects is stored with the weights);
  an empty closing region (no camera point between the pads) scores 0.0 (nothing to grasp);
- `classifier="package.module:callable"`: `callable(cloud, grasp)` with the cropped cloud itself ((N, 3)
  float64, gripper frame, metres, N >= 0, not resampled) and the Grasp; it must return a number in [0, 1].
The camera noise and the resampling are drawn from `seed` and the grasp itself (not its position in the
list), so a grasp scores the same alone or in a batch, and the same on every call with that seed.
Torch is imported only for "pointnetgpd"; a user callable needs none.
"""

from __future__ import annotations

import functools
import importlib
import math
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from advgrasp_xsim.dnn.camera import grasp_camera, region_corners, render
from advgrasp_xsim.dnn.frame import N_POINTS, crop_closing_region, gripper_frame, resample
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.models import Grasp
from advgrasp_xsim.objects import RigidObject

SHIPPED = "pointnetgpd"
WEIGHTS_PATH = Path(__file__).resolve().parent / "weights" / "pointnetgpd.pt"
SCORE_BATCH = 32
#: A user classifier: (cropped cloud (N, 3) in the gripper frame, metres; the grasp) -> score in [0, 1].
Classifier = Callable[[np.ndarray, Grasp], float]


def _grasp_rng(seed: int, grasp: Grasp, stream: int) -> np.random.Generator:
    key = zlib.crc32(grasp.model_dump_json().encode())
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, key, stream])


def grasp_cloud(obj: RigidObject, grasp: Grasp, seed: int = 0) -> np.ndarray:
    """The depth camera's points in the grasp's closing region, gripper frame (N, 3), metres."""
    frame = gripper_frame(obj, grasp)
    pts = render(obj.mesh, grasp_camera(frame), _grasp_rng(seed, grasp, 0), roi=region_corners(frame))
    return crop_closing_region(pts, frame)


def resolve_classifier(spec: str) -> Classifier:
    """'package.module:callable' (attribute path allowed after the colon) -> the callable; one-line UserError if not."""
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise UserError(f"unknown classifier {spec!r}; use {SHIPPED} or package.module:callable")
    try:
        target: object = importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - any failure to import the user's module is a user error
        raise UserError(f"classifier {spec!r}: cannot import {module_name!r} ({type(err).__name__}: "
                        f"{_one_line(err)})") from None
    for part in attr.split("."):
        if not hasattr(target, part):
            raise UserError(f"classifier {spec!r}: {module_name!r} has no attribute {attr!r}")
        target = getattr(target, part)
    if not callable(target):
        raise UserError(f"classifier {spec!r}: {attr!r} is not callable")
    return target


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def _as_score(value: object, spec: str, i: int) -> float:
    shown = " ".join(repr(value).split())[:60]
    bad = UserError(f"classifier {spec!r} returned {shown} for grasp {i}; "
                    "it must return a number in [0, 1]")
    if value is None or isinstance(value, (str, bytes)):
        raise bad
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise bad from None
    if not math.isfinite(x) or not 0.0 <= x <= 1.0:
        raise bad
    return x


@functools.lru_cache(maxsize=4)
def load_pointnetgpd(path: str | None = None):
    """The network with weights from `path` (default: the shipped ones), in eval mode, one CPU thread."""
    from advgrasp_xsim.dnn import require_torch

    torch = require_torch()
    from advgrasp_xsim.dnn.model import PointNetGPD

    p = Path(path) if path is not None else WEIGHTS_PATH
    if not p.is_file():
        raise UserError(f"PointNetGPD weights not found: {p}")
    try:
        state = torch.load(p, map_location="cpu", weights_only=True)
        model = PointNetGPD()
        model.load_state_dict(state)
    except Exception as err:  # noqa: BLE001 - a corrupt or foreign file
        raise UserError(f"{p}: not PointNetGPD weights ({type(err).__name__}: {_one_line(err)[:120]})") from None
    torch.set_num_threads(1)
    model.eval()
    return model


def score_with(obj: RigidObject, grasps: list[Grasp], classifier: str = SHIPPED, seed: int = 0,
               weights: str | Path | None = None) -> tuple[list[float], list[int]]:
    """Scores and the number of camera points in each closing region; `weights` replaces the shipped file."""
    fn = None if classifier == SHIPPED else resolve_classifier(classifier)
    model = load_pointnetgpd(None if weights is None else str(weights)) if fn is None else None
    clouds = [grasp_cloud(obj, g, seed) for g in grasps]
    counts = [len(c) for c in clouds]
    if fn is None:
        import torch

        from advgrasp_xsim.dnn.model import good_probability

        assert model is not None  # loaded above when no classifier function is given

        scores = [0.0] * len(grasps)
        live = [i for i, c in enumerate(clouds) if len(c)]
        if live:
            batch = np.stack([resample(clouds[i], _grasp_rng(seed, grasps[i], 1), N_POINTS) for i in live])
            # Chunks bound the memory (3 MB of activations per cloud); eval mode: a cloud's score is its own.
            probs = np.concatenate([good_probability(model, torch.from_numpy(batch[k:k + SCORE_BATCH])).numpy()
                                    for k in range(0, len(batch), SCORE_BATCH)])
            for i, p in zip(live, probs):
                scores[i] = float(p)
        return scores, counts
    scores = []
    for i, (cloud, g) in enumerate(zip(clouds, grasps)):
        try:
            value = fn(cloud, g)
        except Exception as err:  # noqa: BLE001 - the user's code failing is reported, not a traceback
            raise UserError(f"classifier {classifier!r} failed on grasp {i}: {type(err).__name__}: "
                            f"{_one_line(err)[:160]}") from None
        scores.append(_as_score(value, classifier, i))
    return scores, counts


def shipped_record() -> dict:
    """The training record of the shipped weights (data seed, objects, label rule, held-out accuracy, ...)."""
    import json

    path = WEIGHTS_PATH.with_suffix(".json")
    if not path.is_file():
        raise UserError(f"training record not found: {path}")
    return json.loads(path.read_text())


def shipped_weights_sha256() -> str | None:
    """sha256 of the shipped PointNetGPD weights file; None when it is missing."""
    import hashlib

    return hashlib.sha256(WEIGHTS_PATH.read_bytes()).hexdigest() if WEIGHTS_PATH.is_file() else None


def classifier_id(classifier: str = SHIPPED) -> str:
    """A stable name for stored results: 'pointnetgpd@<first 12 hex of the weights' sha256>' or the dotted path."""
    if classifier != SHIPPED:
        return classifier
    sha = shipped_weights_sha256()
    if sha is None:
        raise UserError(f"PointNetGPD weights not found: {WEIGHTS_PATH}")
    return f"{SHIPPED}@{sha[:12]}"


def score_grasps(obj: RigidObject, grasps: list[Grasp], classifier: str = "pointnetgpd", seed: int = 0) -> list[float]:
    """P(good) in [0, 1] of each two-finger grasp on `obj`, deterministic for a seed (see the module docstring)."""
    return score_with(obj, grasps, classifier, seed)[0]
