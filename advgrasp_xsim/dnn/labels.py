"""Training labels the way PointNetGPD makes them: the lowest friction at which the grasp is force closure.

PointNetGPD (its dataset generator on top of Dex-Net) tests every grasp for force closure at a descending list
of friction coefficients, 2.0, 1.6, 1.2, 0.8, 0.5, 0.45, 0.4, and keeps the lowest one that still closes
(`mu_min`); its score is mu_min + 0.01 x (Ferrari-Canny epsilon quality at mu_min), and its two-class
network calls a grasp good when the score is at most 0.6 and bad otherwise (thresh_good = thresh_bad = 0.6).
On this list that means: good iff force closure at mu = 0.5. A grasp that is not force closure even at 2.0 is
bad.

Here force closure and epsilon are the toolkit's (`advgrasp_xsim.metrics`): GS > 0 with the method's soft
finger model (gamma 0.3 m, 8-edge cones, torques about the CoM) at each mu; the epsilon is GS at mu_min
(PointNetGPD's is Dex-Net's robust variant; it only breaks ties within a friction level, which the 0.6
threshold never uses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from advgrasp_xsim.contacts import Contacts
from advgrasp_xsim.metrics.evaluate import grasp_stability
from advgrasp_xsim.models import ContactModel

FRICTION_LEVELS = (2.0, 1.6, 1.2, 0.8, 0.5, 0.45, 0.4)
SCORE_THRESHOLD = 0.6
EPSILON_WEIGHT = 0.01
LABEL_RULE = ("PointNetGPD two-class rule: mu_min = lowest mu in (2.0, 1.6, 1.2, 0.8, 0.5, 0.45, 0.4), scanned "
              "downward until the grasp stops being force closure (GS > 0, soft fingers, gamma 0.3 m, 8-edge "
              "cones); score = mu_min + 0.01 * GS(mu_min); good iff score <= 0.6 (= force closure at mu 0.5); "
              "no force closure at mu 2.0 = bad")


@dataclass(frozen=True)
class GraspLabel:
    """mu_min (None: no force closure at any level), the epsilon at mu_min, the score and the class (1 good)."""

    mu_min: float | None
    epsilon: float
    score: float
    good: bool


def label_contacts(contacts: Contacts, com: np.ndarray, approach: np.ndarray | None = None,
                   gamma: float = 0.3) -> GraspLabel:
    """The PointNetGPD label of resolved contacts (torques about `com`)."""
    mu_min, eps = None, 0.0
    for mu in FRICTION_LEVELS:
        gs = grasp_stability(contacts, com, ContactModel(mu=mu, gamma=gamma), approach)
        if gs <= 0.0:
            break
        mu_min, eps = mu, gs
    if mu_min is None:
        return GraspLabel(None, 0.0, float("inf"), False)
    score = mu_min + EPSILON_WEIGHT * eps
    return GraspLabel(mu_min, eps, score, score <= SCORE_THRESHOLD)
