"""The method's measurement protocols, backend-neutral: MinGF, MaxLM and MaxED on top of one grasp trial."""

from advgrasp_xsim.protocols.maxed import max_external_disturbance
from advgrasp_xsim.protocols.maxlm import max_liftable_mass
from advgrasp_xsim.protocols.mingf import min_grasp_force
from advgrasp_xsim.protocols.result import METRICS, ProtocolResult
from advgrasp_xsim.protocols.sweep import MODES
from advgrasp_xsim.protocols.trial import run_disturbance, run_trial, settled_hold

__all__ = ["METRICS", "MODES", "ProtocolResult", "max_external_disturbance", "max_liftable_mass",
           "min_grasp_force", "run_disturbance", "run_trial", "settled_hold"]
