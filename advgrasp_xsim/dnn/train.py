"""Training PointNetGPD on the analytic labels, seeded, on the CPU, and the training record shipped with it.

Recipe: Adam (lr 1e-3, weight decay 1e-4), cross-entropy, batches of 32, a cosine learning-rate schedule
over `epochs`, early stopping on the validation objects (the weights of the epoch with the lowest validation
loss are kept; training stops after `patience` epochs without improvement, or when the next epoch would pass
`max_minutes` of wall time). Each epoch draws `samples_per_epoch` training grasps (all when 0), one of each
grasp's rendered views, and PointNetGPD-style point dropout (`augment`). The forward pass runs in bfloat16
autocast on CPUs that have it (`bf16`, about 1.6x faster here); evaluation is float32.

Calibration: temperature scaling (Guo et al. 2017), one scalar T fitted on the validation objects' logits by
minimising the negative log-likelihood; stored in the weights (`PointNetGPD.temperature`), so the shipped
P(good) is calibrated. Evaluation on the test objects: accuracy, balanced accuracy, ROC AUC, the confusion
matrix and the expected calibration error (`metrics.expected_calibration_error`).

Batch order, views and dropout come from seeded generators; deterministic kernels; a fixed thread count.
"""

from __future__ import annotations

import copy
import hashlib
import math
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
from advgrasp_xsim.dnn.metrics import classification_report, fit_temperature
from advgrasp_xsim.dnn.model import PointNetGPD
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.outputs import atomic_files, check_out_file

BATCH_SIZE = 32
LEARNING_RATE = 1e-3
WEIGHT_DECAY = 1e-4
PATIENCE = 3
DROPOUT_RANGE = (0.0, 0.4)
RECORD_FORMAT = 2
#: Clouds per forward pass when evaluating: (B, 1024, 750) float32 activations are 3 MB per cloud.
EVAL_BATCH = 64

#: Epoch progress: (epoch done, epochs, the epoch's curve entry).
EpochProgress = Callable[[int, int, dict], None]


def keep_freed_memory() -> bool:
    """Ask glibc to keep freed blocks instead of returning them to the kernel; True if it could.

    A training step allocates activations of about 100 MB (32 clouds x 1024 channels x 750 points); glibc
    serves blocks that large by mmap and unmaps them on free, so every step faults them in again: on this
    machine 40 % of the training CPU was kernel time. With mmap off and no trimming the heap is reused
    (measured: 2.8 -> 2.0 CPU seconds for five steps).
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        m_trim_threshold, m_mmap_max = -1, -4  # glibc's mallopt parameter numbers
        return bool(libc.mallopt(m_mmap_max, 0)) and bool(libc.mallopt(m_trim_threshold, 2**31 - 1))
    except (OSError, AttributeError):
        return False


def seed_torch(seed: int, threads: int = 1) -> None:
    """Same seed, same thread count -> the same weights (deterministic CPU kernels)."""
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def bf16_supported() -> bool:
    """Whether this CPU has native bfloat16 arithmetic (else autocast would be slower, not faster)."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def augment(clouds: np.ndarray, rng: np.random.Generator,
            drop_range: tuple[float, float] = DROPOUT_RANGE) -> np.ndarray:
    """Point dropout: drop a fraction in `drop_range` of each cloud's points, refill to N by resampling the rest.

    clouds (B, N, 3) -> (B, N, 3) float32. A sensor loses points in patches and at grazing angles; the rule
    here is PointNetGPD's resampling applied to a random subset, which keeps the count the network expects.
    """
    b, n, _ = clouds.shape
    out = np.empty((b, n, 3), dtype=np.float32)
    for i in range(b):
        keep = max(1, round(n * (1.0 - rng.uniform(*drop_range))))
        kept = rng.choice(n, size=keep, replace=False)
        out[i] = clouds[i, kept[rng.integers(0, keep, size=n)]]
    return out


