"""The two completer networks: small fully convolutional U-Nets (torch).

Each level is two 3x3 convolutions with GroupNorm and SiLU; 2x2 average pooling down, bilinear upsampling and a
skip concatenation up. With widths (16, 32, 64, 128) a network has about 0.49 M parameters (1.1 M with (24, 48, 96, 192)). Channel layouts:
:data:`gceval.completers.learned.IMAGE_INPUTS` / ``DEPTH_INPUTS`` and their outputs.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, cast

from ..completers.learned import DEPTH_INPUTS, DEPTH_OUTPUTS, IMAGE_INPUTS, IMAGE_OUTPUTS
from . import require_torch

if TYPE_CHECKING:
    import torch
    import torch.nn.functional as F
    from torch import nn
else:
    torch = require_torch()
    nn = torch.nn
    F = torch.nn.functional


def _block(cin: int, cout: int) -> nn.Sequential:
    g = lambda c: nn.GroupNorm(max(1, c // 8), c)
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), g(cout), nn.SiLU(),
                         nn.Conv2d(cout, cout, 3, padding=1), g(cout), nn.SiLU())


class UNet(nn.Module):
    """(N, in_channels, S, S) -> (N, out_channels, S, S); S divisible by 2^(len(widths)-1)."""

    def __init__(self, in_channels: int, out_channels: int, widths=(24, 48, 96, 192)):
        super().__init__()
        widths = list(widths)
        self.down = nn.ModuleList()
        c = in_channels
        for w in widths:
            self.down.append(_block(c, w))
            c = w
        self.up = nn.ModuleList()
        for w in reversed(widths[:-1]):
            self.up.append(_block(c + w, w))
            c = w
        self.head = nn.Conv2d(c, out_channels, 1)
        nn.init.zeros_(self.head.weight)  # the residual starts at zero: an untrained network is the classical base
        nn.init.zeros_(cast(torch.Tensor, self.head.bias))  # a Conv2d made with its bias

    def forward(self, x):
        skips = []
        for i, blk in enumerate(self.down):
            x = blk(x if i == 0 else F.avg_pool2d(x, 2))
            skips.append(x)
        skips.pop()
        for blk in self.up:
            s = skips.pop()
            x = F.interpolate(x, size=s.shape[-2:], mode="bilinear", align_corners=False)
            x = blk(torch.cat([x, s], dim=1))
        return self.head(x)


class ImageNet(nn.Module):
    """f_img: the 23 input channels of :data:`~gceval.completers.learned.IMAGE_INPUTS` -> the residual (4 channels:
    RGB, silhouette logit) that :func:`~gceval.completers.learned.compose_image` adds to the classical base."""

    def __init__(self, widths=(24, 48, 96, 192)):
        super().__init__()
        self.unet = UNet(len(IMAGE_INPUTS), len(IMAGE_OUTPUTS), widths)

    def forward(self, x):
        return self.unet(x)


class DepthNet(nn.Module):
    """f_depth: the 8 input channels of :data:`~gceval.completers.learned.DEPTH_INPUTS` -> the depth-offset
    residual (normalised units) that :func:`~gceval.completers.learned.compose_depth` adds to the base."""

    def __init__(self, widths=(24, 48, 96, 192)):
        super().__init__()
        self.unet = UNet(len(DEPTH_INPUTS), len(DEPTH_OUTPUTS), widths)

    def forward(self, x):
        return self.unet(x)


def parameter_count(model) -> int:
    return int(sum(p.numel() for p in model.parameters()))
