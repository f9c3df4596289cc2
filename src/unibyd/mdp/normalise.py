"""Running observation normalisation that leaves the fixed-scale parts alone (`ObsLayout.norm_mask`).

`(x - mean) / sqrt(var + eps)`, clipped to `+-clip`, on the masked columns; the others (hand-slot
presence, `v_morph`, fingertip masks, phase) pass through unchanged, so a constant descriptor is
not divided by a zero variance and a mixed-hand batch keeps each env's own descriptor.
Statistics merge batches exactly (Chan et al.'s parallel variance).
"""

from __future__ import annotations

from typing import Any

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
    def update(self, x: Tensor, comm: Any = None) -> None:
        """Merge the statistics of a batch (N, O); with `comm` (`rl.distributed`), every process's
        batch, in rank order (the same statistics on every rank)."""
        x = x.detach().to(torch.float64)
        n = x.shape[0]
        parts = [(n, x.mean(0), x.var(0, unbiased=False))] if n else []
        if comm is not None and comm.world > 1:
            size = x.shape[1]
            mine = torch.zeros((1, 1 + 2 * size), dtype=torch.float64)
            if n:
                mine[0] = torch.cat([torch.tensor([float(n)], dtype=torch.float64), parts[0][1], parts[0][2]])
            rows = comm.gather(mine)
            parts = [(int(r[0]), r[1 : 1 + size], r[1 + size :]) for r in rows if r[0] > 0]
        for k, mean, var in parts:
            self._merge(k, mean, var)

    def _merge(self, n: int, mean: Tensor, var: Tensor) -> None:
        """Chan et al.'s merge of a batch of `n` with `mean`, `var` (population) into the running statistics."""
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: Tensor) -> Tensor:
        y = ((x - self.mean.to(x.dtype)) / torch.sqrt(self.var.to(x.dtype) + self.eps)).clamp(-self.clip, self.clip)
        return torch.where(self.mask, y, x)
