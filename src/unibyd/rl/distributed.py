"""Data-parallel training: one process per GPU (or CPU group), each with its own env set, started by
`torchrun`; gradients all-reduced, one writer of logs and checkpoints.

`Collective` is what the trainer and `ppo_update` call at the points where processes must agree:
gradients (averaged), the advantage statistics of each minibatch, the KL that adapts the learning
rate, whether a minibatch is skipped (a non-finite loss on any rank skips it on all), the running
observation and return statistics (merged exactly, Chan et al.), the curriculum's episode outcomes,
the mean reward the early stop reads, and the stop decision. With equal per-rank batches, N
updates of a data-parallel run equal N updates of one process on the concatenated batch with each
minibatch the union of the ranks' minibatches (`ppo_update(..., shards=world)`;
`tests/rl/test_distributed.py` checks it with two gloo processes).

`Local()` is the single-process stand-in (every call the identity).
"""

from __future__ import annotations

import os

import torch
from torch import Tensor, nn


class Local:
    """One process: nothing to agree on."""

    rank, world = 0, 1

    @property
    def is_writer(self) -> bool:
        return self.rank == 0

    def mean(self, x: Tensor) -> Tensor:
        return x

    def sum(self, x: Tensor) -> Tensor:
        return x

    def any(self, flag: bool) -> bool:
        return flag

    def gather(self, x: Tensor) -> Tensor:
        """(world * K, ...) from each rank's (K, ...), rank order."""
        return x

    def grads(self, model: nn.Module) -> None:
        """Average the gradients of `model` across ranks."""

    def close(self) -> None:
        """Leave the process group (every rank together)."""


class Collective(Local):
    """The default `torch.distributed` process group (gloo: see `from_environment`)."""

    def __init__(self) -> None:
        import torch.distributed as dist

        self.dist = dist
        self.rank, self.world = dist.get_rank(), dist.get_world_size()

    def sum(self, x: Tensor) -> Tensor:
        y = x.detach().clone().double()
        self.dist.all_reduce(y)
        return y.to(x.dtype)

    def mean(self, x: Tensor) -> Tensor:
        return self.sum(x) / self.world

    def any(self, flag: bool) -> bool:
        return bool(self.sum(torch.tensor([1.0 if flag else 0.0])) > 0)

    def gather(self, x: Tensor) -> Tensor:
        sizes = [torch.zeros(1, dtype=torch.long) for _ in range(self.world)]
        self.dist.all_gather(sizes, torch.tensor([x.shape[0]]))
        width = int(max(s.item() for s in sizes))
        padded = torch.zeros((width, *x.shape[1:]), dtype=x.dtype)
        padded[: x.shape[0]] = x
        parts = [torch.zeros_like(padded) for _ in range(self.world)]
        self.dist.all_gather(parts, padded)
        return torch.cat([p[: int(s.item())] for p, s in zip(parts, sizes, strict=True)])

    def grads(self, model: nn.Module) -> None:
        params = [p for p in model.parameters() if p.grad is not None]
        if not params:
            return
        flat = torch.cat([p.grad.reshape(-1) for p in params])  # type: ignore[union-attr]
        self.dist.all_reduce(flat)
        flat /= self.world
        start = 0
        for p in params:
            n = p.numel()
            p.grad.copy_(flat[start : start + n].view_as(p))  # type: ignore[union-attr]
            start += n

    def close(self) -> None:
        # all ranks finish their last collective before any tears the group down: a rank leaving
        # early takes the TCP store with it and gloo aborts the others ("terminate called ...")
        if self.dist.is_initialized():
            self.dist.barrier()
            self.dist.destroy_process_group()

    def broadcast(self, model: nn.Module) -> None:
        """Rank 0's parameters and buffers on every rank."""
        for t in [*model.parameters(), *model.buffers()]:
            self.dist.broadcast(t.data, 0)


def from_environment() -> Local:
    """`Collective` when started by `torchrun` with more than one process, else `Local`.

    The process group is gloo, also on GPUs: what the processes exchange (gradients, statistics,
    outcomes) lives on the CPU, where the policy and the task code run; the Warp backend hands the
    task tensors to the host each control step (`sim.warp`). NCCL takes only CUDA tensors, so it
    would refuse them. With CUDA, each process takes GPU `LOCAL_RANK` modulo the GPUs present (torch's
    and Warp's default device), so more processes than GPUs share them."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Local()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("gloo")
    if torch.cuda.is_available():
        gpu = int(os.environ.get("LOCAL_RANK", "0")) % torch.cuda.device_count()
        torch.cuda.set_device(gpu)
        try:  # the warp backend's default device: this process's GPU
            import warp

            warp.set_device(f"cuda:{gpu}")
        except ImportError:
            pass
    return Collective()
