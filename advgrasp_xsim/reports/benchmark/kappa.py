"""Fleiss' kappa (a fixed number of raters, here the engines) and Cohen's kappa (two raters: a pair of engines,
or a classifier and physics) over categorical verdicts.

For N subjects each rated by n raters into k categories with counts n_ij:
P_i = (sum_j n_ij^2 - n) / (n (n - 1)), P = mean_i P_i, p_j = sum_i n_ij / (N n), P_e = sum_j p_j^2 and
kappa = (P - P_e) / (1 - P_e). Undefined (None) when fewer than one subject, fewer than two raters, or when
every rating falls in one category (P_e = 1).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np


def fleiss_kappa_counts(counts: np.ndarray) -> float | None:
    """Kappa from an (N subjects, k categories) count matrix with equal row sums."""
    c = np.asarray(counts, dtype=float)
    if c.ndim != 2 or c.shape[0] == 0:
        return None
    n = c.sum(axis=1)
    if not np.allclose(n, n[0]):
        raise ValueError("every subject needs the same number of ratings")
    raters = float(n[0])
    if raters < 2:
        return None
    p_i = ((c * c).sum(axis=1) - raters) / (raters * (raters - 1.0))
    p_bar = float(p_i.mean())
    p_j = c.sum(axis=0) / (c.shape[0] * raters)
    p_e = float((p_j * p_j).sum())
    if np.isclose(p_e, 1.0):
        return None
    return (p_bar - p_e) / (1.0 - p_e)


def fleiss_kappa(ratings: Sequence[Sequence[Hashable]]) -> float | None:
    """Kappa from one list of category labels per subject (all of the same length)."""
    if not ratings:
        return None
    cats = sorted({r for subject in ratings for r in subject}, key=str)
    pos = {c: i for i, c in enumerate(cats)}
    counts = np.zeros((len(ratings), len(cats)))
    for i, subject in enumerate(ratings):
        for r in subject:
            counts[i, pos[r]] += 1
    return fleiss_kappa_counts(counts)


def cohen_kappa(a: Sequence[Hashable], b: Sequence[Hashable]) -> float | None:
    """Cohen's kappa of two raters over the same subjects: (p_o - p_e) / (1 - p_e), p_e from each rater's own
    category frequencies. None without subjects or when both raters use one and the same category only."""
    if len(a) != len(b):
        raise ValueError("both raters need the same subjects")
    if not a:
        return None
    cats = sorted(set(a) | set(b), key=str)
    pos = {c: i for i, c in enumerate(cats)}
    table = np.zeros((len(cats), len(cats)))
    for x, y in zip(a, b):
        table[pos[x], pos[y]] += 1
    n = table.sum()
    p_o = float(np.trace(table)) / n
    p_e = float((table.sum(axis=1) / n) @ (table.sum(axis=0) / n))
    if np.isclose(p_e, 1.0):
        return None
    return (p_o - p_e) / (1.0 - p_e)
