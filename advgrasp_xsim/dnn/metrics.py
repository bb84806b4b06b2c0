"""How good and how calibrated a classifier's P(good) is: the scores of the training record, numpy only.

- balanced accuracy: the mean of the recalls of the two classes (0.5 for a constant answer, whatever the
  class balance);
- ROC AUC: the probability that a random good example scores above a random bad one (Mann-Whitney U from
  the ranks; ties count half);
- expected calibration error (Guo et al. 2017): the predictions' confidence max(p, 1 - p) in `ECE_BINS`
  equal-width bins over [0.5, 1]; the mean over bins, weighted by their share of the examples, of
  |accuracy - mean confidence|;
- temperature scaling: the scalar T > 0 that minimises the negative log-likelihood of softmax(logits / T)
  (a bounded one-dimensional search on log T); it changes confidences, never the predicted class.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.stats import rankdata

ECE_BINS = 10
THRESHOLD = 0.5


def roc_auc(labels: np.ndarray, scores: np.ndarray) -> float | None:
    """Area under the ROC curve of `scores` for `labels` (1 positive); None if a class is missing."""
    y = np.asarray(labels).astype(bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    ranks = rankdata(np.asarray(scores, dtype=float))
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def reliability_bins(labels: np.ndarray, p_good: np.ndarray, bins: int = ECE_BINS) -> list[dict]:
    """Per confidence bin over [0.5, 1]: its edges, examples, mean confidence and accuracy (None when empty)."""
    p = np.asarray(p_good, dtype=float)
    y = np.asarray(labels).astype(int)
    conf = np.maximum(p, 1.0 - p)
    correct = (p >= THRESHOLD).astype(int) == y
    edges = np.linspace(0.5, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, conf, side="right") - 1, 0, bins - 1)
    out = []
    for b in range(bins):
        m = which == b
        out.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "examples": int(m.sum()),
                    "confidence": float(conf[m].mean()) if m.any() else None,
                    "accuracy": float(correct[m].mean()) if m.any() else None})
    return out


def expected_calibration_error(labels: np.ndarray, p_good: np.ndarray, bins: int = ECE_BINS) -> float | None:
    """ECE of the confidences (see the module docstring); None without examples."""
    n = len(labels)
    if n == 0:
        return None
    return float(sum(b["examples"] / n * abs(b["accuracy"] - b["confidence"])
                     for b in reliability_bins(labels, p_good, bins) if b["examples"]))


def classification_report(labels: np.ndarray, p_good: np.ndarray) -> dict:
    """Examples, accuracy, balanced accuracy, ROC AUC, ECE, the reliability bins and the confusion matrix
    [[true bad: predicted bad, good], [true good: predicted bad, good]] at P(good) >= 0.5."""
    y = np.asarray(labels).astype(int)
    p = np.asarray(p_good, dtype=float)
    if len(y) == 0:
        return {"examples": 0, "accuracy": None, "balanced_accuracy": None, "roc_auc": None, "ece": None,
                "confusion_matrix": [[0, 0], [0, 0]], "reliability": []}
    pred = (p >= THRESHOLD).astype(int)
    cm = np.zeros((2, 2), dtype=int)
    np.add.at(cm, (y, pred), 1)
    recalls = [cm[k, k] / cm[k].sum() for k in (0, 1) if cm[k].sum()]
    return {"examples": len(y), "accuracy": float((pred == y).mean()),
            "balanced_accuracy": float(np.mean(recalls)), "roc_auc": roc_auc(y, p),
            "ece": expected_calibration_error(y, p), "confusion_matrix": cm.tolist(),
            "reliability": reliability_bins(y, p)}


def _nll(logits: np.ndarray, labels: np.ndarray, temperature: float) -> float:
    z = logits / temperature
    z = z - z.max(axis=1, keepdims=True)
    logp = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
    return float(-logp[np.arange(len(labels)), labels].mean())


def fit_temperature(logits: np.ndarray, labels: np.ndarray, bounds: tuple[float, float] = (0.05, 20.0)) -> float:
    """The temperature T in `bounds` minimising the NLL of softmax(logits / T) on (logits (n, 2), labels (n,))."""
    lg = np.asarray(logits, dtype=np.float64)
    y = np.asarray(labels, dtype=np.int64)
    res = minimize_scalar(lambda s: _nll(lg, y, float(np.exp(s))), bounds=tuple(np.log(bounds)), method="bounded",
                          options={"xatol": 1e-4})
    return float(np.exp(res.x))
