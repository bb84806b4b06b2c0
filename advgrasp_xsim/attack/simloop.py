"""Simulation in the loop: re-rank an annealing cycle's best shapes by what one engine measures.

The analytic objective is a model of the grasp; the engine is the judge. After each cycle the annealer's last
few best shapes (kept at least a small distance apart) and the cycle's starting shape (the incumbent) are
measured by one fast protocol in one engine (default: MinGF, fast bracket-and-bisect search, pad fingertips),
and the physically strongest attack (highest MinGF; ties go to the lower objective, then to the newer shape)
becomes the cycle's result and the next cycle's start. Every candidate passed the annealer's validity checks,
the displacement budget included, so the choice stays inside the budget. A candidate whose simulation went bad
scores nothing and is never chosen over a measured one; the incumbent can always be kept, so the measured
strength never falls from one cycle to the next.

The engine the attack was tuned in is not a fair judge of its transfer: measure the result in the others.
Cost: one convex decomposition (seconds, cached by mesh hash, so the final shape's is reused later) and one
fast MinGF search (about a second) per candidate.
"""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from advgrasp_xsim.backends.quiet import silenced_c_output
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols.mingf import STEP_N as MINGF_STEP_N

#: vertices (3, V) -> physical strength (MinGF in N; higher = the grasp needs more force), None if no valid value
Scorer = Callable[[np.ndarray], float | None]


def strength_from_result(res: dict[str, Any]) -> float | None:
    """A MinGF protocol result (JSON data) as a number: the value; '> start' as one step above the start (the
    grasp needs more than the search tried); '<= floor' as the floor; None when invalid."""
    status = res.get("status")
    if status == "ok" or status == "capped":
        v = res.get("value") if status == "ok" else res.get("bound_value")
        return None if v is None else float(v)
    if status == "not_held_at_start":
        return float(res["start"]) + float(res.get("resolution") or MINGF_STEP_N)
    return None


def engine_scorer(obj: RigidObject, grasp: Grasp, cm: ContactModel, engine: str, fingertip: str = "pad",
                  mode: str = "fast") -> Scorer:
    """A scorer measuring MinGF of a candidate shape of `obj` (same faces, moved vertices) in `engine`."""
    from advgrasp_xsim.backends.registry import ENGINES, require_installed
    from advgrasp_xsim.errors import UserError
    from advgrasp_xsim.protocols.jobs import run_job
    from advgrasp_xsim.protocols.measure import MetricOptions, analytic_prediction

    if engine not in ENGINES:
        raise UserError(f"unknown engine {engine!r} for the simulation in the loop; choose from {', '.join(ENGINES)}")
    require_installed(engine)

    with silenced_c_output((1,)):  # an engine's C-level import banner must not reach stdout (`--json` stays JSON)
        importlib.import_module(ENGINES[engine].import_name)
    faces = np.asarray(obj.mesh.faces)
    opts = MetricOptions()

    def score(xt: np.ndarray) -> float | None:
        cand = obj.with_mesh(trimesh.Trimesh(np.ascontiguousarray(xt.T), faces, process=False),
                             name=f"{obj.name}-candidate", deformed=True)
        try:
            analytic = analytic_prediction(cand, grasp, cm, "mingf", opts)
        except Exception:  # noqa: BLE001 - the guess only steers the search
            analytic = None
        r = run_job(engine, "mingf", mode, cand, grasp, cm, fingertip, opts, analytic, 0)
        if "error" in r:
            return None
        return strength_from_result(r["result"])

    return score


@dataclass
class Reranker:
    """Measures candidates once each (memoised by vertex bytes) and picks the strongest."""

    scorer: Scorer
    cache: dict[str, float | None] = field(default_factory=dict)
    measured: int = 0

    def score(self, xt: np.ndarray) -> float | None:
        key = hashlib.sha256(np.ascontiguousarray(xt, dtype=np.float64).tobytes()).hexdigest()
        if key not in self.cache:
            self.cache[key] = self.scorer(xt)
            self.measured += 1
        return self.cache[key]

    def choose(self, candidates: list[tuple[np.ndarray, float]]) -> tuple[int, list[float | None]]:
        """Index of the strongest of (vertices, objective) candidates (newest first), and every score.

        With no valid score at all, index 0 (the annealer's own best) is kept."""
        scores = [self.score(xt) for xt, _ in candidates]
        best: int | None = None
        best_score = 0.0
        for i, (s, (_, obj)) in enumerate(zip(scores, candidates)):
            if s is None:
                continue
            if best is None or s > best_score or (s == best_score and obj < candidates[best][1]):
                best, best_score = i, s
        return (0 if best is None else best), scores


__all__ = ["Reranker", "Scorer", "engine_scorer", "strength_from_result"]
