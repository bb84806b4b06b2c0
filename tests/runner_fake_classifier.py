"""A stand-in classifier for the runner tests: a deterministic score from the object's volume."""

from __future__ import annotations


def score(obj, grasps, seed=0):
    return [min(1.0, float(obj.mesh.volume) * 1000.0) for _ in grasps]
