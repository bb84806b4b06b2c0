"""A scored candidate grasp, shared by the three samplers, and the greedy diverse best-first selection."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from advgrasp_xsim.models import Grasp
from advgrasp_xsim.suite.settings import DiversitySettings


@dataclass(frozen=True)
class Candidate:
    """A grasp with its family's score.

    `score` is the family's ranking score named by `score_name`; `higher_is_better` says which way it ranks
    (graspnet's min_friction is lower-better). `tie_break` (higher better) orders equal scores.
    `width_m` is the opening the grasp needs (jaw width, or the three-finger spread diameter).
    `gs` is the grasp stability at the analytic contact model (mu 0.6, gamma 0.3 m); `force_closure` is gs > 0.
    """

    grasp: Grasp
    score: float
    score_name: str
    width_m: float
    gs: float
    force_closure: bool
    higher_is_better: bool = True
    tie_break: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def sort_key(self) -> tuple[float, float]:
        """Ascending sort key: best candidate first."""
        return (-self.score if self.higher_is_better else self.score, -self.tie_break)

    @property
    def centre(self) -> np.ndarray:
        return self.grasp.contact_array().mean(axis=0)

    @property
    def axis(self) -> np.ndarray:
        """Two-finger: the closing axis; three-finger: the approach (the hand's orientation)."""
        g = self.grasp
        return g.closing_array()[0] if g.gripper == "two_finger" else g.approach_array()


def best_first(cands: Iterable[Candidate]) -> list[Candidate]:
    """Candidates sorted best first (stable, so equal keys keep the sampler's order)."""
    return sorted(cands, key=lambda c: c.sort_key)


def distinct(a: Candidate, b: Candidate, settings: DiversitySettings) -> bool:
    """Diverse pair: centres at least min_centre_distance apart, or axes at least min_axis_angle apart.

    The two-finger axis is a line (its sign does not matter); the three-finger approach is a direction.
    """
    if float(np.linalg.norm(a.centre - b.centre)) >= settings.min_centre_distance_m:
        return True
    c = float(a.axis @ b.axis)
    if a.grasp.gripper == "two_finger":
        c = abs(c)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))) >= settings.min_axis_angle_deg


def diverse_accepted(cands: Iterable[Candidate], accept: Callable[[Candidate], bool], wanted: int,
                     settings: DiversitySettings, max_attempts: int) -> Iterator[tuple[Candidate, bool]]:
    """Walk candidates best first; skip one too close to an accepted one; `accept` decides (e.g. a lift trial).

    Yields (candidate, accepted) per attempt, stopping after `wanted` acceptances or `max_attempts` attempts.
    """
    kept: list[Candidate] = []
    attempts = 0
    for c in best_first(cands):
        if len(kept) >= wanted or attempts >= max_attempts:
            return
        if any(not distinct(c, k, settings) for k in kept):
            continue
        attempts += 1
        ok = accept(c)
        if ok:
            kept.append(c)
        yield c, ok
