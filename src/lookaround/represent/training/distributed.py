"""Distributed set-up: one process, or one rank of a torchrun group (gloo on CPU, nccl on
GPU), and the collective operations training needs."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import torch
import torch.distributed as dist

from lookaround.core.errors import InputError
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
    (``WORLD_SIZE`` > 1; joined here and destroyed on exit, so a caller that trains several
    networks opens it once around them all), or the only one. Joining torchrun's group on
    CPU gives each process ``cpu_count / LOCAL_WORLD_SIZE`` threads."""
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    if dist.is_available() and dist.is_initialized():
        yield Process(dist.get_rank(), dist.get_world_size(), device(config, local_rank))
    elif int(os.environ.get("WORLD_SIZE", 1)) > 1:
        here = device(config, local_rank)
        if here.type == "cpu":
            local_world = int(os.environ.get("LOCAL_WORLD_SIZE", 1))
            torch.set_num_threads(max(1, (os.cpu_count() or 1) // local_world))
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


def first_on_rank_0(process: Process, action: Callable[[], object]) -> None:
    """Run ``action`` on rank 0 alone while the other ranks wait for it (e.g. claiming the
    output folder). An :class:`InputError` it raises is raised on every rank, so that no
    rank waits for ever on one that stopped."""
    error = ""
    if process.leads:
        try:
            action()
        except InputError as problem:
            error = str(problem)
    if process.world > 1:
        message = [error]
        dist.broadcast_object_list(message, src=0)
        error = message[0]
    if error:
        raise InputError(error)


def is_rank_0() -> bool:
    """Whether this process is rank 0 of the initialised group, or alone."""
    return not (dist.is_available() and dist.is_initialized()) or dist.get_rank() == 0
