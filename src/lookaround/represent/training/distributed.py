"""Distributed set-up: one process, or one rank of a torchrun group (gloo on CPU, nccl on
GPU), and the two collective operations training needs."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import torch
import torch.distributed as dist

from lookaround.represent.config import TrainConfig


@dataclass(frozen=True)
class Process:
    """This process's place in training.

    Attributes:
        rank: 0 .. world - 1; rank 0 validates, writes and shows progress.
        world: number of training processes.
        device: where this process's copy of the network lives.
    """

    rank: int = 0
    world: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def leads(self) -> bool:
        """Whether this is rank 0."""
        return self.rank == 0


def device(config: TrainConfig, local_rank: int) -> torch.device:
    """``cuda:<local_rank>`` for ``config.device`` "cuda" (or "auto" with a GPU), else CPU."""
    if config.device == "cuda" or (config.device == "auto" and torch.cuda.is_available()):
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


@contextmanager
def process_group(config: TrainConfig) -> Iterator[Process]:
    """This process: a rank of the group already initialised, of torchrun's group
    (``WORLD_SIZE`` > 1; joined here and destroyed on exit), or the only one."""
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    if dist.is_available() and dist.is_initialized():
        yield Process(dist.get_rank(), dist.get_world_size(), device(config, local_rank))
    elif int(os.environ.get("WORLD_SIZE", 1)) > 1:
        here = device(config, local_rank)
        dist.init_process_group("nccl" if here.type == "cuda" else "gloo")
        try:
            yield Process(dist.get_rank(), dist.get_world_size(), here)
        finally:
            dist.destroy_process_group()
    else:
        yield Process(0, 1, device(config, 0))


def mean_over_ranks(values: list[float], process: Process) -> list[float]:
    """The element-wise mean of ``values`` over all ranks (``values`` itself alone)."""
    if process.world == 1:
        return values
    t = torch.tensor(values, dtype=torch.float64, device=process.device)
    dist.all_reduce(t)
    return (t / process.world).tolist()


def barrier(process: Process) -> None:
    """Wait for every rank (nothing to wait for alone)."""
    if process.world > 1:
        dist.barrier()
