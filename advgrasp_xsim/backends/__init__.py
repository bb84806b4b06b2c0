"""Physics engines behind one grasp-trial interface (`base.Backend`), looked up by name in `registry`.

Nothing here imports an engine: `registry.get_backend(name)` does, lazily.
"""

from advgrasp_xsim.backends.base import (Backend, Disturbance, EngineSettings, FingerContact, Pose, Snapshot,
                                         TrialConfig, TrialResult)
from advgrasp_xsim.backends.registry import available_engines, get_backend, is_installed

__all__ = ["Backend", "Disturbance", "EngineSettings", "FingerContact", "Pose", "Snapshot", "TrialConfig",
           "TrialResult", "available_engines", "get_backend", "is_installed"]
