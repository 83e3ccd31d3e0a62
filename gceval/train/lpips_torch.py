"""LPIPS v0.1 (AlexNet) in torch, for the perceptual training loss: the toolkit's own weights (loaded by
:func:`gceval.metrics.lpips.load_weights`, the same arrays the numpy metric uses) in the same architecture, frozen.
A test checks it equals :class:`gceval.metrics.lpips.LPIPS` on a real image pair."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import require_torch

if TYPE_CHECKING:
    import torch
    import torch.nn.functional as F
    from torch import nn
else:
    torch = require_torch()
    nn = torch.nn
    F = torch.nn.functional


class TorchLPIPS(nn.Module):
    """``TorchLPIPS()(a, b)`` with (N,3,H,W) images in [0, 1] -> (N,) LPIPS (the spatial average per layer, summed)."""

    def __init__(self):
        super().__init__()
        from gceval.metrics.lpips import _ALEX_LAYERS, SCALE, SHIFT, load_weights

        w = load_weights()
        self.convs = nn.ModuleList()
        self.layout = []
        for (k, b), (_, stride, pad, pool) in zip(w["convs"], _ALEX_LAYERS):
            conv = nn.Conv2d(k.shape[2], k.shape[3], k.shape[0], stride=stride, padding=pad)
            conv.weight.data = torch.from_numpy(np.ascontiguousarray(k.transpose(3, 2, 0, 1)))  # HWIO -> OIHW
            conv.bias.data = torch.from_numpy(b.copy())
            self.convs.append(conv)
            self.layout.append(pool)
        self.lin = [torch.from_numpy(l.copy()).view(1, -1, 1, 1) for l in w["lins"]]
        self.register_buffer("shift", torch.from_numpy(SHIFT.copy()).view(1, 3, 1, 1))
        self.register_buffer("scale", torch.from_numpy(SCALE.copy()).view(1, 3, 1, 1))
        for p in self.parameters():
            p.requires_grad_(False)

    def _features(self, x):
        x = ((2.0 * x - 1.0) - self.shift) / self.scale
        out = []
        for conv, pool in zip(self.convs, self.layout):
            if pool:
                x = F.max_pool2d(x, 3, 2)
            x = F.relu(conv(x))
            out.append(x)
        return out

    def forward(self, a, b):
        n = a.shape[0]
        fa, fb = self._features(a), self._features(b)
        total = 0.0
        for x, y, lin in zip(fa, fb, self.lin):
            x = x / (torch.sqrt((x * x).sum(1, keepdim=True)) + 1e-10)
            y = y / (torch.sqrt((y * y).sum(1, keepdim=True)) + 1e-10)
            total = total + ((x - y) ** 2 * lin.to(x.device)).sum(1).mean(dim=(1, 2))
        return total.view(n)
