"""Data-parallel processes from torchrun's environment (RANK, LOCAL_RANK, WORLD_SIZE, MASTER_ADDR/PORT):
gloo on the CPU, NCCL on CUDA; one process is rank 0 of 1 without it.

    torchrun --standalone --nproc-per-node 2 -m hairbot.cli train toy --out RUN_DIR
    torchrun --standalone --nproc-per-node 8 -m hairbot.cli train pretrain --config pretrain --data DIR --out RUN_DIR
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass

import torch
import torch.distributed as dist

from hairbot.errors import ConfigError


@dataclass(frozen=True)
class Distributed:
    """This process's place in the run."""

    rank: int
    """Global rank, 0 .. world_size - 1."""
    local_rank: int
    """Rank on this host (the CUDA device index)."""
    world_size: int
    """Processes in the run."""
    device: torch.device
    """Where this process trains."""

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that logs and writes checkpoints."""
        return self.rank == 0

    @property
    def active(self) -> bool:
        """More than one process (gradients and losses are all-reduced)."""
        return self.world_size > 1


def resolve_device(device: str, local_rank: int = 0) -> torch.device:
    """'cpu', 'cuda' (-> cuda:LOCAL_RANK) or 'cuda:N', checked against the devices torch sees."""
    if device == "cpu":
        return torch.device("cpu")
    if device == "cuda":
        device = f"cuda:{local_rank}"
    if not (device.startswith("cuda:") and device[5:].isdigit()):
        raise ConfigError(f"device: expected 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        raise ConfigError(f"device {device}: torch finds no CUDA device on this machine; use cpu")
    if int(device[5:]) >= count:
        raise ConfigError(f"device {device}: this machine has {count} CUDA device(s), cuda:0..cuda:{count - 1}")
    return torch.device(device)


def setup_distributed(device: str, environ: Mapping[str, str] = os.environ) -> Distributed:
    """Join the process group torchrun describes in `environ` (if it does, and none is joined yet) and pick
    this process's device. Without torchrun: rank 0 of 1 on `device`."""
    if dist.is_available() and dist.is_initialized():
        rank, world = dist.get_rank(), dist.get_world_size()
        local = int(environ.get("LOCAL_RANK", rank))
    else:
        world = int(environ.get("WORLD_SIZE", "1"))
        rank, local = int(environ.get("RANK", "0")), int(environ.get("LOCAL_RANK", "0"))
    target = resolve_device(device, local)
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if target.type == "cuda" else "gloo"
        if target.type == "cuda":
            torch.cuda.set_device(target)
        dist.init_process_group(backend=backend, device_id=target if target.type == "cuda" else None)
    return Distributed(rank=rank, local_rank=local, world_size=world, device=target)


def teardown_distributed() -> None:
    """Leave the process group, if joined."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def mean_over_ranks(values: dict[str, float], ctx: Distributed) -> dict[str, float]:
    """Each value averaged over the ranks (the same keys on every rank); unchanged for one process."""
    if not ctx.active or not values:
        return values
    keys = sorted(values)
    t = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=ctx.device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return {k: float(v) / ctx.world_size for k, v in zip(keys, t.tolist())}


def gather_state(tensors: dict[str, torch.Tensor], scalars: dict, ctx: Distributed) -> list[tuple[dict, dict]]:
    """(tensors, JSON scalars) of every rank, in rank order, without pickle: the tensors (the same keys and
    shapes on every rank) through all_gather, the scalars as UTF-8 JSON bytes. One process: [(tensors, scalars)]."""
    if not ctx.active:
        return [(tensors, scalars)]
    out: list[tuple[dict, dict]] = [({}, {}) for _ in range(ctx.world_size)]
    for key in sorted(tensors):
        value = tensors[key]
        pieces = [torch.empty(value.shape, dtype=torch.int64, device=ctx.device) for _ in range(ctx.world_size)]
        dist.all_gather(pieces, value.to(ctx.device, torch.int64))
        for rank, piece in enumerate(pieces):
            out[rank][0][key] = piece.to("cpu", value.dtype)
    data = torch.tensor(list(json.dumps(scalars).encode()), dtype=torch.int64, device=ctx.device)
    size = torch.tensor([data.numel()], dtype=torch.int64, device=ctx.device)
    sizes = [torch.empty_like(size) for _ in range(ctx.world_size)]
    dist.all_gather(sizes, size)
    longest = max(int(s) for s in sizes)
    padded = torch.zeros(longest, dtype=torch.int64, device=ctx.device)
    padded[: data.numel()] = data
    pieces = [torch.empty_like(padded) for _ in range(ctx.world_size)]
    dist.all_gather(pieces, padded)
    for rank, (piece, n) in enumerate(zip(pieces, sizes)):
        out[rank] = (out[rank][0], json.loads(bytes(piece[: int(n)].tolist()).decode()))
    return out


def barrier_all() -> None:
    """Wait for every rank of the joined process group (none joined: return at once)."""
    if dist.is_available() and dist.is_initialized():
        dist.barrier()


def barrier(ctx: Distributed) -> None:
    if ctx.active:
        dist.barrier()
