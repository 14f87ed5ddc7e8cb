"""Multi-process (DD-PPO) training on `torch.distributed`: gradient averaging, global statistics,
and the preemption of stragglers (Wijmans et al. 2020).

Processes are launched by `torchrun --nproc_per_node K` (which sets RANK, WORLD_SIZE, MASTER_ADDR
and MASTER_PORT); `Distributed.from_env(device)` joins the group (gloo for a CPU learner, nccl for
one on CUDA: the device of `--device`, each process on its LOCAL_RANK's GPU) or, with
no such variables, returns a one-process group whose operations are no-ops, so the same command
runs with K = 1. Each process collects its own rollouts; after every backward pass gradients are
all-reduced and averaged, so all processes apply identical updates and keep identical weights.

Preemption: a rollout step is cheap for some processes and expensive for others (an episode
reset builds a house). Each process counts, in the group's key-value store, that it finished its
rollout; one that has collected at least `min_fraction` of its steps stops early once
`sync_fraction` of the processes are done (DD-PPO: 0.6, 0.25), instead of keeping the others
waiting at the all-reduce.
"""

from __future__ import annotations

import datetime
import os
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import distributed as dist
from torch import nn


@dataclass
class Distributed:
    """A process group (or the trivial one); see the module docstring."""

    rank: int = 0
    world_size: int = 1
    store: Any = None
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))
    """where the learner's tensors are (nccl's collectives take CUDA tensors only)"""

    @classmethod
    def from_env(
        cls,
        device: torch.device | str = "cpu",
        backend: str | None = None,
        timeout_s: float = 600.0,
    ) -> Distributed:
        """Join the group described by torchrun's variables, or the one-process group; the
        backend follows `device`: nccl for CUDA, gloo for the CPU."""
        device = torch.device(device)
        if "RANK" not in os.environ or int(os.environ.get("WORLD_SIZE", "1")) <= 1:
            return cls(device=device)
        if not dist.is_initialized():
            if device.type == "cuda":
                local = int(os.environ.get("LOCAL_WORLD_SIZE", os.environ["WORLD_SIZE"]))
                if local > torch.cuda.device_count():
                    raise ValueError(
                        f"--device cuda: {local} processes on this node but "
                        f"{torch.cuda.device_count()} GPU(s); nccl needs one GPU per process "
                        "(fewer --nproc_per_node, or --device cpu)"
                    )
                torch.cuda.set_device(device)
            dist.init_process_group(
                backend or ("nccl" if device.type == "cuda" else "gloo"),
                timeout=datetime.timedelta(seconds=timeout_s),
            )
        store = dist.distributed_c10d._get_default_store()
        return cls(dist.get_rank(), dist.get_world_size(), store, device)

    @property
    def active(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def broadcast_module(self, module: nn.Module) -> None:
        """Give every process rank 0's parameters and buffers."""
        if not self.active:
            return
        for tensor in list(module.parameters()) + list(module.buffers()):
            dist.broadcast(tensor.data, src=0)

    def average_gradients(self, module: nn.Module) -> None:
        """All-reduce and average the gradients (one flat buffer: one call per backward)."""
        if not self.active:
            return
        params = [p for p in module.parameters() if p.requires_grad]
        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in params]
        flat = torch.cat([g.reshape(-1) for g in grads])
        dist.all_reduce(flat)
        flat /= self.world_size
        offset = 0
        for p, g in zip(params, grads, strict=True):
            n = g.numel()
            p.grad = flat[offset : offset + n].view_as(g).clone()
            offset += n

    def mean_std(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and (unbiased) standard deviation of `x` over all processes' elements."""
        if not self.active:
            return x.mean(), x.std()
        count = torch.tensor(float(x.numel()), device=x.device)
        moments = torch.stack([x.sum(), (x * x).sum(), count]).double()
        dist.all_reduce(moments)
        total, squares, n = moments.unbind()
        mean = total / n
        var = (squares - n * mean * mean) / (n - 1).clamp_min(1.0)
        return mean.to(x.dtype), var.clamp_min(0.0).sqrt().to(x.dtype)

    def sum_floats(self, values: list[float]) -> list[float]:
        """Element-wise sum over processes (episode counts, steps...)."""
        if not self.active:
            return list(values)
        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return t.tolist()

    def barrier(self) -> None:
        if self.active:
            dist.barrier()

    # -------------------------------------------------------------- preemption of stragglers

    def mark_rollout_done(self, update: int) -> None:
        if self.active:
            self.store.add(f"rollout_done_{update}", 1)

    def should_preempt(
        self, update: int, step: int, num_steps: int, sync_fraction: float, min_fraction: float
    ) -> bool:
        """True when this process may stop collecting: enough of its own steps, and enough
        processes already finished this update's rollout."""
        if not self.active or sync_fraction >= 1.0 or step < max(1.0, min_fraction * num_steps):
            return False
        done = int(self.store.add(f"rollout_done_{update}", 0))
        return done >= sync_fraction * self.world_size

    def close(self) -> None:
        if self.active and dist.is_initialized():
            dist.destroy_process_group()
