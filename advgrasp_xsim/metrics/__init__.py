"""Analytic grasp metrics: lift capability (LC), grasp stability (GS), minimal grip force."""

from advgrasp_xsim.metrics.evaluate import GraspMetrics, evaluate_grasp, metrics_for_contacts
from advgrasp_xsim.metrics.lift import lift_capability, min_grip_force
from advgrasp_xsim.metrics.stability import epsilon_quality

__all__ = ["GraspMetrics", "evaluate_grasp", "metrics_for_contacts", "lift_capability", "min_grip_force",
           "epsilon_quality"]
