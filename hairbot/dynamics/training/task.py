"""What a training phase is to the loop (`Task`: a model, a collate and a loss) and the batches it is fed
(`BatchStream`: each rank's micro-batches, resumable at any optimiser step).

A phase plugs in by building a `Task` and its datasets (`hairbot.dynamics.training.phases`); the loop does the
rest (seeding, accumulation, autocast, clipping, DDP, logging, checkpoints). The optimiser sees the model's
parameters with `requires_grad=True` only, so a phase freezes a part by setting `requires_grad_(False)` on it
before training (ControlNet phase: every pre-trained component). A model whose frozen parts must stay in eval
mode (batch statistics, EMA codebooks) overrides `nn.Module.train(mode)` to keep them so. A task may also have
`export(folder) -> Path`, called on rank 0 after the last step to write the trained model for its users.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Protocol, runtime_checkable

import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from hairbot.errors import ConfigError


@runtime_checkable
class Task(Protocol):
    """One training phase's model and objective."""

    name: str
    """Short name, written into checkpoints: a checkpoint of another task does not resume this one."""
    model: torch.nn.Module
    """What trains: its `state_dict()` is checkpointed, its parameters with requires_grad are optimised."""

    def collate(self, items: Sequence[dict]) -> dict:
        """Dataset items -> one batch (a dict; its tensors are moved to the device by the loop)."""
        ...

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        """Scalar losses of a batch on the model's device; "total" is the one minimised, the rest are logged."""
        ...


class BatchStream:
    """One rank's micro-batches, grouped per optimiser step.

    Epoch e's sample order is `DistributedSampler(seed=seed, shuffle=True, drop_last=True).set_epoch(e)`, the
    order `hairbot.data.make_loader` gives: a permutation of the dataset that depends on (seed, e) only, rank r
    taking every world_size-th sample from r. Optimiser step s of an epoch takes the permutation's samples
    [s * global_batch, (s + 1) * global_batch), each rank its share, so the samples of a step are the same for
    any world size. The remainder of an epoch (fewer than global_batch samples) is skipped. Starting at any
    step reads only what that step and later ones need (the position is the step: `position(step)`).
    """

    def __init__(
        self,
        dataset: Dataset,
        collate: Callable[[Sequence[dict]], dict],
        *,
        global_batch: int,
        micro_batch: int,
        seed: int,
        rank: int = 0,
        world_size: int = 1,
        num_workers: int = 0,
    ):
        if global_batch % (micro_batch * world_size):
            raise ConfigError(
                f"BatchStream: expected global_batch a multiple of micro_batch x world_size = "
                f"{micro_batch * world_size}, got {global_batch}"
            )
        self.dataset, self.collate = dataset, collate
        self.global_batch, self.micro_batch, self.seed = global_batch, micro_batch, seed
        self.rank, self.world_size, self.num_workers = rank, world_size, num_workers
        self.per_rank = global_batch // world_size  # samples of one step on one rank
        self.steps_per_epoch = len(dataset) // global_batch
        if self.steps_per_epoch == 0:
            raise ConfigError(
                f"BatchStream: expected a dataset of at least global_batch = {global_batch} samples, got {len(dataset)}"
            )

    def position(self, step: int) -> tuple[int, int]:
        """(epoch, step within the epoch) of the optimiser step `step` (0-based count of steps done)."""
        return divmod(step, self.steps_per_epoch)

    def indices(self, epoch: int) -> list[int]:
        """This rank's sample indices of `epoch`, in order (the part of them that fills whole steps)."""
        sampler = DistributedSampler(
            self.dataset, num_replicas=self.world_size, rank=self.rank, shuffle=True, seed=self.seed, drop_last=True
        )
        sampler.set_epoch(epoch)
        return list(sampler)[: self.steps_per_epoch * self.per_rank]

    def from_step(self, step: int) -> Iterator[list[dict]]:
        """Endless: for each optimiser step from `step` on, this rank's micro-batches (global_batch / world_size
        samples in micro_batch pieces)."""
        epoch, start = self.position(step)
        accumulation = self.per_rank // self.micro_batch
        while True:
            order = self.indices(epoch)[start * self.per_rank :]
            loader = DataLoader(
                self.dataset,
                batch_size=self.micro_batch,
                sampler=order,
                collate_fn=self.collate,
                num_workers=self.num_workers,
                generator=torch.Generator().manual_seed(self.seed + epoch),  # leaves the global RNG alone
            )
            group: list[dict] = []
            for batch in loader:
                group.append(batch)
                if len(group) == accumulation:
                    yield group
                    group = []
            epoch, start = epoch + 1, 0


def to_device(batch: dict, device: torch.device) -> dict:
    """The batch with its tensors on `device` (other values unchanged)."""
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}
