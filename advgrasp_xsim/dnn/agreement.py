"""The classifier against physics on a suite's original grasps: per engine, how often the two verdicts agree.

The suite file (`advgrasp-xsim suite build`) keeps, for each two-finger grasp, the hold trial of each engine
(`SuiteGrasp.holds`: 50 N per finger, 1 kg, bad beyond 0.03 m or 10 degrees; 'held' or 'slipped', other
statuses are no verdict). The classifier's verdict is P(good) >= 0.5 (the same grasp and camera rule as
`api.score_grasps`). Per engine: the confusion matrix [[not held: judged bad, judged good], [held: judged
bad, judged good]], the agreement (its trace over the valid trials) and the two "good" rates. No simulation
runs here: the verdicts are the ones stored in the suite. Beside physics, the same comparison against the
training label rule (`labels.label_contacts`) on these grasps: how well the classifier carries its own
labels over to scanned objects.
"""

from __future__ import annotations

from pathlib import Path

from typing import Any

import numpy as np

from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.dnn.api import SHIPPED, score_with
from advgrasp_xsim.dnn.labels import label_contacts
from advgrasp_xsim.objects import load_object
from advgrasp_xsim.suite.model import load_suite

THRESHOLD = 0.5


def suite_agreement(suite_path: str | Path, objects_dir: str | Path | None = None, classifier: str = SHIPPED,
                    seed: int = 0, weights: str | Path | None = None) -> dict:
    """Scores of every two-finger grasp of the suite and their agreement with each engine's hold verdict."""
    suite = load_suite(suite_path)
    rows: list[dict[str, Any]] = []
    for o in suite.objects:
        grasps = [g for g in o.grasps if g.grasp.gripper == "two_finger"]
        if not grasps:
            continue
        obj = load_object(o.source, objects_dir)
        scores, counts = score_with(obj, [g.grasp for g in grasps], classifier, seed, weights)
        for g, p, k in zip(grasps, scores, counts):
            lab = label_contacts(resolve_contacts(obj.mesh, g.grasp), obj.com, g.grasp.approach_array())
            rows.append({"object": o.name, "family": g.family, "rank": g.rank, "p_good": p, "points": k,
                         "label_good": lab.good, "mu_min": lab.mu_min,
                         "holds": {e: h.held for e, h in g.holds.items()}})
    engines = sorted({e for r in rows for e in r["holds"]})
    per_engine = {e: _agreement([(r["holds"].get(e), r["p_good"]) for r in rows]) for e in engines}
    p_good = np.array([r["p_good"] for r in rows])
    return {"suite": str(suite_path), "classifier": classifier, "seed": seed, "grasps": len(rows),
            "judged_good": int((p_good >= THRESHOLD).sum()),
            "mean_p_good": float(p_good.mean()) if len(p_good) else None,
            "hold_rule": "the suite's stored hold trials: 50 N per finger, 1 kg, bad beyond 0.03 m or 10 degrees",
            "engines": per_engine, "label_rule": _agreement([(r["label_good"], r["p_good"]) for r in rows]),
            "rows": rows}


def _agreement(pairs: list[tuple[bool | None, float]]) -> dict:
    """Confusion [[reference bad: judged bad, good], [reference good: ...]] over the pairs with a reference."""
    cm = np.zeros((2, 2), dtype=int)
    for ref, p in pairs:
        if ref is not None:
            cm[int(ref), int(p >= THRESHOLD)] += 1
    n = int(cm.sum())
    return {"valid": n, "confusion_matrix": cm.tolist(), "agreement": float(np.trace(cm) / n) if n else None,
            "reference_good_rate": float(cm[1].sum() / n) if n else None,
            "judged_good_rate": float(cm[:, 1].sum() / n) if n else None}
