"""The PointNetGPD network (Liang et al., ICRA 2019) in PyTorch: a PointNet classifier of the closing region.

Input: (B, N, 3) points in the gripper frame, metres (N = 750 in the paper and here), divided by the half
stroke (42.5 mm) so the coordinates are of order one. A shared per-point MLP 3 -> 64 -> 128 -> 1024 (1 x 1
convolutions with batch norm, ReLU between), a max pool over the points (order invariance), and a fully
connected head 1024 -> 512 -> 256 -> 2 (batch norm, ReLU, dropout 0.3 before the second batch norm, as in
PointNet's classifier). Output: two logits (class 1 = good grasp); P(good) divides them by the fitted
temperature (a buffer, 1 until `train` calibrates it). No input transform net: PointNetGPD's
points are already in the gripper frame. About 0.8 M parameters (3.2 MB of float32 weights). CPU only.

Imports torch at module level: import this module only through `advgrasp_xsim.dnn.require_torch()` users.
"""

from __future__ import annotations

import torch
from torch import nn

from advgrasp_xsim.dnn.frame import CLOSING_HALF_EXTENTS_M

INPUT_SCALE_M = float(CLOSING_HALF_EXTENTS_M[1])
N_CLASSES = 2


class PointNetGPD(nn.Module):
    """Shared per-point MLP, max pooling, FC head; logits (B, 2)."""

    def __init__(self, n_classes: int = N_CLASSES, dropout: float = 0.3):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv1d(3, 64, 1), nn.BatchNorm1d(64), nn.ReLU(),
            nn.Conv1d(64, 128, 1), nn.BatchNorm1d(128), nn.ReLU(),
            nn.Conv1d(128, 1024, 1), nn.BatchNorm1d(1024),
        )
        self.fc1 = nn.Sequential(nn.Linear(1024, 512), nn.BatchNorm1d(512), nn.ReLU())
        self.fc2 = nn.Sequential(nn.Linear(512, 256), nn.Dropout(dropout), nn.BatchNorm1d(256), nn.ReLU())
        self.fc3 = nn.Linear(256, n_classes)
        # Temperature scaling (fitted after training on validation objects): P = softmax(logits / T).
        self.register_buffer("temperature", torch.ones(()))

    def global_feature(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) metres -> (B, 1024): the per-point features max-pooled over the points."""
        x = (points / INPUT_SCALE_M).transpose(1, 2)
        return self.features(x).max(dim=2).values

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.fc3(self.fc2(self.fc1(self.global_feature(points))))


def good_probability(model: PointNetGPD, clouds: torch.Tensor) -> torch.Tensor:
    """Calibrated P(good) per cloud (B,): softmax of the logits over the stored temperature; eval mode."""
    model.eval()
    with torch.no_grad():
        return torch.softmax(model(clouds) / model.temperature, dim=1)[:, 1]
