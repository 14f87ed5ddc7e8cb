"""Encoder for MiniGrid's egocentric view.

Input `image`: uint8 (B, V, V, 3) indexed [x, y, channel] as MiniGrid encodes it (channel 0
object type, 1 colour, 2 state). Each channel is one-hot encoded (11 + 6 + 3 = 20 planes) and
passed through the small CNN of the MiniGrid baselines (rl-starter-files): three 2x2
convolutions with a max-pool, 64 features for the default 7x7 view.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

NUM_OBJECTS, NUM_COLORS, NUM_STATES = 11, 6, 3


class GridEncoder(nn.Module):
    """One-hot + CNN encoder of MiniGrid's (B, V, V, 3) view; output (B, feature_dim)."""

    def __init__(self, view_size: int = 7) -> None:
        super().__init__()
        planes = NUM_OBJECTS + NUM_COLORS + NUM_STATES
        self.cnn = nn.Sequential(
            nn.Conv2d(planes, 16, 2),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 2),
            nn.ReLU(),
            nn.Conv2d(32, 64, 2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            self.feature_dim = int(self.cnn(torch.zeros(1, planes, view_size, view_size)).shape[1])

    def prepare(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """`planes`: the one-hot (B, V, V, 20) float planes, computed once per observation
        (rollouts store them); a prepared batch is returned as is."""
        if "planes" in obs:
            return obs
        image = obs["image"].long()
        planes = torch.cat(
            [
                F.one_hot(image[..., 0].clamp(0, NUM_OBJECTS - 1), NUM_OBJECTS),
                F.one_hot(image[..., 1].clamp(0, NUM_COLORS - 1), NUM_COLORS),
                F.one_hot(image[..., 2].clamp(0, NUM_STATES - 1), NUM_STATES),
            ],
            dim=-1,
        )
        return {"planes": planes.float()}

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Raw `image` or `prepare`'s `planes` -> (B, feature_dim)."""
        # the CNN sees the planes permuted (channels-last strides), as it always has: a
        # contiguous copy takes another convolution path, equal only to float rounding
        return self.cnn(self.prepare(obs)["planes"].permute(0, 3, 1, 2))
