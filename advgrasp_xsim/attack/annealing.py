"""One simulated-annealing cycle over the control points of one cage.

Temperature starts at T0 and is multiplied by alpha after every proposal until it falls below Tmin, so a
cycle has ceil(log(Tmin / T0) / log(alpha)) proposals (912 for the paper's 1000, 1e-5, 0.98). A proposal
picks one active control point uniformly, takes it with its cage neighbours within `patch_rings` edges (a
local patch of the grid), and adds an independent Gaussian N(0, epsilon^2) to each coordinate of each
point of the patch. The vertices move by W[:, S] @ delta_S only (S the patch, W the mean value
coordinates of the active control points). A valid proposal is accepted by the Metropolis rule,
exp(-(f_new - f) / T) for a worse objective; the best shape of the cycle is kept, so the best objective
never increases. A check too costly for every proposal (self-intersection, ~10 ms) runs only on
proposals that would become the new best: one that fails it is rejected, so the best is always valid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from advgrasp_xsim.attack.objective import Evaluation, ShapeEvaluator


def n_steps(t0: float, t_min: float, alpha: float) -> int:
    """Proposals in one cycle of geometric cooling from t0 down to below t_min."""
    return max(1, math.ceil(math.log(t_min / t0) / math.log(alpha)))


def patches(adjacency: sp.csr_matrix, active: np.ndarray, n_rings: int) -> list[np.ndarray]:
    """For each active control point, the active points within `n_rings` cage edges (local indices)."""
    a = adjacency[active][:, active].astype(np.int32)
    reach = sp.eye(len(active), dtype=np.int32, format="csr")
    step = (a + sp.eye(len(active), dtype=np.int32)).tocsr()
    for _ in range(n_rings):
        reach = (reach @ step).tocsr()
        reach.data[:] = 1
    return [reach.indices[reach.indptr[i]:reach.indptr[i + 1]].copy() for i in range(len(active))]


@dataclass
class CycleOutcome:
    """What one cycle produced: best vertices (3, V) and their evaluation, counters and the best-value trace."""

    best_xt: np.ndarray
    best: Evaluation
    steps: int
    accepted: int
    improved: int
    rejected_invalid: dict[str, int]
    trace: list[float]
    recent_bests: list[tuple[np.ndarray, Evaluation]] = field(default_factory=list)


def anneal(
    evaluator: ShapeEvaluator,
    xt0: np.ndarray,
    start: Evaluation,
    weights_t: np.ndarray,
    patch_list: list[np.ndarray],
    epsilon: float,
    t0: float,
    t_min: float,
    alpha: float,
    rng: np.random.Generator,
    on_step: Callable[[int, float], None] | None = None,
    best_check: Callable[[np.ndarray], bool] | None = None,
    keep_bests: int = 0,
    keep_gap_m: float = 0.0,
) -> CycleOutcome:
    """Anneal from vertices `xt0` (3, V) with evaluation `start`; `weights_t` (n_active, V) are the MVC weights.

    `best_check(xt)` (False = reject, counted as 'intersect') is asked only about would-be new bests.
    `keep_bests` > 0 keeps the last that many new bests (the best shapes of the cycle, best first) in
    `recent_bests`, for re-ranking by simulation; a new best that no vertex of which is `keep_gap_m` away from
    the last kept one replaces it, so the kept shapes differ. It draws no random numbers: the run is unchanged.
    """
    xt = xt0.copy()
    cur = start
    best, best_xt = start, xt0.copy()
    steps = n_steps(t0, t_min, alpha)
    n_active = len(patch_list)
    accepted = improved = 0
    invalid: dict[str, int] = {"miss": 0, "flip": 0, "volume": 0, "budget": 0, "solver": 0, "intersect": 0}
    trace: list[float] = []
    recent: list[tuple[np.ndarray, Evaluation]] = []
    temp = t0
    for step in range(steps):
        s = patch_list[int(rng.integers(n_active))]
        delta = rng.normal(0.0, epsilon, size=(len(s), 3))
        cand_xt = xt + delta.T @ weights_t[s]
        ev = evaluator.evaluate(cand_xt)
        if isinstance(ev, str):
            invalid[ev] += 1
        else:
            diff = ev.objective - cur.objective
            if diff <= 0 or rng.random() < math.exp(-diff / temp):
                new_best = ev.objective < best.objective
                if new_best and best_check is not None and not best_check(cand_xt):
                    invalid["intersect"] += 1
                else:
                    xt, cur = cand_xt, ev
                    accepted += 1
                    if new_best:
                        best, best_xt = ev, cand_xt
                        improved += 1
                        if keep_bests > 0:
                            if recent and float(np.abs(cand_xt - recent[-1][0]).max()) < keep_gap_m:
                                recent[-1] = (cand_xt, ev)
                            else:
                                recent.append((cand_xt, ev))
                                del recent[:-keep_bests]
        trace.append(best.objective)
        temp *= alpha
        if on_step is not None:
            on_step(step, best.objective)
    return CycleOutcome(best_xt=best_xt, best=best, steps=steps, accepted=accepted, improved=improved,
                        rejected_invalid=invalid, trace=trace, recent_bests=recent[::-1])