def pick_views(clouds: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """One rendered view per grasp (B, N, 3): a random valid one, or the first valid one when `rng` is None."""
    valid = ~np.isnan(clouds[:, :, 0, 0])
    if rng is None:
        v = valid.argmax(axis=1)
    else:
        scores = rng.random(valid.shape) * valid - (~valid)
        v = scores.argmax(axis=1)
    return clouds[np.arange(len(clouds)), v].astype(np.float32)


def all_views(clouds: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every valid rendered view as its own example: (m, N, 3) float32, (m,) labels."""
    valid = ~np.isnan(clouds[:, :, 0, 0])
    g, v = np.nonzero(valid)
    return clouds[g, v].astype(np.float32), labels[g]


def logits_of(model: PointNetGPD, clouds: np.ndarray) -> np.ndarray:
    """Raw logits (n, 2), float32 forward in eval mode, in chunks."""
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(clouds), EVAL_BATCH):
            out.append(model(torch.from_numpy(np.ascontiguousarray(clouds[i:i + EVAL_BATCH], np.float32))).numpy())
    return np.concatenate(out) if out else np.zeros((0, 2), np.float32)


def train_model(train_clouds: np.ndarray, train_labels: np.ndarray, val_clouds: np.ndarray | None = None,
                val_labels: np.ndarray | None = None, epochs: int = 30, seed: int = 0, batch_size: int = BATCH_SIZE,
                lr: float = LEARNING_RATE, threads: int = 1, samples_per_epoch: int = 0, patience: int = PATIENCE,
                max_minutes: float = 0.0, bf16: bool = False,
                progress: EpochProgress | None = None) -> tuple[PointNetGPD, list[dict]]:
    """A PointNetGPD fitted to (clouds (n, views, N, 3) metres, labels (n,) 0/1), early-stopped on validation.

    Returns the model with the weights of its best validation epoch (the last epoch without validation data)
    and one curve entry per epoch (lr, train loss and accuracy, validation loss and balanced accuracy, times).
    """
    if len(train_clouds) < 2:
        raise UserError("training needs at least two examples")
    seed_torch(seed, threads)
    keep_freed_memory()
    model = PointNetGPD()
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=WEIGHT_DECAY)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs, eta_min=lr * 0.02)
    gen = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng([seed, 0xA6])
    y_all = torch.from_numpy(np.asarray(train_labels, dtype=np.int64))
    val_x, val_y = (all_views(val_clouds, val_labels)
                    if val_clouds is not None and val_labels is not None and len(val_clouds) else (None, None))
    curves: list[dict] = []
    best, best_loss, since_best = None, math.inf, 0
    t_start, c_start = time.perf_counter(), time.process_time()
    for epoch in range(epochs):
        t_epoch = time.perf_counter()
        model.train()
        order = torch.randperm(len(train_clouds), generator=gen)
        if samples_per_epoch:
            order = order[:samples_per_epoch]
        total, correct, seen = 0.0, 0, 0
        for start in range(0, len(order), batch_size):
            idx = order[start:start + batch_size]
            if len(idx) < 2:  # batch norm needs two samples in training mode
                continue
            xb = torch.from_numpy(augment(pick_views(train_clouds[idx.numpy()], rng), rng))
            yb = y_all[idx]
            opt.zero_grad()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                logits = model(xb)
            loss = F.cross_entropy(logits.float(), yb)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            correct += int((logits.detach().argmax(1) == yb).sum())
            seen += len(idx)
        entry = {"epoch": epoch + 1, "lr": opt.param_groups[0]["lr"], "train_loss": total / max(seen, 1),
                 "train_accuracy": correct / max(seen, 1)}
        sched.step()
        if val_x is not None and val_y is not None:
            lg = logits_of(model, val_x)
            entry["val_loss"] = float(F.cross_entropy(torch.from_numpy(lg), torch.from_numpy(val_y)))
            entry["val_balanced_accuracy"] = classification_report(val_y, _softmax1(lg))["balanced_accuracy"]
            if entry["val_loss"] < best_loss:
                best_loss, since_best, best = entry["val_loss"], 0, copy.deepcopy(model.state_dict())
            else:
                since_best += 1
        epoch_wall = time.perf_counter() - t_epoch
        entry["wall_s"] = time.perf_counter() - t_start
        entry["cpu_s"] = time.process_time() - c_start
        curves.append(entry)
        if progress:
            progress(epoch + 1, epochs, entry)
        if val_x is not None and since_best >= patience:
            break
        if max_minutes and entry["wall_s"] + epoch_wall > 60.0 * max_minutes:
            break
    if best is not None:
        model.load_state_dict(best)
    model.eval()
    return model, curves


def _softmax1(logits: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    z = logits / temperature
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e[:, 1] / e.sum(axis=1)


def evaluate(model: PointNetGPD, clouds: np.ndarray, labels: np.ndarray) -> dict:
    """The classification report of (clouds (n, N, 3), labels) with the model's calibrated P(good)."""
    lg = logits_of(model, clouds)
    return classification_report(labels, _softmax1(lg, float(model.get_buffer("temperature").item())))


def run_training(out: Path, seed: int = 0, epochs: int = 30, n_random: int = data.N_RANDOM,
                 per_family: int = data.PER_FAMILY, pool: int = data.POOL, per_class: int = data.PER_CLASS,
                 views: int = data.VIEWS, threads: int = 1, samples_per_epoch: int = 0, patience: int = PATIENCE,
                 max_minutes: float = 0.0, bf16: bool | None = None, workers: int = 1,
                 data_progress: data.Progress | None = None, epoch_progress: EpochProgress | None = None,
                 data_cache: Path | None = None, sampler: str = "suite", figures: Path | None = None) -> dict:
    """Build (or read from the cache) the data, train, calibrate, evaluate on the test objects; write `out`
    and its record (and, with `figures`, the curves and reliability diagram there); return the record."""
    out = Path(out)
    record_path = out.with_suffix(".json")
    check_out_file(out)  # before the data build: a bad output path wastes no minutes
    if record_path == out:
        raise UserError(f"--out {out}: the weights file cannot end in .json (the training record goes there)")
    bf16 = bf16_supported() if bf16 is None else bf16
    t0, c0 = time.perf_counter(), time.process_time()
    ds = data.build_dataset(seed, data.training_objects(n_random, per_family), sampler=sampler, pool=pool,
                            per_class=per_class, views=views, cache_dir=data_cache, workers=workers,
                            progress=data_progress)
    t1, c1 = time.perf_counter(), time.process_time()
    tr, va, te = ds.part("train"), ds.part("validation"), ds.part("test")
    if len(tr) < 2:
        raise UserError("training needs at least two examples")
    model, curves = train_model(ds.clouds[tr], ds.labels[tr], ds.clouds[va], ds.labels[va], epochs, seed=seed,
                                threads=threads, samples_per_epoch=samples_per_epoch, patience=patience,
                                max_minutes=max_minutes, bf16=bf16, progress=epoch_progress)
    t2, c2 = time.perf_counter(), time.process_time()
    val_x, val_y = all_views(ds.clouds[va], ds.labels[va])
    test_x, test_y = all_views(ds.clouds[te], ds.labels[te])
    val_logits = logits_of(model, val_x)
    temperature = fit_temperature(val_logits, val_y) if len(val_y) else 1.0
    test_logits = logits_of(model, test_x)
    uncalibrated = classification_report(test_y, _softmax1(test_logits))
    model.get_buffer("temperature").fill_(temperature)
    train_x, train_y = pick_views(ds.clouds[tr], None), ds.labels[tr]
    t3, c3 = time.perf_counter(), time.process_time()
    evals = {"train": evaluate(model, train_x, train_y), "validation": evaluate(model, val_x, val_y),
             "held_out": classification_report(test_y, _softmax1(test_logits, temperature))}
    evals["held_out_uncalibrated"] = uncalibrated
    # Both files or neither: the weights and their record are staged and renamed into place together.
    with atomic_files([out, record_path]) as (weights_tmp, record_tmp):
        with open(weights_tmp, "wb") as fh:
            torch.save(model.state_dict(), fh)
        record = _record(ds, seed, sampler, (pool, per_class, views), epochs, threads, bf16, samples_per_epoch,
                         patience, max_minutes, curves, temperature, evals,
                         (t0, c0, t1, c1, t2, c2, t3, c3), hashlib.sha256(weights_tmp.read_bytes()).hexdigest())
        if figures is not None:
            from advgrasp_xsim.dnn.figures import write_figures

            record["figures"] = write_figures(Path(figures), curves, test_y, _softmax1(test_logits),
                                              _softmax1(test_logits, temperature))
        record_tmp.write_text(jsonout.dumps(record, indent=2) + "\n")
    return record


def _counts(labels: np.ndarray) -> dict[str, int]:
    return {"good": int(labels.sum()), "bad": int(len(labels) - labels.sum())}


def _record(ds: data.Dataset, seed: int, sampler: str, sizes: tuple[int, int, int], epochs: int, threads: int,
            bf16: bool, samples_per_epoch: int, patience: int, max_minutes: float, curves: list[dict],
            temperature: float, evals: dict, times: tuple[float, ...], weights_sha256: str) -> dict:
    """The training record written next to the weights (settings, data, split, curves, scores, times)."""
    t0, c0, t1, c1, t2, c2, t3, c3 = times
    pool, per_class, views = sizes
    best = min(curves, key=lambda e: e.get("val_loss", math.inf)) if curves and "val_loss" in curves[0] else None
    return {
        "format": RECORD_FORMAT,
        "model": "PointNetGPD (shared MLP 3-64-128-1024, max pool, FC 1024-512-256-2), advgrasp_xsim.dnn.model",
        "n_points": N_POINTS,
        "classes": ["bad", "good"],
        "data_seed": seed,
        "train_seed": seed,
        "label_rule": LABEL_RULE,
        "sampler": {"name": sampler, "recipe": data.SAMPLER_NOTES[sampler], "pool": pool, "per_class": per_class},
        "camera": {**asdict(camera.Intrinsics()), "depth_noise_m": camera.DEPTH_NOISE_M,
                   "training_depth_noise_m": list(data.NOISE_RANGE_M), "training_views": views,
                   "training_tilt_deg": list(data.TILT_RANGE_DEG), "training_azimuth_deg": list(data.AZIMUTH_RANGE_DEG),
                   "training_distance_m": list(data.DISTANCE_RANGE_M), "scoring_tilt_deg": camera.CAMERA_TILT_DEG,
                   "scoring_distance_m": camera.CAMERA_DISTANCE_M},
        "augmentation": {"point_dropout": list(DROPOUT_RANGE), "view": "one of the rendered views at random"},
        "closing_region_half_extents_m": CLOSING_HALF_EXTENTS_M.tolist(),
        "split": {"by": "object", "seed": seed, "fractions": dict(zip(data.SPLITS, data.SPLIT_FRACTIONS)),
                  "objects": {s: sum(r.split == s for r in ds.objects) for s in data.SPLITS}},
        "objects": [asdict(r) for r in ds.objects],
        "counts": {**{s: _counts(ds.labels[ds.part(s)]) for s in data.SPLITS},
                   "held_out_views": evals["held_out"]["examples"],
                   "empty_crops_dropped": sum(r.empty_crops for r in ds.objects),
                   "objects_skipped": sum(r.error is not None for r in ds.objects),
                   "objects_without_both_classes": sum(r.error is None and r.kept_good == 0 for r in ds.objects)},
        "training": {"epochs_max": epochs, "epochs_run": len(curves), "best_epoch": best["epoch"] if best else None,
                     "batch_size": BATCH_SIZE, "learning_rate": LEARNING_RATE, "weight_decay": WEIGHT_DECAY,
                     "schedule": "cosine to 2 % over epochs_max", "patience": patience,
                     "samples_per_epoch": samples_per_epoch, "max_minutes": max_minutes, "threads": threads,
                     "bf16_autocast": bf16},
        "curves": curves,
        "temperature": temperature,
        "train": evals["train"],
        "validation": evals["validation"],
        "held_out": evals["held_out"],
        "held_out_uncalibrated": evals["held_out_uncalibrated"],
        "seconds": {"data_wall": t1 - t0, "data_cpu": c1 - c0, "train_wall": t2 - t1, "train_cpu": c2 - c1,
                    "calibration_wall": t3 - t2, "calibration_cpu": c3 - c2,
                    "data_cpu_of_objects": sum(r.cpu_seconds for r in ds.objects)},
        "torch_version": torch.__version__,
        "weights_sha256": weights_sha256,
    }
