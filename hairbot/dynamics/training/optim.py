"""The optimiser (AdamW over the trainable parameters only) and the learning-rate schedule (linear warm-up,
cosine decay), as nanoGPT's `configure_optimizers` and `get_lr`."""

from __future__ import annotations

import math

import torch

from hairbot.dynamics.training.config import TrainConfig
from hairbot.dynamics.training.errors import TrainingError


def trainable_parameters(model: torch.nn.Module) -> list[tuple[str, torch.nn.Parameter]]:
    """(name, parameter) of every parameter with requires_grad, in `named_parameters` order."""
    return [(n, p) for n, p in model.named_parameters() if p.requires_grad]


def make_optimizer(model: torch.nn.Module, config: TrainConfig) -> torch.optim.AdamW:
    """AdamW over the trainable parameters: weight decay on tensors of 2+ dimensions (conv and linear weights,
    embeddings), none on biases and norm scales. Frozen parameters (requires_grad=False) are not in it."""
    named = trainable_parameters(model)
    if not named:
        raise TrainingError(f"{type(model).__name__}: no trainable parameters (all have requires_grad=False)")
    decay = [p for _, p in named if p.dim() >= 2]
    no_decay = [p for _, p in named if p.dim() < 2]
    groups = [
        {"params": decay, "weight_decay": config.weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]
    return torch.optim.AdamW(groups, lr=config.lr, betas=config.betas, foreach=False)


class WarmupCosine:
    """Learning-rate factor of step s (a fraction of the peak): s / warmup during the warm-up, then a cosine
    from 1 to min_lr / lr at `decay_steps`, constant after. A callable object, so that LambdaLR's state
    (checkpointed as JSON) carries these numbers: a resumed run keeps the schedule it started with."""

    def __init__(self, warmup_steps: int, decay_steps: int, min_ratio: float):
        self.warmup_steps, self.decay_steps, self.min_ratio = int(warmup_steps), int(decay_steps), float(min_ratio)

    def __call__(self, step: int) -> float:
        if step < self.warmup_steps:
            return (step + 1) / (self.warmup_steps + 1)
        if step >= self.decay_steps:
            return self.min_ratio
        span = max(1, self.decay_steps - self.warmup_steps)
        cosine = 0.5 * (1.0 + math.cos(math.pi * (step - self.warmup_steps) / span))
        return self.min_ratio + cosine * (1.0 - self.min_ratio)


def make_scheduler(optimizer: torch.optim.Optimizer, config: TrainConfig) -> torch.optim.lr_scheduler.LambdaLR:
    """LambdaLR with `WarmupCosine` over `decay_steps` (default: `steps`); stepped once per optimiser step."""
    decay = config.decay_steps if config.decay_steps is not None else config.steps
    factor = WarmupCosine(config.warmup_steps, decay, config.min_lr / config.lr)
    return torch.optim.lr_scheduler.LambdaLR(optimizer, [factor] * len(optimizer.param_groups))
