"""GroupNorm ResNets for the ObjectNav explorer, written here (no torchvision).

The PIRLNav / habitat-baselines visual encoder: a ResNet whose BatchNorm is replaced by
GroupNorm (batch statistics are meaningless across recurrent, correlated RL batches), with a
configurable base width (`base_planes=32` is "half width" ResNet-50, the paper's preset) and a
final 3x3 compression convolution to about `2048` features. Input (B, C, H, W) float in [0, 1]
(RGB) plus optional metric depth channels; output (B, C', h, w).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F


class MaxPool2d(nn.MaxPool2d):
    """`nn.MaxPool2d` with the same outputs and gradients (ties included: a test checks the
    bits), about twice as fast on CPU: the maxima are found by torch's channels-last kernel
    (vectorised over channels) without gradient, and gathered from the input, so that autograd
    only sees a gather from the contiguous input (no channels-last tensor reaches a conv's
    backward: see `xgx.policy.objectnav_net`)."""

    def forward(self, x: Tensor) -> Tensor:
        if not x.is_cpu or x.dim() != 4:
            return super().forward(x)
        with torch.no_grad():
            _, idx = F.max_pool2d(
                x.contiguous(memory_format=torch.channels_last),
                self.kernel_size,
                self.stride,
                self.padding,
                self.dilation,
                self.ceil_mode,
                return_indices=True,
            )
        n, c, h, w = idx.shape
        return x.flatten(2).gather(2, idx.contiguous().flatten(2)).view(n, c, h, w)


def _norm(channels: int, groups: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(groups, channels), channels)


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, inplanes: int, planes: int, groups: int, stride: int = 1) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False),
            _norm(planes, groups),
            nn.ReLU(inplace=True),
            nn.Conv2d(planes, planes, 3, 1, 1, bias=False),
            _norm(planes, groups),
        )
        self.skip = _downsample(inplanes, planes * self.expansion, stride, groups)

    def forward(self, x: Tensor) -> Tensor:
        return (self.body(x) + self.skip(x)).relu()


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, inplanes: int, planes: int, groups: int, stride: int = 1) -> None:
        super().__init__()
        out = planes * self.expansion
        self.body = nn.Sequential(
            nn.Conv2d(inplanes, planes, 1, bias=False),
            _norm(planes, groups),
            nn.ReLU(inplace=True),
            nn.Conv2d(planes, planes, 3, stride, 1, bias=False),
            _norm(planes, groups),
            nn.ReLU(inplace=True),
            nn.Conv2d(planes, out, 1, bias=False),
            _norm(out, groups),
        )
        self.skip = _downsample(inplanes, out, stride, groups)

    def forward(self, x: Tensor) -> Tensor:
        return (self.body(x) + self.skip(x)).relu()


def _downsample(inplanes: int, outplanes: int, stride: int, groups: int) -> nn.Module:
    if stride == 1 and inplanes == outplanes:
        return nn.Identity()
    return nn.Sequential(
        nn.Conv2d(inplanes, outplanes, 1, stride, bias=False), _norm(outplanes, groups)
    )


BLOCKS: dict[str, tuple[type[BasicBlock] | type[Bottleneck], tuple[int, ...]]] = {
    "resnet9": (BasicBlock, (1, 1, 1, 1)),
    "resnet18": (BasicBlock, (2, 2, 2, 2)),
    "resnet50": (Bottleneck, (3, 4, 6, 3)),
}


class ResNetEncoder(nn.Module):
    """ResNet trunk + compression to about `target_features` outputs.

    Args:
        in_channels: 3 for RGB, 4 for RGB-D.
        image_hw: input (height, width), to size the compression layer.
        arch: one of `BLOCKS`.
        base_planes: width of the first stage (64 = standard, 32 = half width).
        groups: GroupNorm groups.
        target_features: compressed feature count (channels x h x w ~ this).
    """

    def __init__(
        self,
        in_channels: int,
        image_hw: tuple[int, int],
        arch: str = "resnet50",
        base_planes: int = 32,
        groups: int = 16,
        target_features: int = 2048,
    ) -> None:
        super().__init__()
        block, layers = BLOCKS[arch]
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, base_planes, 7, 2, 3, bias=False),
            _norm(base_planes, groups),
            nn.ReLU(inplace=True),
            MaxPool2d(3, 2, 1),
        )
        stages: list[nn.Module] = []
        inplanes = base_planes
        for i, n in enumerate(layers):
            planes = base_planes * 2**i
            for j in range(n):
                stages.append(
                    block(inplanes, planes, groups, stride=2 if (i > 0 and j == 0) else 1)
                )
                inplanes = planes * block.expansion
        self.stages = nn.Sequential(*stages)
        h, w = image_hw
        for _ in range(5):  # stem /4, three strided stages /8 more
            h, w = (h + 1) // 2, (w + 1) // 2
        compressed = max(1, round(target_features / (h * w)))
        self.compress = nn.Sequential(
            nn.Conv2d(inplanes, compressed, 3, padding=1, bias=False),
            _norm(compressed, 1),
            nn.ReLU(inplace=True),
        )
        self.output_shape = (compressed, h, w)

    def forward(self, x: Tensor) -> Tensor:
        return self.compress(self.stages(self.stem(x)))
