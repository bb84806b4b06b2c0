"""A learned grasp classifier (PointNetGPD) next to physics, and a plug-in point for other classifiers.

The point clouds, the gripper frame, the crop and the labels are numpy (`camera`, `frame`, `labels`,
`sampling`, `data`); only the network (`model`, `train`) needs PyTorch, imported lazily so that everything
else in the toolkit, and a user's own classifier, works without it (`pip install -e ".[dnn]"` adds it).
The public entry point is `advgrasp_xsim.dnn.api.score_grasps`.
"""

from __future__ import annotations

from types import ModuleType

from advgrasp_xsim.errors import UserError

INSTALL_HINT = 'pip install -e ".[dnn]"'


def require_torch() -> ModuleType:
    """The torch module, or a one-line UserError saying how to install it."""
    try:
        import torch
    except ImportError:
        raise UserError(f"this needs PyTorch, which is not installed: {INSTALL_HINT}") from None
    return torch
