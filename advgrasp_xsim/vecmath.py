"""Small vector helpers for hot paths: numpy's cross product has a large fixed cost on short arrays."""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis with broadcasting, several times cheaper than np.cross for small inputs."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def unit_rows(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length."""
    return v / np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
