"""The ObjectNav exploration policy (PIRLNav design, paper section "Exploration Module").

Observations (DESIGN section 2), batched (B, ...): `rgb` uint8 (B, H, W, 3), optional `depth`
float32 (B, H, W, 1) metres, `objectgoal` int64 (B, 1), `gps` float32 (B, 2) metres, `compass`
float32 (B, 1) radians. The encoder resizes the image to the preset's resolution, runs a
GroupNorm ResNet, and concatenates a linear projection of its features with embeddings of the
goal category, GPS and compass (as cos/sin); the previous action is embedded by
`RecurrentActorCritic`. Presets:

- `paper`: ResNet-50 at half width, 256x256 RGB, GRU 2 x 2048 (the paper's size; for GPUs).
- `cpu`: ResNet-9 at base width 16, 64x64 RGB-D (the 128x128 camera area-averaged 2x), GRU
  1 x 256, small enough to train on 2 CPU cores: a training step costs several times less than
  at 128x128 and the demonstrations fit in memory (measured: results/objectnav/il/README.md).
  Depth is added because at this resolution it is the cheapest cue for free space (the paper's
  agent sees RGB only); the exploit module and the segmenter keep the camera's full resolution.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn
from torch.nn import functional as F

from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.resnet import ResNetEncoder
from xgx.task.spec import NUM_CATEGORIES
from xgx.utils.options import check_choice

NUM_ACTIONS = 6


@dataclass
class PolicyConfig:
    """Architecture of the ObjectNav explorer."""

    arch: str = "resnet9"
    """ResNet variant: resnet9, resnet18, resnet50"""
    base_planes: int = 16
    """width of the first ResNet stage"""
    image_hw: tuple[int, int] = (64, 64)
    """resolution the encoder sees (inputs are resized)"""
    use_depth: bool = True
    """add metric depth as a fourth input channel"""
    max_depth_m: float = 10.0
    """depth is divided by this"""
    visual_features: int = 512
    """width of the projected visual features"""
    compressed_features: int = 512
    """size of the ResNet's compressed output (channels x h x w)"""
    embed_dim: int = 32
    """width of the goal, GPS, compass and previous-action embeddings"""
    hidden_size: int = 256
    """GRU width"""
    num_layers: int = 1
    """GRU layers"""


def paper_preset() -> PolicyConfig:
    return PolicyConfig(
        arch="resnet50",
        base_planes=32,
        image_hw=(256, 256),
        use_depth=False,
        compressed_features=2048,
        hidden_size=2048,
        num_layers=2,
    )


def cpu_preset() -> PolicyConfig:
    return PolicyConfig()


PolicyPreset = Literal["paper", "cpu"]
"""Names of the policy presets (a config field of this type gets its choices checked by tyro)."""
PRESETS: dict[str, Callable[[], PolicyConfig]] = {"paper": paper_preset, "cpu": cpu_preset}
"""the preset of each `PolicyPreset` name (a test keeps the two in step)"""


def policy_preset(name: str) -> PolicyConfig:
    """The config of preset `name`; ValueError naming the presets for any other name."""
    check_choice("policy preset", name, PolicyPreset)
    return PRESETS[name]()


class ObjectNavEncoder(nn.Module):
    """Dict of observations -> (B, feature_dim) features."""

    def __init__(self, cfg: PolicyConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.visual = ResNetEncoder(
            4 if cfg.use_depth else 3,
            cfg.image_hw,
            cfg.arch,
            cfg.base_planes,
            target_features=cfg.compressed_features,
        )
        visual_in = math.prod(self.visual.output_shape)
        self.visual_fc = nn.Sequential(
            nn.Flatten(), nn.Linear(visual_in, cfg.visual_features), nn.ReLU()
        )
        self.goal_embed = nn.Embedding(NUM_CATEGORIES, cfg.embed_dim)
        self.gps_fc = nn.Linear(2, cfg.embed_dim)
        self.compass_fc = nn.Linear(2, cfg.embed_dim)
        self.feature_dim = cfg.visual_features + 3 * cfg.embed_dim

    def image(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, C, h, w) float input of the ResNet: RGB in [0, 1] (+ depth / max_depth)."""
        # .contiguous(): backward through a conv on a permuted (channels-last) input corrupts the
        # heap with torch 2.13 on CPU (seen by the segmenter's training)
        x = obs["rgb"].permute(0, 3, 1, 2).contiguous().float() / 255.0
        if self.cfg.use_depth:
            d = obs["depth"].permute(0, 3, 1, 2).contiguous().float() / self.cfg.max_depth_m
            x = torch.cat([x, d], dim=1)
        return area_resize(x, self.cfg.image_hw)

    def prepare(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """What the encoder computes from the sensors before its weights, once per observation
        (rollouts store it, `RecurrentActorCritic.prepare`): `image` (B, C, h, w) float (see
        `image`) and the goal, GPS and compass as they are. A prepared batch (it has `image`)
        is returned as is."""
        if "image" in obs:
            return obs
        return {"image": self.image(obs), **{k: obs[k] for k in ("objectgoal", "gps", "compass")}}

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Raw observations or `prepare`'s output -> (B, feature_dim)."""
        obs = self.prepare(obs)
        visual = self.visual_fc(self.visual(obs["image"]))
        goal = self.goal_embed(obs["objectgoal"].long().reshape(-1))
        gps = self.gps_fc(obs["gps"].float())
        heading = obs["compass"].float().reshape(-1, 1)
        compass = self.compass_fc(torch.cat([heading.cos(), heading.sin()], dim=-1))
        return torch.cat([visual, goal, gps, compass], dim=-1)


def area_resize(x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
    """`F.interpolate(x, hw, mode="area")` of a (B, C, H, W) batch. By a power-of-two factor k
    (the cpu preset: 128 -> 64) it is computed as the sum of the k x k strided views in the
    window's order divided by k^2 (exact): the same bits (a test checks them) at a quarter to a
    half of the time."""
    h, w = x.shape[-2:]
    if (h, w) == tuple(hw):
        return x
    k = h // hw[0]
    if h == k * hw[0] and w == k * hw[1] and k & (k - 1) == 0:
        total = x[..., 0::k, 0::k]
        for i in range(k):
            for j in range(k):
                if i or j:
                    total = total + x[..., i::k, j::k]
        return total / (k * k)
    return F.interpolate(x, size=hw, mode="area")


def build_objectnav_policy(cfg: PolicyConfig) -> RecurrentActorCritic:
    """The explorer: ObjectNav encoder -> GRU (with previous-action embedding) -> heads."""
    encoder = ObjectNavEncoder(cfg)
    return RecurrentActorCritic(
        encoder,
        encoder.feature_dim,
        NUM_ACTIONS,
        hidden_size=cfg.hidden_size,
        num_layers=cfg.num_layers,
        prev_action_dim=cfg.embed_dim,
    )
