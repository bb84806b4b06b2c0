"""One call that resolves a grasp on an object and computes LC, GS, force closure and the minimal grip force."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict

from advgrasp_xsim.contacts import Contacts, resolve_contacts
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.metrics.lift import lift_capability, min_grip_force
from advgrasp_xsim.metrics.stability import epsilon_quality
from advgrasp_xsim.metrics.wrench import wrench_primitives

GRAVITY = (0.0, 0.0, -9.81)


class GraspMetrics(BaseModel):
    """Analytic grasp metrics. Forces in N, lengths in m, mass in kg; LC and GS are dimensionless ratios."""

    model_config = ConfigDict(frozen=True)

    lc: float
    gs: float
    force_closure: bool
    min_grip_force_n: float | None  # None when no forces balance gravity
    mass: float
    com: list[float]
    gravity: list[float]
    contacts: list[list[float]]
    normals: list[list[float]]
    contact_model: ContactModel


def grasp_stability(
    contacts: Contacts, com: np.ndarray, cm: ContactModel, approach: np.ndarray | None = None
) -> float:
    """GS of resolved contacts about `com`; `approach` orients the linearised cones (pass the grasp's)."""
    W = wrench_primitives(contacts.points, contacts.normals, com, cm.mu, cm.gamma, cm.cone_edges,
                          cm.torque_scale, reference=approach)
    return epsilon_quality(W)


def metrics_for_contacts(
    contacts: Contacts,
    com: np.ndarray,
    mass: float,
    cm: ContactModel,
    gravity: tuple[float, float, float] | np.ndarray = GRAVITY,
    approach: np.ndarray | None = None,
) -> GraspMetrics:
    """All analytic metrics of resolved contacts (torques about `com`); `approach` as in `grasp_stability`."""
    g = np.asarray(gravity, dtype=float)
    lc, _ = lift_capability(contacts.points, contacts.normals, com, mass, g, cm.mu, cm.gamma)
    fmin, _ = min_grip_force(contacts.points, contacts.normals, com, mass, g, cm.mu, cm.gamma)
    gs = grasp_stability(contacts, com, cm, approach)
    return GraspMetrics(
        lc=lc,
        gs=gs,
        force_closure=gs > 0.0,
        min_grip_force_n=None if not np.isfinite(fmin) else fmin,
        mass=mass,
        com=[float(x) for x in com],
        gravity=[float(x) for x in g],
        contacts=contacts.points.tolist(),
        normals=contacts.normals.tolist(),
        contact_model=cm,
    )


def evaluate_grasp(
    obj: RigidObject,
    grasp: Grasp,
    cm: ContactModel | None = None,
    gravity: tuple[float, float, float] | np.ndarray = GRAVITY,
) -> GraspMetrics:
    """Resolve the grasp's closing lines on the object, then compute its analytic metrics."""
    contacts = resolve_contacts(obj.mesh, grasp)
    return metrics_for_contacts(contacts, obj.com, obj.mass, cm or ContactModel(), gravity, grasp.approach_array())
