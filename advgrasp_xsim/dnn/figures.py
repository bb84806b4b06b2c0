"""The training record's figures (matplotlib, Agg): learning curves and the test objects' reliability diagram.

`write_figures(folder, ...)` writes `dnn_curves.png` (training and validation loss, training accuracy and
validation balanced accuracy, learning rate, per epoch) and `dnn_reliability.png` (accuracy against
confidence on the test objects, before and after temperature scaling, with the ECE of each) and returns
the file names written (no reliability diagram without test examples).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from advgrasp_xsim.dnn.metrics import expected_calibration_error, reliability_bins


def _curves(path: Path, curves: list[dict]) -> None:
    ep = [c["epoch"] for c in curves]
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(12, 3.4))
    a.plot(ep, [e["train_loss"] for e in curves], "o-", label="training")
    if "val_loss" in curves[0]:
        a.plot(ep, [e["val_loss"] for e in curves], "s-", label="validation objects")
    a.set(xlabel="epoch", ylabel="cross-entropy", title="loss")
    a.legend()
    b.plot(ep, [e["train_accuracy"] for e in curves], "o-", label="training accuracy")
    if "val_balanced_accuracy" in curves[0]:
        b.plot(ep, [e["val_balanced_accuracy"] for e in curves], "s-", label="validation balanced accuracy")
    b.axhline(0.85, color="grey", ls=":", lw=1)
    b.set(xlabel="epoch", ylabel="accuracy", title="accuracy", ylim=(0.5, 1.0))
    b.legend()
    c.plot(ep, [e["lr"] for e in curves], "o-")
    c.set(xlabel="epoch", ylabel="learning rate", title="schedule (cosine)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _reliability(path: Path, labels: np.ndarray, before: np.ndarray, after: np.ndarray) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.6), sharey=True)
    for ax, p, name in zip(axes, (before, after), ("uncalibrated", "temperature-scaled")):
        bins = reliability_bins(labels, p)
        mids = [(b["lo"] + b["hi"]) / 2 for b in bins]
        acc = [b["accuracy"] if b["accuracy"] is not None else 0.0 for b in bins]
        ax.bar(mids, acc, width=0.05, edgecolor="k", alpha=0.7, label="accuracy")
        ax.plot([0.5, 1], [0.5, 1], "k--", lw=1, label="perfect calibration")
        ax.set(xlabel="confidence max(p, 1-p)", title=f"{name}: ECE {expected_calibration_error(labels, p):.3f}",
               xlim=(0.5, 1), ylim=(0, 1))
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_ylabel("accuracy (test objects)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_figures(folder: Path, curves: list[dict], labels: np.ndarray, p_before: np.ndarray,
                  p_after: np.ndarray) -> list[str]:
    """Write the two figures into `folder`; return their file names."""
    folder.mkdir(parents=True, exist_ok=True)
    _curves(folder / "dnn_curves.png", curves)
    if len(labels) == 0:  # no test examples: nothing to calibrate against
        return ["dnn_curves.png"]
    _reliability(folder / "dnn_reliability.png", labels, p_before, p_after)
    return ["dnn_curves.png", "dnn_reliability.png"]
