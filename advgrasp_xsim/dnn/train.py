"""Training PointNetGPD on the analytic labels, seeded, on the CPU, and the training record shipped with it.

Adam (lr 1e-3), cross-entropy, batches of 32, a fixed number of epochs, batch order from a seeded torch
generator, deterministic kernels, a fixed thread count (1 by default: the machine is shared). The weights
are a `state_dict` (`torch.save`); the record (JSON, next to the weights with the suffix .json) holds the
data seed, the objects and what each contributed, the label rule, the counts, the per-epoch loss and the
held-out accuracy and confusion matrix, and the wall and CPU time.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from advgrasp_xsim import jsonout
from advgrasp_xsim.dnn import camera, data
from advgrasp_xsim.dnn.frame import CLOSING_HALF_EXTENTS_M, N_POINTS
from advgrasp_xsim.dnn.labels import LABEL_RULE
from advgrasp_xsim.dnn.model import PointNetGPD, good_probability
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import atomic_files, check_out_file

BATCH_SIZE = 32
LEARNING_RATE = 1e-3
RECORD_FORMAT = 1
#: Clouds per forward pass when evaluating: (B, 1024, 750) float32 activations are 3 MB per cloud.
EVAL_BATCH = 32

#: Epoch progress: (epoch done, epochs, mean training loss of that epoch).
EpochProgress = Callable[[int, int, float], None]


def seed_torch(seed: int, threads: int = 1) -> None:
    """Same seed, same thread count -> the same weights (deterministic CPU kernels)."""
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def train_model(clouds: np.ndarray, labels: np.ndarray, epochs: int, seed: int = 0, batch_size: int = BATCH_SIZE,
                lr: float = LEARNING_RATE, threads: int = 1,
                progress: EpochProgress | None = None) -> tuple[PointNetGPD, list[float]]:
    """A PointNetGPD fitted to (clouds (n, N, 3) metres, labels (n,) 0/1); returns it and the loss per epoch."""
    if len(clouds) < 2:
        raise UserError("training needs at least two examples")
    seed_torch(seed, threads)
    model = PointNetGPD()
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    x = torch.from_numpy(np.ascontiguousarray(clouds, dtype=np.float32))
    y = torch.from_numpy(np.asarray(labels, dtype=np.int64))
    gen = torch.Generator().manual_seed(seed)
    losses = []
    for epoch in range(epochs):
        model.train()
        order = torch.randperm(len(x), generator=gen)
        total, seen = 0.0, 0
        for start in range(0, len(x), batch_size):
            idx = order[start:start + batch_size]
            if len(idx) < 2:  # batch norm needs two samples in training mode
                continue
            opt.zero_grad()
            loss = F.cross_entropy(model(x[idx]), y[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            seen += len(idx)
        losses.append(total / max(seen, 1))
        if progress:
            progress(epoch + 1, epochs, losses[-1])
    model.eval()
    return model, losses


def evaluate(model: PointNetGPD, clouds: np.ndarray, labels: np.ndarray) -> dict:
    """Accuracy and the confusion matrix [[true bad: predicted bad, good], [true good: predicted bad, good]]."""
    if len(clouds) == 0:
        return {"examples": 0, "accuracy": None, "confusion_matrix": [[0, 0], [0, 0]]}
    probs = [good_probability(model, torch.from_numpy(np.ascontiguousarray(clouds[i:i + EVAL_BATCH]))).numpy()
             for i in range(0, len(clouds), EVAL_BATCH)]
    pred = (np.concatenate(probs) >= 0.5).astype(int)
    cm = np.zeros((2, 2), dtype=int)
    np.add.at(cm, (np.asarray(labels, dtype=int), pred), 1)
    return {"examples": int(len(labels)), "accuracy": float((pred == labels).mean()),
            "confusion_matrix": cm.tolist()}


def _counts(labels: np.ndarray) -> dict[str, int]:
    return {"good": int(labels.sum()), "bad": int(len(labels) - labels.sum())}


def run_training(out: Path, seed: int = 0, epochs: int = 8, n_random: int = data.N_RANDOM, pool: int = data.POOL,
                 per_class: int = data.PER_CLASS, threads: int = 1, data_progress: data.Progress | None = None,
                 epoch_progress: EpochProgress | None = None, data_cache: Path | None = None,
                 sampler: str = "suite") -> dict:
    """Build the data set, train, evaluate on the held-out objects, write `out` and its record; return the record.

    `data_cache` (.npz): reuse the examples stored there by an earlier run with the same data settings, or store
    them there (the data is most of the CPU time when tuning the training).
    """
    out = Path(out)
    record_path = out.with_suffix(".json")
    check_out_file(out)  # before the data build: a bad output path wastes no minutes
    if record_path == out:
        raise UserError(f"--out {out}: the weights file cannot end in .json (the training record goes there)")
    t0, c0 = time.perf_counter(), time.process_time()
    if sampler not in data.SAMPLERS:
        raise UserError(f"unknown sampler {sampler!r}; choose from {', '.join(data.SAMPLERS)}")
    settings = {"seed": seed, "n_random": n_random, "pool": pool, "per_class": per_class, "sampler": sampler}
    ds = data.load_cache(data_cache, settings) if data_cache is not None else None
    if ds is None:
        ds = data.build_dataset(seed, data.training_objects(n_random), sampler=data.SAMPLERS[sampler], pool=pool,
                                per_class=per_class, progress=data_progress)
        if data_cache is not None:
            data.save_cache(data_cache, settings, ds)
    t1, c1 = time.perf_counter(), time.process_time()
    train_x, train_y = ds.clouds[~ds.held_out], ds.labels[~ds.held_out]
    test_x, test_y = ds.clouds[ds.held_out], ds.labels[ds.held_out]
    model, losses = train_model(train_x, train_y, epochs, seed=seed, threads=threads, progress=epoch_progress)
    t2, c2 = time.perf_counter(), time.process_time()
    # Both files or neither: the weights and their record are staged and renamed into place together.
    with atomic_files([out, record_path]) as (weights_tmp, record_tmp):
        with open(weights_tmp, "wb") as fh:
            torch.save(model.state_dict(), fh)
        record = _record(ds, seed, sampler, epochs, threads, losses, model, train_x, train_y, test_x, test_y,
                         (t0, c0, t1, c1, t2, c2), hashlib.sha256(weights_tmp.read_bytes()).hexdigest())
        record_tmp.write_text(jsonout.dumps(record, indent=2) + "\n")
    return record


def _record(ds, seed: int, sampler: str, epochs: int, threads: int, losses: list[float], model, train_x, train_y,
            test_x, test_y, times: tuple[float, ...], weights_sha256: str) -> dict:
    """The training record written next to the weights (settings, data, counts, losses, accuracy, times)."""
    t0, c0, t1, c1, t2, c2 = times
    return {
        "format": RECORD_FORMAT,
        "model": "PointNetGPD (shared MLP 3-64-128-1024, max pool, FC 1024-512-256-2), advgrasp_xsim.dnn.model",
        "n_points": N_POINTS,
        "classes": ["bad", "good"],
        "data_seed": seed,
        "train_seed": seed,
        "label_rule": LABEL_RULE,
        "sampler": {"name": sampler, "recipe": data.SAMPLER_NOTES[sampler]},
        "camera": {**asdict(camera.Intrinsics()), "depth_noise_m": camera.DEPTH_NOISE_M,
                   "training_tilt_deg": list(data.TILT_RANGE_DEG), "training_azimuth_deg": list(data.AZIMUTH_RANGE_DEG),
                   "training_distance_m": list(data.DISTANCE_RANGE_M), "scoring_tilt_deg": camera.CAMERA_TILT_DEG,
                   "scoring_distance_m": camera.CAMERA_DISTANCE_M},
        "closing_region_half_extents_m": CLOSING_HALF_EXTENTS_M.tolist(),
        "objects": [asdict(r) for r in ds.objects],
        "counts": {"train": _counts(train_y), "held_out": _counts(test_y),
                   "empty_crops_dropped": sum(r.empty_crops for r in ds.objects),
                   "objects_skipped": sum(r.error is not None for r in ds.objects)},
        "epochs": epochs, "batch_size": BATCH_SIZE, "learning_rate": LEARNING_RATE, "threads": threads,
        "loss_per_epoch": losses,
        "train": evaluate(model, train_x, train_y),
        "held_out": evaluate(model, test_x, test_y),
        "seconds": {"data_wall": t1 - t0, "data_cpu": c1 - c0, "train_wall": t2 - t1, "train_cpu": c2 - c1},
        "torch_version": torch.__version__,
        "weights_sha256": weights_sha256,
    }
