"""Running observation normalisation that leaves the fixed-scale parts alone (`ObsLayout.norm_mask`).

`(x - mean) / sqrt(var + eps)`, clipped to `+-clip`, on the masked columns; the others (hand-slot
presence, `v_morph`, fingertip masks, phase) pass through unchanged, so a constant descriptor is
not divided by a zero variance and a mixed-hand batch keeps each env's own descriptor.
Statistics merge batches exactly (Chan et al.'s parallel variance).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class ObsNormaliser(nn.Module):
    """Running mean / variance of observations (N, O) on the columns `mask` (O,) bool."""

    mask: Tensor
    mean: Tensor
    var: Tensor
    count: Tensor

    def __init__(self, mask: Tensor, eps: float = 1e-8, clip: float = 10.0) -> None:
        super().__init__()
        size = mask.shape[0]
        self.register_buffer("mask", mask.clone().bool())
        self.register_buffer("mean", torch.zeros(size, dtype=torch.float64))
        self.register_buffer("var", torch.ones(size, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.eps, self.clip = eps, clip

    @torch.no_grad()
    def update(self, x: Tensor) -> None:
        """Merge the statistics of a batch (N, O)."""
        x = x.detach().to(torch.float64)
        n = x.shape[0]
        if n == 0:
            return
        mean, var = x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: Tensor) -> Tensor:
        y = ((x - self.mean.to(x.dtype)) / torch.sqrt(self.var.to(x.dtype) + self.eps)).clamp(-self.clip, self.clip)
        return torch.where(self.mask, y, x)
